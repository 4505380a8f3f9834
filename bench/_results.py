"""Shared by the benchmarks: ``record(section, name, value, unit)`` prints a figure and, when
``ARGO_BENCH_RESULTS`` names a JSON file (``make bench`` sets it), adds it there."""

from __future__ import annotations

import json
import os
from pathlib import Path


def record(section: str, name: str, value: float, unit: str, note: str = "") -> None:
    print(f"  {section} | {name}: {value:.4g} {unit}{'  (' + note + ')' if note else ''}", flush=True)
    target = os.environ.get("ARGO_BENCH_RESULTS")
    if not target:
        return
    path = Path(target)
    data = json.loads(path.read_text()) if path.exists() and path.stat().st_size else {}
    data.setdefault(section, {})[name] = {
        "value": float(value),
        "unit": unit,
        **({"note": note} if note else {}),
    }
    path.write_text(json.dumps(data, indent=2))
