"""The node table shared by the launch files, the launcher and the demo matches the packages:
every params file exists and is keyed by the node's name, every executable is installed, and
every parameter the demo overrides is declared in that node's YAML."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest
import yaml
from argo_bringup.core.pipeline import NODES, params_path

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("key", sorted(NODES))
def test_entry_matches_its_package(key: str) -> None:
    entry = NODES[key]
    path = params_path(entry)
    assert path is not None and path.is_file()
    doc = yaml.safe_load(path.read_text())
    assert list(doc) == [entry.name], f"{path} must be keyed by the node name {entry.name!r}"
    assert "ros__parameters" in doc[entry.name]
    assert (Path(sys.executable).parent / entry.executable).exists(), f"{entry.executable} not installed"
    setup = (REPO / "src" / entry.package / "setup.py").read_text()
    assert f'"{entry.executable} = ' in setup


def test_demo_overrides_are_declared_parameters(tmp_path: Path) -> None:
    import argparse

    from argo_bringup.demo import overrides

    args = argparse.Namespace(method="const_vel", rate=1.0, forecaster_local_map=False)
    scene = {"log_dir": tmp_path, "map_path": tmp_path / "map"}
    for key, params in overrides(scene, args, tmp_path).items():
        entry = NODES[key]
        declared = yaml.safe_load(params_path(entry).read_text())[entry.name]["ros__parameters"]
        unknown = set(params) - set(declared)
        assert not unknown, f"demo overrides {sorted(unknown)} not in {entry.params_file}"


def test_launch_files_are_valid_python_using_the_table() -> None:
    for launch in (REPO / "src").glob("*/launch/*.launch.py"):
        tree = ast.parse(launch.read_text())
        names = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
        assert "generate_launch_description" in names, launch
    pipeline = (REPO / "src/argo_bringup/launch/pipeline.launch.py").read_text()
    assert "from argo_bringup.core.pipeline import NODES" in pipeline
