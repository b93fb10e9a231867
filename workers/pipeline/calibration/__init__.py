"""Camera calibration and georeferencing (pure core: arrays in, arrays out).

Submodules: :mod:`.model` (the CALIB.json camera), :mod:`.intrinsics`, :mod:`.gcp`,
:mod:`.surface`, :mod:`.lidar`, :mod:`.vanishing`, :mod:`.ptz`.
"""

from pipeline.calibration.errors import CalibrationError
from pipeline.calibration.model import Calibration

__all__ = ["Calibration", "CalibrationError"]
