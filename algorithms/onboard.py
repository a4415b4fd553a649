"""A calibration file's fits in the forms firmware corrects its readings with.

Firmware takes a sensor's readings in its own units, not in counts, and corrects them with an
offset and a matrix: MotionCal's sketches (`motioncal`) and the autopilots (`autopilot`) alike.
This is what they share: a fit's gain at the firmware's units, checked against the counts the
calibration states; its symmetric part, where the firmware's matrix is symmetric; and the
reading that corrects to zero, which is the offset each of them subtracts.
"""

from collections.abc import Mapping
from typing import Any

import numpy as np
import scipy
from numpy.typing import NDArray

from tumblecal.algorithms.ellipsoid import map_size
from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.steps import MISMATCH_RATIO, UNITS

# a turn a fit's A holds that a symmetric matrix drops: a tumble's norms cannot see one, so a
# small one is the fit's own; a larger one was put there (the magnetometer's axes turned)
MAX_DROPPED_TURN_DEG = 2.0


def fit_of(sensor: Mapping[str, Any]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A calibration file's sensor entry as its A and b."""
    return np.array(sensor["A"], dtype=float), np.array(sensor["b"], dtype=float)


def firmware_gain(
    A: NDArray[np.float64], counts: float, sensor: str, firmware_counts: str
) -> NDArray[np.float64]:
    """`A` acting on readings in the firmware's units (`counts` of the calibration's per unit),
    or CalibrationError where it is far from 1: the calibration's counts are not the ones the
    firmware's readings were taken at. `firmware_counts` says what those are."""
    gain: NDArray[np.float64] = A * counts
    size = map_size(gain)
    if not 1 / MISMATCH_RATIO <= size <= MISMATCH_RATIO:
        raise CalibrationError(
            f"the {sensor}'s calibration scales the board's readings by {size:.3g}: its counts "
            f"are not the board's ({counts:g} per {UNITS[sensor]} here; {firmware_counts}); "
            f"give the log's counts (import --units {sensor}=N) and replay it"
        )
    return gain


def refuse_turned_axes(mag: Mapping[str, Any], carrier: str, turn_there: str) -> None:
    """Refuse a magnetometer calibrated into the accelerometer's axes (`--mag-axes`): the
    firmware's symmetric `carrier` cannot turn them, and `turn_there` says where to."""
    axes = mag.get("details", {}).get("axes")
    if axes is not None:
        raise CalibrationError(
            f"the magnetometer's calibration turns its axes into the accelerometer's ({axes}), "
            f"which {carrier}, symmetric, cannot carry: {turn_there}, and replay the session "
            "without --mag-axes"
        )


def symmetric_gain(
    gain: NDArray[np.float64], carrier: str, notes: list[str]
) -> NDArray[np.float64]:
    """The symmetric factor of the magnetometer's `gain` (its polar decomposition, gain = turn @
    soft), for a firmware whose `carrier` is symmetric. The turn, which a tumble's norms cannot
    see, is dropped and said in `notes` where it is the fit's own, and refused past
    MAX_DROPPED_TURN_DEG, where it turns the sensor's axes."""
    turn, soft = scipy.linalg.polar(gain)
    turned_deg = float(np.degrees(scipy.spatial.transform.Rotation.from_matrix(turn).magnitude()))
    if turned_deg > MAX_DROPPED_TURN_DEG:
        raise CalibrationError(
            f"the magnetometer's calibration turns its axes by {turned_deg:.1f} deg, which "
            f"{carrier}, symmetric, cannot carry: fit the tumble by the default method, or "
            "correct with the calibration file (export --format json or c-header)"
        )
    if turned_deg > 1e-6:
        notes.append(
            f"the magnetometer's fit turns its axes by {turned_deg:.2f} deg, which a tumble's "
            "norms cannot see and the symmetric soft iron leaves out"
        )
    return np.asarray(soft, dtype=np.float64)


def zero_reading(A: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """The raw reading that `A @ raw + b` corrects to zero: the offset firmware subtracts."""
    return np.asarray(-np.linalg.solve(A, b), dtype=np.float64)
