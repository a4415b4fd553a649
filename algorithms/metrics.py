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

from tumblecal.algorithms.axes import SIGNED_AXES, axes_name, then_axes
from tumblecal.algorithms.coverage import motioncal_quality, row_norms
from tumblecal.algorithms.ellipsoid import robust_sigma
from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.result import Calibration

POOR_NORM_RMS_PCT = 4.5  # MotionCal's acceptance limit on magnitude variance
POOR_GAP_ERROR_PCT = 15.0  # MotionCal's acceptance limit on gaps
# a calibration good to a few percent holds the dip to a couple of degrees, a hand-held
# accelerometer's motion to a few more: a wider spread is a fault, not noise
DIP_SPREAD_LIMIT_DEG = 10.0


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


def norm_spread_pct(corrected: NDArray[np.float64]) -> tuple[float, float]:
    """The RMS % of |corrected| about its own mean, and that mean: how far a correction is
    from a sphere whatever its size, which two calibrations sized to different fields can
    be compared by (a compass's heading cares for the shape alone)."""
    norms = np.linalg.norm(corrected, axis=1)
    mean = float(np.mean(norms))
    return float(100 * np.sqrt(np.mean((norms / mean - 1) ** 2))), mean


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


def axes_check(
    accel: NDArray[np.float64], mag: NDArray[np.float64], mag_axes: str | None = None
) -> dict[str, Any] | None:
    """Why the dip between simultaneous corrected samples (n, 3) spreads, where it spreads more
    than DIP_SPREAD_LIMIT_DEG; None where it does not. The spread is the sigma of the dips'
    median deviation: a tenth of samples disturbed by iron moves it little, where a sensor
    turned moves every one.

    A magnetometer whose axes are not the accelerometer's (a die of its own, mounted turned:
    `axes`) calibrates well alone, yet the angle between the two then wanders with the attitude.
    The check tries the magnetometer's axes turned each of the 24 ways and names the one that
    holds the dip steadiest, where it holds it within the limit and to under half the
    spread as logged. Where `mag` is already read in axes `mag_axes` (`axes.in_axes`), the
    turn named is the whole one, from the magnetometer's own axes.
    """
    spread = robust_sigma(dip_angles_deg(accel, mag))
    if spread <= DIP_SPREAD_LIMIT_DEG:
        return None
    turned = {
        axes_name(axes, signs): dip_angles_deg(accel, mag[:, list(axes)] * signs)
        for axes, signs in SIGNED_AXES
    }
    name, dips = min(turned.items(), key=lambda item: robust_sigma(item[1]))
    best = robust_sigma(dips)
    check: dict[str, Any] = {"dip_spread_deg": spread, "limit_deg": DIP_SPREAD_LIMIT_DEG}
    if best <= DIP_SPREAD_LIMIT_DEG and best < spread / 2:
        if mag_axes is not None:
            name = then_axes(mag_axes, name)
        check["mag_axes"] = name
        check["dip_spread_deg_so"] = best
        check["dip_median_deg_so"] = float(np.median(dips))
        advice = f"replay (or import, or fit) with --mag-axes {name.replace(' ', '')}"
        check["warning"] = (
            f"the dip between gravity and field spreads {spread:.1f} deg, and {best:.1f} deg "
            f"with the magnetometer's axes read as ({name}): its axes are not the "
            "accelerometer's (an ICM-20948's or MPU-9250's magnetometer is a die of its own, "
            "mounted turned); each calibration holds in its own sensor's axes, so before "
            f"fusing the two, calibrate the magnetometer into the accelerometer's: {advice}"
            if mag_axes is None
            else f"the dip between gravity and field spreads {spread:.1f} deg with the "
            f"magnetometer's axes read as ({mag_axes}), as asked, and {best:.1f} deg read as "
            f"({name}): the turn between the two sensors is ({name}); {advice}"
        )
    else:
        check["warning"] = (
            f"the dip between gravity and field spreads {spread:.1f} deg (over "
            f"{DIP_SPREAD_LIMIT_DEG:g} is no calibration error): the sensors moved apart, iron "
            "moved, or the rows are not of the same moments; record the tumble again"
        )
    return check
