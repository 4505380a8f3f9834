"""argo-synth speed and output figures: ms per sweep on an AV2 annotated log, an AV1 forecasting
CSV on the city centerlines, and the procedural town. Prints figures; asserts nothing.

    .venv/bin/python bench/bench_synth.py [--sweeps N] [--seed S]

Wall time depends on what else the machine runs (the load average is printed with it); CPU time is
the process time of the sweep loop (numpy may use more than one thread, so it can exceed wall).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
from _results import record  # bench/_results.py

from argo_common.core.data import argoverse_data_dir
from argo_map_server.core import ArgoverseMap
from argo_synth.core.procedural import procedural_scenario
from argo_synth.core.scenarios.av1_csv import load_av1_csv_scenario
from argo_synth.core.scenarios.av2 import load_av2_scenario
from argo_synth.core.scene import Scenario
from argo_synth.core.synth import synthesize


def scenarios(seed: int, sweeps: int) -> list[tuple[str, Scenario, float]]:
    out = []
    data = argoverse_data_dir()
    if data is not None:
        for log in sorted((data / "av2" / "sensor").glob("7fab2350-*")) + sorted(
            (data / "av2" / "annotated_logs").glob("3b3570b4-*")
        ):
            t = time.perf_counter()
            out.append((f"AV2 {log.name[:8]}", load_av2_scenario(log), time.perf_counter() - t))
        csv = data / "av1" / "forecasting" / "sample" / "2645.csv"
        cl = data / "av1" / "maps" / "centerlines"
        if csv.is_file() and cl.is_dir():
            t = time.perf_counter()
            sc = load_av1_csv_scenario(csv, ArgoverseMap.load(cl), seed=seed)
            out.append(("AV1 CSV 2645", sc, time.perf_counter() - t))
    else:
        print("no Argoverse sample data: procedural only")
    t = time.perf_counter()
    out.append(("procedural", procedural_scenario(seed, num_sweeps=max(sweeps, 10)), time.perf_counter() - t))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sweeps", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    print(
        f"{'scenario':<16} {'load s':>7} {'setup s':>8} {'sweeps':>6} {'points/sweep':>13} {'labels/sweep':>13} "
        f"{'render ms':>10} {'total ms':>9} {'cpu ms':>7} {'load avg':>9}"
    )
    for name, sc, load_s in scenarios(args.seed, args.sweeps):
        with tempfile.TemporaryDirectory() as tmp:
            la0 = os.getloadavg()[0]
            s = synthesize(sc.truncated(args.sweeps), Path(tmp) / "log", seed=args.seed)
            la = 0.5 * (la0 + os.getloadavg()[0])
        pts = np.asarray(s.points_per_sweep)
        labs = np.asarray(s.labels_per_sweep)
        print(
            f"{name:<16} {load_s:7.1f} {s.setup_s:8.1f} {pts.size:6d} {pts.mean():8.0f} ±{pts.std():4.0f} "
            f"{labs.mean():8.1f} ±{labs.std():3.1f} {np.median(s.render_ms):10.0f} {np.median(s.total_ms):9.0f} "
            f"{np.median(s.cpu_ms):7.0f} {la:9.2f}"
        )
        record("synth", f"{name}: wall per sweep", float(np.median(s.total_ms)), "ms")
        record("synth", f"{name}: CPU per sweep", float(np.median(s.cpu_ms)), "ms")
        record("synth", f"{name}: points per sweep", float(pts.mean()), "points")
    print(f"(medians over sweeps; {os.cpu_count()} CPUs)")


if __name__ == "__main__":
    main()
