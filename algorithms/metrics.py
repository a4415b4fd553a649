"""Quality numbers of a correction on one sample set.

References
----------
.. [1] MATLAB magcal: `E = sqrt(mean((|C|^2 - F^2)^2)) / (2 F^2)`.
.. [2] ArduPilot CompassCalibrator: fitness, the RMS of `F - |y|` in sensor units.
.. [3] MotionCal (PJRC), quality.c: gap error, magnitude variance and wobble.
"""

from typing import Any

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.coverage import motioncal_quality, row_norms
from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.result import Calibration

POOR_NORM_RMS_PCT = 4.5  # MotionCal's acceptance limit on magnitude variance
POOR_GAP_ERROR_PCT = 15.0  # MotionCal's acceptance limit on gaps


def norm_errors(calibration: Calibration, raw: NDArray[np.float64]) -> NDArray[np.float64]:
    """`|corrected| / F - 1` of raw samples (n, 3) under a calibration of a field sensor."""
    if calibration.reference_magnitude is None:
        raise CalibrationError(f"a {calibration.sensor} calibration has no field to norm against")
    return row_norms(calibration.apply(raw)) / calibration.reference_magnitude - 1


def norm_rms_pct(calibration: Calibration, raw: NDArray[np.float64]) -> float:
    """The norm RMS % a calibration leaves on raw samples (n, 3)."""
    return float(100 * np.sqrt(np.mean(norm_errors(calibration, raw) ** 2)))


def norm_metrics(corrected: NDArray[np.float64], reference: float) -> dict[str, Any]:
    """Norm RMS %, fitness and magcal's E of corrected samples (n, d) against magnitude F."""
    norms = row_norms(corrected)
    relative = norms / reference - 1
    metrics: dict[str, Any] = {
        "samples": len(norms),
        "norm_rms_pct": float(100 * np.sqrt(np.mean(relative**2))),
        "norm_max_pct": float(100 * np.max(np.abs(relative))),
        "norm_mean": float(norms.mean()),
        "fitness": float(np.sqrt(np.mean((reference - norms) ** 2))),  # [2]
        "magcal_E": float(np.sqrt(np.mean((norms**2 - reference**2) ** 2)) / (2 * reference**2)),
    }
    if corrected.shape[1] == 3:
        metrics.update(motioncal_quality(corrected))  # [3]
    return metrics


def dip_angles_deg(accel: NDArray[np.float64], mag: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angle between gravity and field per sample (n,), degrees; constant for a good calibration."""
    cosine = np.sum(accel * mag, axis=1) / (
        np.linalg.norm(accel, axis=1) * np.linalg.norm(mag, axis=1)
    )
    return np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))


def dip_summary(accel: NDArray[np.float64], mag: NDArray[np.float64]) -> dict[str, float]:
    """Mean and spread of the dip angle over simultaneous corrected samples."""
    dip = dip_angles_deg(accel, mag)
    return {"dip_mean_deg": float(dip.mean()), "dip_std_deg": float(dip.std()), "samples": len(dip)}
