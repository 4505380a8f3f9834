"""Benchmark argo_map_server against av2-api on the real AV2 log 7fab2350 and the AV1 city maps.

Prints figures (never asserts): map load, nearby-lane and containment queries, driveable-area +
ground removal of the real 99,229-point sweep (with the kept-point agreement), the full MIA
centerline map load, and candidate centerlines (+ curvilinear transform) per forecasting sequence.

The av2 columns appear only where ``av2`` imports. av2==0.3.6 pulls opencv-python next to our
opencv-python-headless, so it lives in its own venv (see requirements-bench.txt)::

    python3.11 -m venv /tmp/av2venv
    echo "$PWD/.venv/lib/python3.11/site-packages" > /tmp/av2venv/lib/python3.11/site-packages/zz_main.pth
    /tmp/av2venv/bin/pip install --no-deps -r requirements-bench.txt
    /tmp/av2venv/bin/python bench/bench_map_server.py

Real data: Argoverse, Argo AI (CC BY-NC-SA 4.0), found via $ARGOVERSE_DATA or ../shared/data.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
try:
    import argo_map_server  # noqa: F401
except ImportError:  # run from another venv (the av2 one): use the source tree
    for pkg in ("argo_common", "argo_map_server"):
        sys.path.insert(0, str(REPO / "src" / pkg))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from _results import record  # noqa: E402  (bench/_results.py)

from argo_common.core.data import argoverse_data_dir  # noqa: E402
from argo_common.core.se3 import SE3  # noqa: E402
from argo_map_server.core import ArgoverseMap, to_curvilinear  # noqa: E402

LOG = "av2/sensor/7fab2350-7eaf-3b7e-a39d-6937a4c1bede"
SWEEP_TS = 315966265259836000

try:
    from av2.map.map_api import ArgoverseStaticMap, RasterLayerType

    HAVE_AV2 = True
except Exception as exc:
    HAVE_AV2 = False
    AV2_IMPORT_ERROR = repr(exc)


CPU_TIMES: dict[str, float] = {}


def timeit(fn: Callable[[], Any], repeat: int, warmup: int = 1, key: str = "") -> float:
    """Median wall seconds per call (the median CPU seconds of this process go to CPU_TIMES[key])."""
    for _ in range(warmup):
        fn()
    times, cpu = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        c0 = time.process_time()
        fn()
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    if key:
        CPU_TIMES[key] = statistics.median(cpu)
    return statistics.median(times)


def row(name: str, ours_s: float, av2_s: float | None = None, extra: str = "") -> None:
    line = f"  {name:<46} ours {ours_s * 1e3:9.3f} ms"
    if av2_s is not None:
        line += f"   av2 {av2_s * 1e3:9.3f} ms   av2/ours {av2_s / ours_s:8.1f}x"
    print(line + (f"   {extra}" if extra else ""))
    record("map_server", f"{name}: ours", ours_s * 1e3, "ms", extra)
    if av2_s is not None:
        record("map_server", f"{name}: av2-api / ours", av2_s / ours_s, "x")


def sweep_in_city(log_dir: Path) -> np.ndarray:
    sweep = pd.read_feather(log_dir / "sensors" / "lidar" / f"{SWEEP_TS}.feather")
    ego = sweep[["x", "y", "z"]].to_numpy().astype(np.float64)
    poses = pd.read_feather(log_dir / "city_SE3_egovehicle.feather")
    p = poses[poses["timestamp_ns"] == SWEEP_TS].iloc[0]
    city_SE3_ego = SE3.from_quat_wxyz(
        p[["qw", "qx", "qy", "qz"]].to_numpy(float), p[["tx_m", "ty_m", "tz_m"]].to_numpy(float)
    )
    return city_SE3_ego.transform_points(ego)


def bench_av2_log(data: Path, repeat: int) -> None:
    log_dir = data / LOG
    map_dir = log_dir / "map"
    print(f"\nAV2 log map {log_dir.name} (Argoverse 2, Argo AI)")
    t0 = time.perf_counter()
    ours = ArgoverseMap.load(map_dir)
    t_load = time.perf_counter() - t0
    city = ours.city()
    av2m = None
    t_load_av2 = None
    if HAVE_AV2:
        t0 = time.perf_counter()
        av2m = ArgoverseStaticMap.from_map_dir(map_dir, build_raster=True)
        t_load_av2 = time.perf_counter() - t0
    row(f"load (lanes={len(city.lane_segments)}, rasters, indexes)", t_load, t_load_av2)

    # query centres: every 5th centerline vertex of the map (on-lane positions, like ego poses)
    centres = np.concatenate([ls.centerline[::5, :2] for ls in city.lane_segments.values()])[:200]
    radius = 5.0

    def ours_nearby() -> None:
        for c in centres:
            city.get_lane_ids_in_xy_bbox(float(c[0]), float(c[1]), radius)

    def ours_contain() -> None:
        for c in centres:
            city.get_lane_segments_containing_xy(float(c[0]), float(c[1]))

    n = len(centres)
    t_nearby = timeit(ours_nearby, max(1, repeat // 2), key="nearby") / n
    t_contain = timeit(ours_contain, max(1, repeat // 2)) / n
    t_batch = timeit(lambda: city.get_lane_ids_containing_points(centres), repeat) / n
    t_av2_nearby = None
    agree = ""
    if av2m is not None:
        sub = centres[:: max(1, n // 20)]

        def av2_nearby() -> None:
            for c in sub:
                av2m.get_nearby_lane_segments(c, radius)

        t_av2_nearby = timeit(av2_nearby, 3, key="nearby_av2") / len(sub)
        same = 0
        for c in sub:
            a = {ls.id for ls in av2m.get_nearby_lane_segments(c, radius)}
            b = set(city.get_lane_ids_in_xy_bbox(float(c[0]), float(c[1]), radius))
            same += a <= b
        agree = f"(av2's lanes all found in {same}/{len(sub)} queries; ours: polygon meets box)"
    print(f"  per query, {n} on-lane centres, radius {radius} m:")
    row("nearby lanes (get_lane_ids_in_xy_bbox)", t_nearby, t_av2_nearby, agree)
    if "nearby_av2" in CPU_TIMES:
        row("  same, CPU time of the process", CPU_TIMES["nearby"] / n, CPU_TIMES["nearby_av2"] / len(sub))
    row("lane containment (get_lane_segments_containing_xy)", t_contain, t_av2_nearby, "vs av2 nearby")
    row("lane containment, batched per point", t_batch, t_av2_nearby, "vs av2 nearby")

    # driveable area + ground removal of the real sweep
    pts = sweep_in_city(log_dir)

    def ours_filter() -> np.ndarray:
        da = city.get_raster_layer_points_boolean(pts, "driveable_area")
        return da & ~city.get_ground_points_boolean(pts)

    t_f = timeit(ours_filter, repeat, warmup=3, key="filter")
    kept = int(ours_filter().sum())
    t_f_av2 = None
    extra = f"kept {kept} of {len(pts)}"
    if av2m is not None:

        def av2_filter() -> np.ndarray:
            da = av2m.get_raster_layer_points_boolean(pts, RasterLayerType.DRIVABLE_AREA)
            return da & ~av2m.get_ground_points_boolean(pts)

        t_f_av2 = timeit(av2_filter, repeat, warmup=3, key="filter_av2")
        keep_av2 = av2_filter()
        keep_ours = ours_filter()
        extra += (
            f"; av2 kept {int(keep_av2.sum())} ({100 * (kept - keep_av2.sum()) / keep_av2.sum():+.2f} %), "
            f"masks differ on {int((keep_av2 != keep_ours).sum())} points"
        )
    row("driveable-area + ground mask, 1 sweep", t_f, t_f_av2, extra)
    if "filter_av2" in CPU_TIMES:
        row("  same, CPU time of the process", CPU_TIMES["filter"], CPU_TIMES["filter_av2"])
    # the paper's API as a user chains it: driveable points first, then ground removal of those
    t_p = timeit(
        lambda: ours.remove_ground_surface(ours.remove_non_driveable_area_points(pts)), repeat, warmup=3
    )
    n_p = len(ours.remove_ground_surface(ours.remove_non_driveable_area_points(pts)))
    t_p_av2 = None
    if av2m is not None:
        t_p_av2 = timeit(
            lambda: av2m.remove_ground_surface(av2m.remove_non_drivable_area_points(pts)), repeat, warmup=3
        )
        n_p_av2 = len(av2m.remove_ground_surface(av2m.remove_non_drivable_area_points(pts)))
        extra_p = f"kept {n_p}; av2 kept {n_p_av2}"
    else:
        extra_p = f"kept {n_p}"
    row("remove_non_driveable_area_points + remove_ground", t_p, t_p_av2, extra_p)
    t_da = timeit(lambda: city.get_raster_layer_points_boolean(pts, "driveable_area"), repeat, warmup=3)
    t_g = timeit(lambda: city.get_ground_points_boolean(pts), repeat, warmup=3)
    row("  of which driveable-area mask", t_da)
    row("  of which ground mask", t_g)


def bench_centerlines(data: Path, repeat: int, n_seq: int) -> None:
    cdir = data / "av1" / "maps" / "centerlines"
    print("\nAV1 full-city centerline maps (Argoverse 1.1, Argo AI)")
    for city_name in ("MIA", "PIT"):
        path = cdir / f"{city_name}_lane_centerlines.npz"
        loads, cpu = [], []
        m = None
        for _ in range(max(3, repeat // 4)):
            t0 = time.perf_counter()
            c0 = time.process_time()
            m = ArgoverseMap.load(path)
            loads.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        assert m is not None
        c = m.city()
        t0 = time.perf_counter()
        c.driveable_layer()
        t_da = time.perf_counter() - t0
        t0 = time.perf_counter()
        _ = c.roi
        t_roi = time.perf_counter() - t0
        n_succ = sum(bool(ls.successors) for ls in c.lane_segments.values())
        row(
            f"{city_name} load {len(c.lane_segments)} lanes + topology + index",
            statistics.median(loads),
            extra=f"min {min(loads) * 1e3:.0f} ms, CPU {statistics.median(cpu) * 1e3:.0f} ms; {100 * n_succ / len(c.lane_segments):.1f} % with a successor; "
            f"first driveable raster {t_da * 1e3:.0f} ms, ROI {t_roi * 1e3:.0f} ms (lazy)",
        )

    m = ArgoverseMap.load(cdir)
    files = sorted((data / "av1" / "forecasting" / "dev").glob("*.csv"))[:n_seq]
    seqs = []
    for f in files:
        df = pd.read_csv(f)
        agent = df[df["OBJECT_TYPE"] == "AGENT"].sort_values("TIMESTAMP")
        seqs.append((str(agent["CITY_NAME"].iloc[0]), agent[["X", "Y"]].to_numpy()[:20]))

    def cand_only() -> list[Any]:
        return [m.get_candidate_centerlines_for_traj(obs, 6, city_name=cn) for cn, obs in seqs]

    def cand_and_curvi() -> None:
        for cn, obs in seqs:
            for cl in m.get_candidate_centerlines_for_traj(obs, 6, city_name=cn):
                to_curvilinear(obs, cl)

    cands = cand_only()
    n_c = np.mean([len(c) for c in cands])
    t_c = timeit(cand_only, max(1, repeat // 4)) / len(seqs)
    t_cc = timeit(cand_and_curvi, max(1, repeat // 4), key="cc") / len(seqs)
    print(f"  candidate centerlines, {len(seqs)} dev sequences (20 observed points, ≤ 6 candidates):")
    row("per sequence, search only", t_c, extra=f"mean {n_c:.2f} candidates")
    row(
        "per sequence, search + curvilinear of each",
        t_cc,
        extra=f"CPU {CPU_TIMES['cc'] / len(seqs) * 1e3:.3f} ms",
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--sequences", type=int, default=300)
    args = ap.parse_args()
    data = argoverse_data_dir()
    if data is None:
        print("no Argoverse data: set ARGOVERSE_DATA or place it at ../shared/data")
        return
    load = os.getloadavg()
    print(f"argo_map_server bench — {os.cpu_count()} CPUs, load average {load[0]:.1f} / {load[1]:.1f}")
    if HAVE_AV2:
        import av2

        print(f"av2-api {getattr(av2, '__version__', '?')} imported: side-by-side figures")
    else:
        print(f"av2-api not importable ({AV2_IMPORT_ERROR}): our figures only (see requirements-bench.txt)")
    bench_av2_log(data, args.repeat)
    bench_centerlines(data, args.repeat, args.sequences)


if __name__ == "__main__":
    main()
