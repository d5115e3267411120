"""What a calibration produced (``Calibration``), below the report that shows it and the
pipeline that makes it."""

from skincal.result.calibration import Calibration

__all__ = ["Calibration"]
