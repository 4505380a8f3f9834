"""Errors of the learned methods (each names the file or model and what was wrong).

They specialise the package's errors (:mod:`argo_forecaster.errors`), so callers catching
``ModelNotFoundError`` / ``MapRequiredError`` there catch these too.
"""

from __future__ import annotations

from argo_forecaster import errors as _pkg


class LearnedModelError(_pkg.ForecasterError):
    """A learned model that cannot be built, trained, saved or loaded."""


class ModelNotFoundError(LearnedModelError, _pkg.ModelNotFoundError):
    """No trained weights for a method in the models directory (run ``make models``)."""


class ModelFormatError(LearnedModelError, ValueError):
    """A checkpoint or its JSON config is unreadable or does not match the method."""


class MapRequiredError(LearnedModelError, _pkg.MapRequiredError):
    """A map-based method was asked to run without a map."""
