"""Where each package's parameter YAML lives: the one source of parameters for the launch files,
the process launcher and the demo."""

from __future__ import annotations

import os
import sys
from pathlib import Path

_SRC = Path(__file__).resolve().parents[3]


def config_file(package: str, filename: str) -> Path:
    """``<share>/<package>/config/<filename>`` from the ament index, the venv, or the source tree."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    candidates = [Path(p) / "share" / package / "config" / filename for p in prefixes]
    candidates.append(_SRC / package / "config" / filename)
    candidates.append(Path(sys.prefix) / "share" / package / "config" / filename)
    for c in candidates:
        if c.is_file():
            return c
    raise FileNotFoundError(
        f"parameter file {filename} of {package} not found in {[str(c) for c in candidates]}"
    )
