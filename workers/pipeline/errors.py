"""Error types shared by the SIMT pipeline, jobs and CLI.

Every error raised on bad user input is a subclass of :class:`SimtError`, so callers can
catch one type and show ``str(err)`` as a clear message.
"""

from __future__ import annotations


class SimtError(Exception):
    """Base class of all SIMT errors caused by bad input or unusable data."""


class VideoError(SimtError):
    """The video cannot be used: unreadable, truncated, empty or without a video stream."""


class ScanlineError(SimtError):
    """A scanline definition is invalid (too few points, outside the frame, zero length...)."""


class CalibrationError(SimtError):
    """A camera calibration is missing fields or is inconsistent."""


class ParamsError(SimtError, ValueError):
    """Engine parameters are out of bounds, mistyped or inconsistent."""
