"""End-to-end latency: ``argo-demo`` (separate processes over loopback DDS) and the time from a
LiDAR sweep's arrival to the forecast that used it, read from the recorded bag's receive times."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from _results import record  # bench/_results.py


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sweeps", type=int, default=80)
    p.add_argument("--rate", type=float, default=1.0)
    p.add_argument("--method", default=None, help="forecasting method (demo default when omitted)")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "demo"
        cmd = [
            str(Path(sys.executable).parent / "argo-demo"),
            "--out",
            str(out),
            "--sweeps",
            str(args.sweeps),
        ]
        cmd += ["--rate", str(args.rate)] + (["--method", args.method] if args.method else [])
        print(f"load average {os.getloadavg()[0]:.1f}; running {' '.join(cmd)}", flush=True)
        subprocess.run(cmd, check=True)
        m = json.loads((out / "metrics.json").read_text())
    lat, tr, fc = m["latency_ms"], m["tracking"], m["forecasting"]
    scene = "procedural" if m["procedural"] else "AV2-derived"
    record(
        "e2e",
        f"sweep -> forecast latency p50 ({scene}, rate {args.rate:g})",
        lat.get("p50", float("nan")),
        "ms",
    )
    record(
        "e2e",
        f"sweep -> forecast latency p99 ({scene}, rate {args.rate:g})",
        lat.get("p99", float("nan")),
        "ms",
    )
    record(
        "e2e",
        "sweeps tracked / replayed",
        tr.get("n_sweeps", 0) / max(tr.get("n_sweeps_replayed", 1), 1),
        "ratio",
    )
    record("e2e", "demo MOTA (50 m)", tr.get("MOTA", float("nan")), "%")
    record("e2e", "demo minFDE (K=6)", fc.get("minFDE", float("nan")), "m")


if __name__ == "__main__":
    main()
