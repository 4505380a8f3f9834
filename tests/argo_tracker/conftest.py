"""A short procedural log from argo-synth (session-scoped), shared by the pipeline tests."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest


@dataclass(frozen=True)
class SynthLog:
    log_dir: Path
    map_dir: Path


def make_synth_log(root: Path, seed: int, num_sweeps: int) -> SynthLog:
    synth = pytest.importorskip("argo_synth.core.synth")
    procedural = pytest.importorskip("argo_synth.core.procedural")
    map_dir = root / "map"
    scenario = procedural.procedural_scenario(seed=seed, num_sweeps=num_sweeps, map_dir=map_dir)
    synth.synthesize(scenario, root / "log", seed=seed, overwrite=True)
    return SynthLog(root / "log", map_dir)


@pytest.fixture(scope="session")
def synth_log(tmp_path_factory: pytest.TempPathFactory) -> SynthLog:
    """25 sweeps (2.5 s) of the procedural town, seed 5 (not one of the dev or evaluation seeds)."""
    return make_synth_log(tmp_path_factory.mktemp("tracker_synth"), seed=5, num_sweeps=25)
