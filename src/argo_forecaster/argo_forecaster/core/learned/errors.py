"""Errors of the learned methods (each names the file or model and what was wrong)."""

from __future__ import annotations


class LearnedModelError(RuntimeError):
    """A learned model that cannot be built, trained, saved or loaded."""


class ModelNotFoundError(LearnedModelError, FileNotFoundError):
    """No trained weights for a method in the models directory (run ``make models``)."""


class ModelFormatError(LearnedModelError, ValueError):
    """A checkpoint or its JSON config is unreadable or does not match the method."""


class MapRequiredError(LearnedModelError, ValueError):
    """A map-based method was asked to run without a map."""
