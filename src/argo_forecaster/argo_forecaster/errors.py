"""Specific errors of argo_forecaster: each message names the file / method and what was wrong."""

from __future__ import annotations


class ForecasterError(Exception):
    """Base class of every argo_forecaster error."""


class SequenceError(ForecasterError, ValueError):
    """A forecasting CSV that parses but cannot be used as a sequence (e.g. AGENT not 50 rows)."""


class UnknownMethodError(ForecasterError, KeyError):
    """``--method NAME`` names no forecaster."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class ModelNotFoundError(ForecasterError, FileNotFoundError):
    """A learned method's weights are absent: ``make models`` trains them."""


class ModelLoadError(ForecasterError, ValueError):
    """A learned method's checkpoint exists but cannot be loaded (format, shapes, config)."""


class MapRequiredError(ForecasterError, ValueError):
    """A map-based method was asked for without a map."""
