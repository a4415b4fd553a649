"""The errors the calibration math raises: one base class, one subclass per cause.

Every message says what is wrong and what to do, so the command line and the app can show it as is.
"""


class CalibrationError(ValueError):
    """Base class: the input cannot give a trustworthy calibration."""


class BadSamplesError(CalibrationError):
    """Samples of the wrong shape, or with NaN or infinite values."""


class TooFewSamplesError(CalibrationError):
    """Fewer samples than the model has parameters to determine."""


class DegenerateDataError(CalibrationError):
    """The samples do not span what the model needs (a flat or one-sided tumble, no turn)."""


class UnitMismatchError(DegenerateDataError):
    """A known quantity reads as if the log were in another unit: `counts_per_unit` of `sensor`
    is the one it reads in, for the caller to say how to give it (a flag, an import's units)."""

    def __init__(self, message: str, sensor: str, counts_per_unit: float) -> None:
        super().__init__(message)
        self.sensor = sensor
        self.counts_per_unit = counts_per_unit
