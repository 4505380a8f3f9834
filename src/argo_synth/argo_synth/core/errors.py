"""Specific errors of argo_synth; every message names the file (or input) and what was wrong."""

from __future__ import annotations


class SynthError(Exception):
    """Base class of all argo_synth errors."""


class ScenarioError(SynthError):
    """A scenario input (CSV, AV2 log dir, feather file) that cannot be used."""


class MapInputError(SynthError):
    """A map that cannot be loaded or lacks what the scenario needs."""


class OutputError(SynthError):
    """The output log directory cannot be written (exists and is not empty, not writable...)."""
