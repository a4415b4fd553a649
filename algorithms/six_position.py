"""Step 2 of the lab: naive calibration from still holds (accelerometer) and extremes (mag).

References
----------
.. [1] UCSC ECE 167 Lab 3, "Naive 3D calibration": per axis, `reading = k * expected + c` by least
   squares from +-1 g holds; magnetometer bias (max + min) / 2 and scale half the range.
.. [2] imucal (Ferraris method) and PX4: six still sides, found by stillness and gravity direction.
"""

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tumblecal.algorithms.checks import as_samples, require_samples
from tumblecal.algorithms.errors import DegenerateDataError
from tumblecal.algorithms.metrics import POOR_NORM_RMS_PCT, norm_metrics
from tumblecal.algorithms.result import Algorithm, Calibration
from tumblecal.algorithms.stillness import static_mask

AXES = "xyz"
SIDES = ("+x", "-x", "+y", "-y", "+z", "-z")
SIDE_SEPARATION = 20.0  # x the noise; real holds on opposite sides are hundreds apart


def fit_accel_axes(
    axes: Sequence[tuple[ArrayLike, ArrayLike]], raw_unit: str = "counts"
) -> Calibration:
    """Per-axis scale and bias from holds at +1 g and -1 g ([1], Eq. 2).

    Parameters
    ----------
    axes : for x, y, z in turn, (reading, expected): (n,) counts and (n,) the expected value in
        any unit whose +-1 g is the largest |expected| (the course writes +-1000 mg)
    """
    if len(axes) != 3:
        raise DegenerateDataError(f"six-position needs one hold file per axis, got {len(axes)}")
    scale = np.empty(3)
    offset = np.empty(3)
    residuals = []
    for axis, (reading, expected) in enumerate(axes):
        r = as_samples(reading, f"{AXES[axis]} readings", columns=1)[:, 0]
        e = as_samples(expected, f"{AXES[axis]} expected values", columns=1)[:, 0]
        require_samples(len(r), 4, f"{AXES[axis]} readings", "per-axis fit")
        if np.max(np.abs(e)) == 0 or not (np.any(e > 0) and np.any(e < 0)):
            raise DegenerateDataError(
                f"the {AXES[axis]} axis needs holds at both +1 g and -1 g: record the missing side"
            )
        e_g = e / np.max(np.abs(e))
        (k, c), *_ = np.linalg.lstsq(np.column_stack([e_g, np.ones_like(e_g)]), r, rcond=None)
        scale[axis] = 1 / k
        offset[axis] = -c / k
        residuals.append((r - c) / k - e_g)
    A = np.diag(scale)
    all_residuals = np.concatenate(residuals)
    return Calibration(
        sensor="accel",
        A=A,
        b=offset,
        raw_unit=raw_unit,
        unit="g",
        reference_magnitude=1.0,
        algorithm=Algorithm("six-position-per-axis"),
        metrics={
            "train": {
                "samples": len(all_residuals),
                "rms_error": float(np.sqrt(np.mean(all_residuals**2))),
                "rms_error_per_axis": [float(np.sqrt(np.mean(x**2))) for x in residuals],
            }
        },
        details={"scale_g_per_count": scale.tolist(), "bias_g": (-offset).tolist()},
    )


def detect_sides(
    raw: NDArray[np.float64], rate_hz: float
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Still samples on sides that can be told apart, and their expected gravity (unit vectors
    along +-x, y, z) [2].

    Returns the mask (n,) of such holds and the expected direction (n, 3), zero elsewhere.
    """
    spread_scale = float(np.max(np.ptp(raw, axis=0))) / 2
    still = static_mask(raw, rate_hz, spread_scale)
    middle = (raw[still].max(axis=0) + raw[still].min(axis=0)) / 2 if still.any() else raw.mean(0)
    deviation = raw - middle
    axis = np.argmax(np.abs(deviation), axis=1)
    # about its own middle, one long hold's noise points every way: an axis holds sides only
    # where the still samples span far more than their noise (opposite sides are 2 g apart)
    still &= _axes_apart(raw[still])[axis]
    expected = np.zeros_like(raw)
    rows = np.flatnonzero(still)
    expected[rows, axis[rows]] = np.sign(deviation[rows, axis[rows]])
    return still, expected


def _axes_apart(still: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Per axis (3,): do the still samples span SIDE_SEPARATION times their noise? The noise is
    from neighbouring samples (median, so the jumps between holds do not count)."""
    if len(still) < 3:
        return np.zeros(3, dtype=bool)
    steps = np.abs(np.diff(still, axis=0))
    noise = 1.4826 * np.median(steps, axis=0) / np.sqrt(2)
    return np.ptp(still, axis=0) > SIDE_SEPARATION * np.maximum(noise, 1e-12)


def side_names(expected: NDArray[np.float64]) -> list[str]:
    """Which of the six sides appear in expected gravity directions (n, 3)."""
    seen = []
    for side in SIDES:
        axis = AXES.index(side[1])
        sign = 1 if side[0] == "+" else -1
        if np.any(expected[:, axis] * sign > 0.5):
            seen.append(side)
    return seen


def fit_accel_six_sides(
    raw: ArrayLike,
    expected: ArrayLike | None = None,
    rate_hz: float = 100.0,
    raw_unit: str = "counts",
) -> Calibration:
    """Full 3x3 (scale, misalignment) and bias from holds on all six sides [2].

    Parameters
    ----------
    raw : (n, 3) counts
    expected : (n, 3) expected gravity in g per sample (zero rows are ignored); None detects the
        sides from still periods
    """
    samples = as_samples(raw, "accelerometer holds")
    if expected is None:
        still, gravity = detect_sides(samples, rate_hz)
    else:
        gravity = as_samples(expected, "expected gravity")
        still = np.linalg.norm(gravity, axis=1) > 0
    seen = side_names(gravity[still])
    missing = [side for side in SIDES if side not in seen]
    if not seen:
        raise DegenerateDataError(
            "six-position found no holds on distinct sides: the sensor stayed on one face; hold "
            "it still on each of its six faces in turn, a few seconds each"
        )
    if missing:
        raise DegenerateDataError(
            f"six-position needs holds on all six sides; missing {', '.join(missing)}: "
            "hold the sensor still on those sides too"
        )
    used, target = samples[still], gravity[still]
    require_samples(len(used), 24, "still samples", "six-position fit")
    design = np.column_stack([used, np.ones(len(used))])
    solution, *_ = np.linalg.lstsq(design, target, rcond=None)
    A, b = solution[:3].T, solution[3]
    corrected = used @ A.T + b
    error = corrected - target
    return Calibration(
        sensor="accel",
        A=A,
        b=b,
        raw_unit=raw_unit,
        unit="g",
        reference_magnitude=1.0,
        algorithm=Algorithm("six-position-full", {"detected_sides": expected is None}),
        metrics={
            "train": {
                **norm_metrics(corrected, 1.0),
                "rms_error": float(np.sqrt(np.mean(error**2))),
            }
        },
        details={"sides": seen, "still_samples": int(still.sum())},
    )


def minmax_map(raw: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per-axis (max + min)/2 bias and half-range scale ([1], Eq. 3), onto the unit sphere."""
    high, low = raw.max(axis=0), raw.min(axis=0)
    half_range = (high - low) / 2
    if np.any(half_range <= 0):
        axis = AXES[int(np.argmin(half_range))]
        raise DegenerateDataError(
            f"the {axis} axis never changes: turn the sensor until each axis passes its maximum "
            "and minimum"
        )
    A = np.diag(1 / half_range)
    return A, -A @ ((high + low) / 2)


def fit_minmax(
    raw: ArrayLike,
    reference_magnitude: float,
    unit: str,
    sensor: str = "mag",
    raw_unit: str = "counts",
) -> Calibration:
    """The lab's naive magnetometer calibration from each axis's extremes."""
    samples = as_samples(raw, f"{sensor} samples")
    require_samples(len(samples), 6, f"{sensor} samples", "min/max fit")
    A, b = minmax_map(samples)
    A, b = reference_magnitude * A, reference_magnitude * b
    half_range = 1 / np.diag(A) * reference_magnitude
    metrics = {"train": norm_metrics(samples @ A.T + b, reference_magnitude)}
    rms = metrics["train"]["norm_rms_pct"]
    warnings = []
    if rms > POOR_NORM_RMS_PCT:
        warnings.append(
            f"norm RMS {rms:.1f}% is above {POOR_NORM_RMS_PCT}%: the corrected samples are not "
            "on one sphere; min/max takes each axis's two extremes as +-F, so one noisy or "
            "missed extreme sets a whole axis: turn every axis slowly along the field and "
            "against it, away from iron, or fit a tumble (`fit tumble`), which uses every sample"
        )
    return Calibration(
        sensor=sensor,
        A=A,
        b=b,
        raw_unit=raw_unit,
        unit=unit,
        reference_magnitude=reference_magnitude,
        algorithm=Algorithm("minmax"),
        metrics=metrics,
        details={
            "bias_counts": (-b / np.diag(A)).tolist(),
            "half_range_counts": half_range.tolist(),
        },
        warnings=tuple(warnings),
    )
