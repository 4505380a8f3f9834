"""Fixtures of the argo_map_server tests: real AV2 log maps and AV1 centerline maps (loaded once)."""

from __future__ import annotations

from pathlib import Path

import pytest

from argo_map_server.core import ArgoverseMap

AV2_LOGS = {
    "7fab2350": "sensor/7fab2350-7eaf-3b7e-a39d-6937a4c1bede",
    "adcf7d18": "sensor/adcf7d18-0510-35b0-a2fa-b4cea13a6d76",
    "3b3570b4": "annotated_logs/3b3570b4-7b0b-3268-a571-b0889dbf40b6",
}


@pytest.fixture(scope="session")
def av2_log_dirs(argoverse_data: Path) -> dict[str, Path]:
    return {k: argoverse_data / "av2" / v for k, v in AV2_LOGS.items()}


@pytest.fixture(scope="session")
def av2_maps(av2_log_dirs: dict[str, Path]) -> dict[str, ArgoverseMap]:
    return {k: ArgoverseMap.load(d / "map") for k, d in av2_log_dirs.items()}


@pytest.fixture(scope="session")
def centerline_dir(argoverse_data: Path) -> Path:
    return argoverse_data / "av1" / "maps" / "centerlines"


@pytest.fixture(scope="session")
def centerline_map(centerline_dir: Path) -> ArgoverseMap:
    """MIA and PIT full-city centerline maps, loaded from the directory."""
    return ArgoverseMap.load(centerline_dir)
