"""``make bench``: runs every benchmark under bench/ and writes one results file plus a table.

Each ``bench_*.py`` prints its figures and reports the headline ones through
``bench/_results.record`` into the JSON file named by ``ARGO_BENCH_RESULTS``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
# av2-api lives in its own venv (it installs opencv-python beside our headless build): see
# requirements-bench.txt and `make bench-av2-venv`.
AV2_PYTHON = HERE.parent / ".venv-bench" / "bin" / "python"
AV2_BENCHES = {"bench_map_server.py"}
ORDER = [
    "bench_log_player.py",
    "bench_log2bag.py",
    "bench_map_server.py",
    "bench_synth.py",
    "bench_tracker.py",
    "bench_forecaster.py",
    "bench_forecaster_learned.py",
    "bench_e2e.py",
]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", type=Path, default=HERE / "results.json")
    p.add_argument("--only", nargs="*", help="run only these bench files")
    args = p.parse_args()
    scripts = [HERE / s for s in ORDER if (HERE / s).exists()]
    scripts += sorted(s for s in HERE.glob("bench_*.py") if s not in scripts)
    if args.only:
        scripts = [s for s in scripts if s.name in args.only or s.stem in args.only]
    out = args.out.resolve()
    out.unlink(missing_ok=True)
    env = dict(
        os.environ,
        ARGO_BENCH_RESULTS=str(out),
        PYTHONPATH=str(HERE) + os.pathsep + os.environ.get("PYTHONPATH", ""),
    )
    status: dict[str, str] = {}
    for script in scripts:
        print(f"=== {script.name}", flush=True)
        t0 = time.monotonic()
        python = sys.executable
        if script.name in AV2_BENCHES and AV2_PYTHON.exists():
            python = str(AV2_PYTHON)  # the side-by-side av2-api figures (make bench-av2-venv)
        rc = subprocess.call([python, str(script)], env=env)
        status[script.name] = f"rc={rc} in {time.monotonic() - t0:.0f} s"
    results = json.loads(out.read_text()) if out.exists() else {}
    results["_runs"] = status
    results["_machine"] = {"cpus": os.cpu_count(), "load_average_1m": os.getloadavg()[0]}
    out.write_text(json.dumps(results, indent=2))
    print("\n| section | figure | value | unit |\n|---|---|---|---|")
    for section, figures in results.items():
        if section.startswith("_"):
            continue
        for name, fig in figures.items():
            print(f"| {section} | {name} | {fig['value']:.4g} | {fig['unit']} |")
    print(f"\nruns: {status}\nwrote {out}")
    return 0 if all(v.startswith("rc=0") for v in status.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
