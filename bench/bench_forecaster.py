"""Forecaster timings on real data: map features per sequence, inference per agent.

    .venv/bin/python bench/bench_forecaster.py [--data DIR] [--map PATH] [--n 200]
        [--methods const_vel nn nn_map_prune nn_map_prior_1g ...] [--models models]

- map features: the candidate centerlines of the observed trajectory (``max_candidates`` 6) and
  the curvilinear (a, o) transform of the observed points along every candidate — what the map
  methods need per sequence (the issue's target: <= 5 ms; the public baseline code ~0.66 s);
- inference: one ``predict(scene, K=6)`` per agent, after the method is fitted (the issue's
  target for nn_map_prune / best: <= 2 ms); for methods that batch (``best``, the LSTMs) also
  ``predict_batch`` of ``--batch`` agents per call, as the node forecasts the tracks of a tick
  (on a freshly loaded map, so the lane-graph memo starts empty).

Figures are wall-clock and thread-CPU medians and means over the first ``--n`` sequences of the ``val`` split,
single process. Prints one line per figure.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
from _results import record  # bench/_results.py

from argo_common.core.data import argoverse_data_dir
from argo_forecaster.core.data import load_split
from argo_forecaster.core.registry import get_forecaster
from argo_forecaster.evaluate import load_map
from argo_map_server.core.curvilinear import CurvilinearFrame


def _stats(name: str, times_s: list[tuple[float, float]], unit: str) -> None:
    """Wall and this thread's CPU time (the CPU figure is less disturbed by other processes)."""
    wall = np.asarray([t[0] for t in times_s]) * 1000.0
    cpu = np.asarray([t[1] for t in times_s]) * 1000.0
    print(
        f"{name:<44} wall median {statistics.median(wall):7.3f} mean {wall.mean():7.3f} p90 "
        f"{np.percentile(wall, 90):7.3f} ms | cpu median {statistics.median(cpu):7.3f} mean {cpu.mean():7.3f} ms"
        f"  ({len(wall)} {unit})"
    )
    record("forecaster", f"{name}: wall median", statistics.median(wall), "ms", f"per {unit[:-1]}")
    record("forecaster", f"{name}: CPU median", statistics.median(cpu), "ms", f"per {unit[:-1]}")


class _Timer:
    def __enter__(self) -> _Timer:
        self.w, self.c = time.perf_counter(), time.thread_time()
        return self

    def __exit__(self, *_: object) -> None:
        self.elapsed = (time.perf_counter() - self.w, time.thread_time() - self.c)


def main() -> None:
    root = argoverse_data_dir()
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--data", type=Path, default=root / "av1" / "forecasting" / "dev" if root else None)
    p.add_argument("--map", type=Path, default=root / "av1" / "maps" / "centerlines" if root else None)
    p.add_argument("--n", type=int, default=200)
    p.add_argument("--k", type=int, default=6)
    p.add_argument("--batch", type=int, default=32, help="agents per predict_batch call (a tick's tracks)")
    p.add_argument("--models", type=Path, default=Path("models"))
    p.add_argument(
        "--methods",
        nargs="+",
        default=["const_vel", "nn", "nn_map_prune", "nn_map_prior_1g", "nn_map_prior_mg", "best"],
    )
    args = p.parse_args()
    import torch

    torch.set_num_threads(1)  # as the node (torch_threads) and argo-eval-forecasting
    if args.data is None or args.map is None:
        raise SystemExit("no data: pass --data and --map (or set ARGOVERSE_DATA)")
    seqs = load_split(args.data, "val")[: args.n]
    t0 = time.perf_counter()
    m = load_map(args.map)
    print(f"map load {args.map}: {time.perf_counter() - t0:.2f} s; {len(seqs)} val sequences of {args.data}")

    cand_t, curv_t, total_t = [], [], []
    for s in seqs:
        obs = s.scene.agent.xy
        with _Timer() as t1:
            lines = m.get_candidate_centerlines_for_traj(obs, max_candidates=6, city_name=s.scene.city_name)
        with _Timer() as t2:
            for cl in lines:
                CurvilinearFrame.from_centerline(cl).to_curvilinear(obs)
        cand_t.append(t1.elapsed)
        curv_t.append(t2.elapsed)
        total_t.append((t1.elapsed[0] + t2.elapsed[0], t1.elapsed[1] + t2.elapsed[1]))
    _stats("map: candidate centerlines", cand_t, "seqs")
    _stats("map: curvilinear transform", curv_t, "seqs")
    _stats("map features (candidates + curvilinear)", total_t, "seqs")

    for name in args.methods:
        try:
            t0 = time.perf_counter()
            f = get_forecaster(name, map=m, models_dir=args.models, train_data=args.data)
            fit_s = time.perf_counter() - t0
        except Exception as exc:  # a learned method without models: report and go on
            print(f"{name:<38} not available: {exc}")
            continue
        times = []
        for s in seqs:
            with _Timer() as t:
                f.predict(s.scene, args.k)
            times.append(t.elapsed)
        _stats(f"inference {name} (K={args.k}, fit {fit_s:.1f} s)", times, "agents")
        batch_fn = getattr(f, "predict_batch", None)
        if batch_fn is not None:  # the node forecasts every track of a tick in one call
            f = get_forecaster(name, map=load_map(args.map), models_dir=args.models, train_data=args.data)
            batch_fn = f.predict_batch
            with _Timer() as t:
                for i in range(0, len(seqs), args.batch):
                    batch_fn([s.scene for s in seqs[i : i + args.batch]], args.k)
            wall, cpu = (1000.0 * x / len(seqs) for x in t.elapsed)
            label = f"inference {name} batched ({args.batch} agents per call)"
            print(f"{label:<44} wall {wall:7.3f} ms | cpu {cpu:7.3f} ms per agent (fresh map: no memo)")
            record("forecaster", f"{label}: wall", wall, "ms", "per agent")
            record("forecaster", f"{label}: CPU", cpu, "ms", "per agent")


if __name__ == "__main__":
    main()
