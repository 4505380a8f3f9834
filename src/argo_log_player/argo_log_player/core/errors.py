"""Errors of the log player. Each message names the file (or directory) and what was wrong."""

from __future__ import annotations


class LogPlayerError(Exception):
    """Base class of all log-player errors."""


class LogFormatError(LogPlayerError):
    """A log directory or file that cannot be replayed at all (empty, unknown layout, no timestamps)."""


class FrameReadError(LogPlayerError):
    """One frame file (PLY, feather, JPEG, JSON) that is corrupt or truncated; the frame is skipped."""


class PlyError(FrameReadError):
    """A PLY file whose header or body cannot be parsed."""


class CalibrationError(LogPlayerError):
    """A calibration file that is missing fields or has invalid values."""
