"""The learned forecasters on the real validation split: accuracy (Table 4 metrics) and speed.

    .venv/bin/python bench/bench_forecaster_learned.py [--data DIR] [--map PATH] [--models models]
        [--methods lstm lstm_social lstm_map_prior_1g best] [--n-timing 200] [--threads 1]

Needs ``make models`` first. Accuracy: every ``val`` sequence of ``--data`` (never used for
training), scored with :mod:`argo_forecaster.core.metrics` at K = 1 and 6 (``predict(scene, K)`` for each K) (DAC with the map's
driveable area). Speed, over the first ``--n-timing`` val sequences, single process:

- ``predict`` of one agent at K = 6 (what the node does per track), wall and thread-CPU medians;
- for ``best``, the thread-CPU time per agent of its stages (map candidate centerlines, features,
  network, mode selection) with the ``--n-timing`` agents forecast as one batch, as the node
  forecasts the tracks of one tick; and the batched throughput (all val agents in one call).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import argparse
import statistics
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import record

from argo_common.core.data import argoverse_data_dir
from argo_forecaster.core.data import load_split
from argo_forecaster.core.learned import LEARNED_METHOD_NAMES, load_learned_forecaster
from argo_forecaster.core.learned.anchor_features import batch_features
from argo_forecaster.core.learned.lane_anchor import select_modes_batch
from argo_forecaster.core.learned.mapctx import candidate_centerlines_batch
from argo_forecaster.core.metrics import aggregate, score_forecast
from argo_forecaster.core.registry import driveable_fn

REPO = Path(__file__).resolve().parents[1]


def _timed(fn, *args):  # type: ignore[no-untyped-def]
    w, c = time.perf_counter(), time.thread_time()
    out = fn(*args)
    return out, time.perf_counter() - w, time.thread_time() - c


def _med_ms(xs: list[float]) -> float:
    return 1000.0 * statistics.median(xs)


def _best_parts(f, map_api, scenes) -> dict[str, float]:  # type: ignore[no-untyped-def]
    """Thread-CPU ms per agent of best's four stages, over ``scenes`` forecast as one batch
    (what the node does with the tracks of one tick)."""
    lines, _, c1 = _timed(candidate_centerlines_batch, map_api, scenes, f.hparams.n_candidates)
    feats, _, c2 = _timed(batch_features, scenes, lines, f.hparams)
    (prob, traj), _, c3 = _timed(f._decode, feats)
    _, _, c4 = _timed(select_modes_batch, traj, prob, 6, f.hparams.nms_distance_m)
    n = len(scenes)
    return {
        "candidates": 1000.0 * c1 / n,
        "features": 1000.0 * c2 / n,
        "network": 1000.0 * c3 / n,
        "mode selection": 1000.0 * c4 / n,
    }


def main() -> int:
    root = argoverse_data_dir()
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", type=Path, default=root / "av1" / "forecasting" / "dev" if root else None)
    p.add_argument("--map", type=Path, default=root / "av1" / "maps" / "centerlines" if root else None)
    p.add_argument("--models", type=Path, default=REPO / "models")
    p.add_argument("--methods", nargs="+", default=list(LEARNED_METHOD_NAMES), choices=LEARNED_METHOD_NAMES)
    p.add_argument("--n-timing", type=int, default=200)
    p.add_argument("--threads", type=int, default=1, help="torch threads for inference")
    args = p.parse_args()
    if args.data is None or not args.data.is_dir():
        print("no forecasting data (set ARGOVERSE_DATA or --data)", file=sys.stderr)
        return 2
    torch.set_num_threads(args.threads)
    from argo_map_server.core import ArgoverseMap

    map_api = ArgoverseMap.load(args.map)
    val = load_split(args.data, "val")
    scenes = [s.scene for s in val]
    in_driveable = driveable_fn(map_api)
    print(
        f"{len(val)} val sequences from {args.data}; models from {args.models}; torch threads {args.threads}"
    )
    for name in args.methods:
        try:
            f = load_learned_forecaster(name, args.models, map_api)
        except FileNotFoundError as exc:
            print(f"{name}: skipped ({exc})")
            continue
        for k in (1, 6):  # K forecasts asked for directly (best picks its single guess differently)
            fcs, wall, _ = _timed(f.predict_batch, scenes, k)
            record(
                "forecaster_learned",
                f"{name} batched predict (K={k})",
                1000.0 * wall / len(scenes),
                "ms/agent",
            )
            m = aggregate(
                score_forecast(fc, s.gt_future_xy, k, city_name=s.scene.city_name, in_driveable=in_driveable)
                for fc, s in zip(fcs, val)
            )
            for metric in ("minADE", "minFDE", "MR", "DAC", "brier_minFDE"):
                unit = "m" if "ADE" in metric or "FDE" in metric else ""
                record("forecaster_learned", f"{name} K={k} {metric}", m[metric], unit, f"val n={len(val)}")
        walls, cpus = [], []
        for sc in scenes[: args.n_timing]:
            _, w, c = _timed(f.predict, sc, 6)
            walls.append(w)
            cpus.append(c)
        record("forecaster_learned", f"{name} predict one agent wall", _med_ms(walls), "ms", "median")
        record(
            "forecaster_learned", f"{name} predict one agent cpu", _med_ms(cpus), "ms", "median, thread CPU"
        )
        if name == "best":
            for part, ms in _best_parts(f, map_api, scenes[: args.n_timing]).items():
                record(
                    "forecaster_learned", f"best {part} per agent cpu", ms, "ms", f"batch of {args.n_timing}"
                )
        print(flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
