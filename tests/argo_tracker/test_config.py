"""Tracker config: flat dotted keys round-trip, bad values fail loudly, the params file mirrors defaults."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from argo_tracker.core.config import DESCRIPTIONS, TrackerConfig
from argo_tracker.core.errors import TrackerConfigError

PARAMS_FILE = Path(__file__).resolve().parents[2] / "src" / "argo_tracker" / "config" / "tracker_node.yaml"


def test_flat_round_trip_and_types() -> None:
    cfg = TrackerConfig.from_flat(
        {"ground.method": "plane", "association.min_hits": 3.0, "detection.box_size_m": [4, 2, 1.5]}
    )
    assert (
        cfg.ground.method == "plane"
        and cfg.association.min_hits == 3
        and isinstance(cfg.association.min_hits, int)
    )
    assert cfg.detection.box_size_m == (4.0, 2.0, 1.5)
    assert TrackerConfig.from_flat(cfg.to_flat()).to_flat() == cfg.to_flat()


@pytest.mark.parametrize(
    "values",
    [
        {"ground.method": "lidar"},
        {"segmentation.method": "hdbscan"},
        {"association.gate_m": 0.0},
        {"roi.nope": 1},
    ],
)
def test_bad_values_raise(values: dict) -> None:
    with pytest.raises(TrackerConfigError):
        TrackerConfig.from_flat(values)


def test_every_key_described_and_in_the_params_file() -> None:
    flat = TrackerConfig().to_flat()
    assert set(flat) == set(DESCRIPTIONS)
    params = yaml.safe_load(PARAMS_FILE.read_text())["tracker_node"]["ros__parameters"]
    for key, value in flat.items():
        assert params[key] == value, key
