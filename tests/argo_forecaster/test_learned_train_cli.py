"""``argo-train-forecaster`` end to end on CSVs and a centerline map written to tmp_path; the
extra training agents; a check of the map proposals of ``best`` on real sequences."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from learned_fixtures import left_turn_lane, straight_lane, write_csv

from argo_forecaster.core.data import split_files, split_of
from argo_forecaster.core.learned import load_learned_forecaster
from argo_forecaster.core.learned.augment import extra_agent_sequences
from argo_forecaster.core.types import SEQ_LEN
from argo_forecaster.train import main as train_main


def _train_ids(n: int) -> list[str]:
    ids = [str(i) for i in range(1, 200) if split_of(str(i)) == "train"]
    return ids[:n]


def _write_dataset(d: Path, n: int = 4) -> None:
    """AGENT along the straight lane, one moving OTHERS (full length) along the turn lane,
    one parked OTHERS and one seen only briefly."""
    d.mkdir()
    ts = 315970000.0 + 0.1 * np.arange(SEQ_LEN)
    for k, seq_id in enumerate(_train_ids(n)):
        speed = 6.0 + k
        s = np.arange(SEQ_LEN) * 0.1 * speed
        agent = np.stack([-30.0 + s, np.zeros(SEQ_LEN)], 1)
        turn = left_turn_lane()
        cum = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(turn, axis=0), axis=1))])
        so = 60.0 + 0.8 * s
        other = np.stack([np.interp(so, cum, turn[:, 0]), np.interp(so, cum, turn[:, 1])], 1)
        write_csv(
            d / f"{seq_id}.csv",
            {
                "agent": ("AGENT", ts, agent),
                "av": ("AV", ts, np.tile([-50.0, -3.5], (SEQ_LEN, 1))),  # parked: not an extra agent
                "mover": ("OTHERS", ts, other),
                "brief": ("OTHERS", ts[:10], agent[:10] + 5.0),
            },
        )


def _write_map(d: Path) -> Path:
    d.mkdir()
    lines = [straight_lane(), left_turn_lane()]
    np.savez(
        d / "PIT_lane_centerlines.npz",
        lane_ids=np.array([1, 2]),
        offsets=np.concatenate([[0], np.cumsum([len(x) for x in lines])]),
        points=np.concatenate(lines),
    )
    return d


def test_extra_agents_are_the_moving_fully_observed_tracks(tmp_path: Path) -> None:
    _write_dataset(tmp_path / "csv", 2)
    extra = extra_agent_sequences(split_files(tmp_path / "csv", "train"))
    assert [s.scene.seq_id.split(":")[1] for s in extra] == ["mover", "mover"]
    s = extra[0]
    assert s.scene.agent.xy.shape == (20, 2) and s.gt_future_xy.shape == (30, 2)
    assert {t.track_id for t in s.scene.others} == {"agent", "av", "brief"}  # the AGENT is a neighbour


@pytest.mark.parametrize("model", ["lstm", "best"])
def test_train_cli_writes_a_loadable_model(
    tmp_path: Path, model: str, capsys: pytest.CaptureFixture[str]
) -> None:
    _write_dataset(tmp_path / "csv")
    map_dir = _write_map(tmp_path / "map")
    out = tmp_path / "models"
    argv = ["--data", str(tmp_path / "csv"), "--model", model, "--out", str(out), "--seed", "3"]
    argv += ["--epochs", "2", "--threads", "1", "--no-progress", "--map", str(map_dir)]
    assert train_main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    cfg = json.loads((out / f"{model}.json").read_text())
    assert cfg["method"] == model
    assert cfg["training"]["seed"] == 3 and cfg["training"]["epochs"] == 2
    assert cfg["training"]["n_train_sequences"] == 4
    # best also trains on the moving OTHERS of every training CSV
    assert summary["n_training_agents"] == (8 if model == "best" else 4)
    state = torch.load(out / f"{model}.pt", weights_only=True)
    assert state and all(isinstance(v, torch.Tensor) for v in state.values())
    from argo_map_server.core import ArgoverseMap

    f = load_learned_forecaster(model, out, ArgoverseMap.load(map_dir))
    from argo_forecaster.core.data import load_split

    seq = load_split(tmp_path / "csv", "train", cache_dir=False)[0]
    fc = f.predict(seq.scene, 6)
    assert fc.trajectories.shape[1:] == (30, 2) and np.isfinite(fc.trajectories).all()


def test_train_cli_rejects_a_map_model_without_map(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _write_dataset(tmp_path / "csv", 1)
    rc = train_main(["--data", str(tmp_path / "csv"), "--model", "best", "--out", str(tmp_path / "m")])
    assert rc == 2
    assert "needs --map" in capsys.readouterr().err


def test_best_proposals_cover_real_futures(argoverse_data: Path) -> None:
    """On real sequences with the real AV1 centerlines, the closest of best's (untrained)
    lane-anchored proposals ends near the true endpoint: the search space the scorer ranks."""
    from argo_forecaster.core.data import load_split
    from argo_forecaster.core.learned.lane_anchor import LaneAnchorForecaster
    from argo_map_server.core import ArgoverseMap

    seqs = load_split(argoverse_data / "av1" / "forecasting" / "dev", "val", cache_dir=False)[:60]
    f = LaneAnchorForecaster(map_api=ArgoverseMap.load(argoverse_data / "av1" / "maps" / "centerlines"))
    feats = f.features([s.scene for s in seqs])
    from argo_forecaster.core.learned.geometry import from_frame

    n = len(seqs)
    anchors = from_frame(feats["anchors"].reshape(n, -1, 2), feats["origin"], feats["angle"]).reshape(
        n, -1, 30, 2
    )
    valid = np.repeat(feats["lane_mask"], f.hparams.n_profiles, axis=1)
    gt_end = np.stack([s.gt_future_xy[-1] for s in seqs])
    d = np.linalg.norm(anchors[:, :, -1] - gt_end[:, None], axis=-1)
    best = np.where(valid, d, np.inf).min(axis=1)
    assert feats["lane_mask"][:, : f.hparams.n_candidates].any(axis=1).mean() > 0.9  # map candidates found
    assert np.median(best) < 2.0
    assert (best < 4.0).mean() > 0.8
