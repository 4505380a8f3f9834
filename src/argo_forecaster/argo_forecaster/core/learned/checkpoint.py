"""Save / load a learned method: ``<dir>/<name>.pt`` (a plain ``state_dict``, read with
``torch.load(..., weights_only=True)``) beside ``<dir>/<name>.json`` (hyper-parameters,
normalisation statistics and how it was trained)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import torch

from argo_forecaster.core.learned.errors import ModelFormatError, ModelNotFoundError

FORMAT_VERSION = 1


def checkpoint_paths(models_dir: str | Path, name: str) -> tuple[Path, Path]:
    d = Path(models_dir)
    return d / f"{name}.pt", d / f"{name}.json"


def save_checkpoint(
    models_dir: str | Path, name: str, model: torch.nn.Module, config: dict[str, Any]
) -> Path:
    """Write the state_dict and the JSON config atomically; returns the .pt path."""
    pt, js = checkpoint_paths(models_dir, name)
    pt.parent.mkdir(parents=True, exist_ok=True)
    body = {"method": name, "format_version": FORMAT_VERSION, **config}
    tmp_pt = pt.with_suffix(f".pt.tmp{os.getpid()}")
    tmp_js = js.with_suffix(f".json.tmp{os.getpid()}")
    torch.save({k: v.detach().cpu() for k, v in model.state_dict().items()}, tmp_pt)
    tmp_js.write_text(json.dumps(body, indent=2, sort_keys=True) + "\n")
    tmp_pt.replace(pt)
    tmp_js.replace(js)
    return pt


def load_checkpoint(models_dir: str | Path, name: str) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """(state_dict, config) of ``name``; ModelNotFoundError / ModelFormatError name the file."""
    pt, js = checkpoint_paths(models_dir, name)
    for p in (pt, js):
        if not p.is_file():
            raise ModelNotFoundError(
                f"{p}: no trained '{name}' model (run `make models` or argo-train-forecaster)"
            )
    try:
        config = json.loads(js.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ModelFormatError(f"{js}: unreadable model config ({exc})") from exc
    if not isinstance(config, dict) or config.get("method") != name:
        raise ModelFormatError(f"{js}: config is for method {config.get('method')!r}, expected {name!r}")
    if config.get("format_version") != FORMAT_VERSION:
        raise ModelFormatError(
            f"{js}: format_version {config.get('format_version')!r}, expected {FORMAT_VERSION}"
        )
    try:
        state = torch.load(pt, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several unrelated types for corrupt files
        raise ModelFormatError(f"{pt}: unreadable state_dict ({exc})") from exc
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise ModelFormatError(f"{pt}: not a state_dict of tensors")
    return state, config


def load_state(model: torch.nn.Module, state: dict[str, torch.Tensor], path_hint: str) -> None:
    """``model.load_state_dict(state)`` with a ModelFormatError naming the file on mismatch."""
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        raise ModelFormatError(f"{path_hint}: weights do not match the model ({exc})") from exc
    model.eval()
