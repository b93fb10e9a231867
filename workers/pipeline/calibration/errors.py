"""Exceptions raised by the calibration and georeferencing core.

All of them derive from :class:`pipeline.errors.CalibrationError` (itself a
``SimtError``) so callers can catch one type and show ``str(err)``.
"""

from __future__ import annotations

from pipeline.errors import CalibrationError


class InsufficientPointsError(CalibrationError):
    """Too few (distinct, valid) correspondences for the requested estimate."""


class DegenerateGeometryError(CalibrationError):
    """Points are collinear, coplanar where they must not be, or duplicated."""


class MissingCRSError(CalibrationError):
    """A coordinate reference system is needed but was not given."""


class PointCloudError(CalibrationError):
    """A point cloud cannot be parsed, is empty, or has no usable ground."""


class PTZMatchError(CalibrationError):
    """A PTZ frame cannot be matched reliably to any reference view."""


__all__ = [
    "CalibrationError",
    "DegenerateGeometryError",
    "InsufficientPointsError",
    "MissingCRSError",
    "PTZMatchError",
    "PointCloudError",
]
