"""Sequence loading (official index split), the fixed train/val split, and the .npz cache."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from argo_common.core.forecasting_csv import read_forecasting_csv
from argo_forecaster.core.data import load_files, load_sequence, load_split, split_files, split_of
from argo_forecaster.core.types import OBS_LEN, PRED_LEN
from argo_forecaster.errors import SequenceError


def write_csv(path: Path, n_agent: int = 50, irregular: bool = False) -> Path:
    rows = ["TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y,CITY_NAME"]
    t = 100.0
    for i in range(n_agent):
        t += 0.13 if irregular and i % 7 == 3 else 0.1
        rows.append(f"{t:.6f},agent,AGENT,{2.0 * i},{-1.0 * i},PIT")
        rows.append(f"{t:.6f},av,AV,{i},5.0,PIT")
        if i >= 45:  # a track that appears only in the future
            rows.append(f"{t:.6f},late,OTHERS,0.0,0.0,PIT")
        if 5 <= i < 12:
            rows.append(f"{t:.6f},early,OTHERS,{-i},3.0,PIT")
    path.write_text("\n".join(rows) + "\n")
    return path


def test_synthetic_sequence_split_by_index(tmp_path: Path) -> None:
    seq = load_sequence(write_csv(tmp_path / "7.csv", irregular=True))
    sc = seq.scene
    assert sc.seq_id == "7" and sc.city_name == "PIT"
    assert sc.agent.xy.shape == (OBS_LEN, 2) and seq.gt_future_xy.shape == (PRED_LEN, 2)
    np.testing.assert_allclose(sc.agent.xy[-1], [38.0, -19.0])
    np.testing.assert_allclose(seq.gt_future_xy[0], [40.0, -20.0])
    # timestamps kept as read (irregular steps are not resampled)
    steps = np.diff(np.concatenate([sc.agent.timestamps_s, sc.future_timestamps_s]))
    assert np.isclose(steps.max(), 0.13) and np.isclose(steps.min(), 0.1)
    # others: only observed rows; the future-only track is dropped
    by_id = {t.track_id: t for t in sc.others}
    assert set(by_id) == {"av", "early"}
    assert by_id["av"].xy.shape[0] == OBS_LEN and by_id["av"].object_type == "AV"
    assert by_id["early"].xy.shape[0] == 7
    assert np.all(by_id["av"].timestamps_s <= sc.agent.timestamps_s[-1])


def test_bad_agent_length_names_file(tmp_path: Path) -> None:
    path = write_csv(tmp_path / "8.csv", n_agent=40)
    with pytest.raises(SequenceError, match=r"8\.csv.*40 rows"):
        load_sequence(path)


def test_dir_loading_skips_bad_files_and_caches(tmp_path: Path) -> None:
    data = tmp_path / "data"
    data.mkdir()
    for i in range(1, 6):
        write_csv(data / f"{i}.csv")
    write_csv(data / "10.csv", n_agent=30)
    with pytest.warns(UserWarning, match=r"10\.csv"):
        seqs = load_split(data, "all", cache_dir=tmp_path / "cache", workers=1)
    assert [s.scene.seq_id for s in seqs] == ["1", "2", "3", "4", "5"]
    with pytest.raises(SequenceError, match=r"10\.csv"):
        load_split(data, "all", cache_dir=False, strict=True, workers=1)
    # a clean set is cached once, and the cache gives back the same sequences
    (data / "10.csv").unlink()
    cache = tmp_path / "cache2"
    first = load_split(data, "all", cache_dir=cache, workers=1)
    assert len(list(cache.glob("*.npz"))) == 1
    again = load_split(data, "all", cache_dir=cache, workers=1)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a.scene.agent.xy, b.scene.agent.xy)
        np.testing.assert_array_equal(a.gt_future_xy, b.gt_future_xy)
        assert [t.track_id for t in a.scene.others] == [t.track_id for t in b.scene.others]
        np.testing.assert_array_equal(a.scene.others[1].timestamps_s, b.scene.others[1].timestamps_s)


def test_split_is_fixed_and_disjoint() -> None:
    ids = [str(i) for i in range(1, 2501)]
    labels = [split_of(i) for i in ids]
    assert split_of("2645") == split_of("2645")
    share = labels.count("val") / len(labels)
    assert 0.17 < share < 0.23
    # the documented rule, pinned: changing it would silently mix val into training
    assert [i for i, lab in zip(ids, labels) if lab == "val"][:5] == _first_val_ids()


def _first_val_ids() -> list[str]:
    import hashlib

    out = []
    for i in range(1, 2501):
        h = hashlib.sha1(f"argo-forecasting-split-v1:{i}".encode()).digest()
        if int.from_bytes(h[:8], "big") % 100 < 20:
            out.append(str(i))
    return out[:5]


def test_real_sample_sequence(argoverse_data: Path) -> None:
    path = argoverse_data / "av1" / "forecasting" / "sample" / "2645.csv"
    seq = load_sequence(path)
    table = read_forecasting_csv(path)
    agent_ts, agent_xy = table.track(table.track_id_of("AGENT"))
    np.testing.assert_array_equal(seq.scene.agent.xy, agent_xy[:20])
    np.testing.assert_array_equal(seq.gt_future_xy, agent_xy[20:])
    np.testing.assert_array_equal(seq.scene.future_timestamps_s, agent_ts[20:])
    assert any(t.object_type == "AV" for t in seq.scene.others)
    t_obs = agent_ts[19]
    assert all(t.timestamps_s.max() <= t_obs for t in seq.scene.others)


def test_real_dev_split(argoverse_data: Path, tmp_path: Path) -> None:
    dev = argoverse_data / "av1" / "forecasting" / "dev"
    train, val = split_files(dev, "train"), split_files(dev, "val")
    assert not {f.stem for f in train} & {f.stem for f in val}
    assert len(train) + len(val) == len(split_files(dev, "all")) == 2436
    seqs = load_files(val[:40], cache_dir=False, workers=1)
    assert len(seqs) == 40 and all(s.gt_future_xy.shape == (30, 2) for s in seqs)
