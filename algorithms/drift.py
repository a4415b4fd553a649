"""Whether the field changed while a tumble was recorded: the corrected magnitude at the same
orientations, in the recording's second half against its first (or in a separate validation
recording against the training one).

A static calibration's error depends on the orientation alone, so two samples pointing the same
way read the same corrected magnitude up to noise, however far apart in time. Where they do not,
the sensor or its surroundings changed in between, and no single calibration fits both parts: the
residual it leaves is the change, not a poor fit. A fit's norm RMS cannot tell the two apart; this
can. Two changes have a signature:
- the field's strength or the sensor's scale (iron moved near the bench, an accelerometer warmed
  up): every orientation reads the same fraction weaker or stronger;
- an offset in the sensor's own frame (a motor or a current switched on beside a magnetometer, an
  accelerometer's bias warming): the directions towards the shift read stronger and the opposite
  ones weaker, by the shift times the cosine between them. It is measured only where the pairs
  point all ways; from a few orientations it cannot be told from a change of strength.
"""

from typing import Any

import numpy as np
import scipy
from numpy.typing import NDArray

from tumblecal.algorithms.coverage import row_norms
from tumblecal.algorithms.ellipsoid import robust_sigma

MATCH_ANGLE_DEG = 5.0  # a pair points the same way to within this
MOST_PER_PART = 5000  # samples drawn from each part: enough pairs, a few ms on any recording
MIN_PAIRS = 20
# the offset is fitted only where the pairs' directions spread this far along every axis: the
# smallest eigenvalue of their covariance, a third of a full sphere's (1/3); a hemisphere's is
# about 0.08, and the holds of ../shared/data's AccelUncal.csv reach 0.001
MIN_DIRECTION_SPREAD = 0.1
POOR_DRIFT_PCT = 3.0  # real tumbles change by under 2.6%, but MagUncal.csv by 15% (../shared/data)
SIGNIFICANCE = 4.0  # standard errors a change must also exceed

ADVICE = {
    "mag": "keep iron, magnets and currents near the sensor as they will be in use; record again",
    "accel": "let the sensor warm up, then record again",
}


def _pairs(
    early: NDArray[np.float64],
    late: NDArray[np.float64],
    A: NDArray[np.float64],
    b: NDArray[np.float64],
    seed: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64], int]:
    """Each late sample with the nearest early one pointing within MATCH_ANGLE_DEG of it: their
    norm ratios (late / early - 1), the late samples' directions, and how many distinct early
    samples the pairs use."""
    rng = np.random.default_rng(seed)
    drawn = []  # (norms, directions) of at most MOST_PER_PART samples of each
    for part in (early, late):
        if len(part) > MOST_PER_PART:
            part = part[np.sort(rng.choice(len(part), MOST_PER_PART, replace=False))]
        corrected = part @ A.T + b
        norms = row_norms(corrected)
        keep = norms > 0
        drawn.append((norms[keep], corrected[keep] / norms[keep, None]))
    (early_norms, early_directions), (late_norms, late_directions) = drawn
    if not len(early_norms) or not len(late_norms):
        return np.empty(0), np.empty((0, 3)), 0
    chord = 2 * np.sin(np.radians(MATCH_ANGLE_DEG) / 2)
    distance, nearest = scipy.spatial.KDTree(early_directions).query(
        late_directions, distance_upper_bound=chord
    )
    paired = np.isfinite(distance)
    matched = nearest[paired]
    ratios = late_norms[paired] / early_norms[matched] - 1
    return ratios, late_directions[paired], len(np.unique(matched))


def _offset_shift(
    ratios: NDArray[np.float64],
    directions: NDArray[np.float64],
    change: float,
    sigma: float,
    inflation: float,
) -> tuple[NDArray[np.float64], float] | None:
    """The sensor-frame offset d (3,) in `ratios = c + d . direction`, robustly (soft L1, from
    the ratios' median `change` at their scale `sigma`), and its largest principal standard
    error; None unless the directions point all ways."""
    if np.linalg.eigvalsh(np.cov(directions.T))[0] < MIN_DIRECTION_SPREAD:
        return None
    design = np.column_stack([np.ones(len(ratios)), directions])
    solution = scipy.optimize.least_squares(
        lambda p: design @ p - ratios,
        [change, 0.0, 0.0, 0.0],
        loss="soft_l1",
        f_scale=max(sigma, 1e-12),
    ).x
    scale = robust_sigma(design @ solution - ratios)
    covariance = inflation * scale**2 * np.linalg.inv(design.T @ design)
    return solution[1:], float(np.sqrt(np.linalg.eigvalsh(covariance[1:, 1:])[-1]))


def norm_drift(
    early: NDArray[np.float64],
    late: NDArray[np.float64],
    A: NDArray[np.float64],
    b: NDArray[np.float64],
    seed: int = 0,
) -> dict[str, Any]:
    """How the corrected field `A @ raw + b` changed from `early` samples to `late` ones: the
    two halves of a recording, or a training recording and a later validation one.

    Each late sample is paired with the nearest early sample that points within MATCH_ANGLE_DEG
    of it. The change of strength is the median of the pairs' norm ratios (late / early - 1);
    the offset's shift is fitted to them as `ratio = c + shift . direction` where the pairs
    point all ways (MIN_DIRECTION_SPREAD), both in % of the field. The standard errors (of a
    median; of a robust fit, from the MAD) count each early sample once however many pairs it is
    in (a hold's samples all pair with the same few), but take successive samples as
    independent: on a recording sampled faster than its noise changes they are lower bounds.

    Parameters
    ----------
    early, late : (n, 3) and (m, 3) raw samples
    A : (3, 3), b : (3,) the calibration

    Returns
    -------
    {"change_pct", "std_error_pct", "offset_shift_pct" (3,), "offset_std_error_pct", "pairs",
    "match_angle_deg"}; None for what fewer than MIN_PAIRS pairs, or pairs pointing too few
    ways (the offset), cannot fix.
    """
    ratios, directions, independent = _pairs(early, late, A, b, seed)
    result: dict[str, Any] = {
        "change_pct": None,
        "std_error_pct": None,
        "offset_shift_pct": None,
        "offset_std_error_pct": None,
        "pairs": len(ratios),
        "match_angle_deg": MATCH_ANGLE_DEG,
    }
    if len(ratios) < MIN_PAIRS:
        return result
    change, sigma = float(np.median(ratios)), robust_sigma(ratios)
    inflation = len(ratios) / min(len(ratios), independent)
    # a median's standard error is sqrt(pi/2) times a mean's, under Gaussian noise
    result["change_pct"] = 100 * change
    result["std_error_pct"] = float(100 * sigma * np.sqrt(np.pi / 2 * inflation / len(ratios)))
    shift = _offset_shift(ratios, directions, change, sigma, inflation)
    if shift is not None:
        result["offset_shift_pct"] = (100 * shift[0]).tolist()
        result["offset_std_error_pct"] = 100 * shift[1]
    return result


def drift_within(
    raw: NDArray[np.float64], A: NDArray[np.float64], b: NDArray[np.float64], seed: int = 0
) -> dict[str, Any]:
    """`norm_drift` from the first half of a recording (n, 3, in time order) to its second."""
    return norm_drift(raw[: len(raw) // 2], raw[len(raw) // 2 :], A, b, seed)


def _beyond(value: float | None, error: float | None) -> bool:
    return (
        value is not None
        and error is not None
        and value > max(POOR_DRIFT_PCT, SIGNIFICANCE * error)
    )


def drifted(drift: dict[str, Any]) -> bool:
    """Whether the strength changed by more than POOR_DRIFT_PCT and SIGNIFICANCE errors."""
    change = drift["change_pct"]
    return _beyond(None if change is None else abs(change), drift["std_error_pct"])


def offset_moved(drift: dict[str, Any]) -> bool:
    """Whether the offset moved by more than POOR_DRIFT_PCT and SIGNIFICANCE errors."""
    shift = drift.get("offset_shift_pct")
    size = None if shift is None else float(np.linalg.norm(shift))
    return _beyond(size, drift.get("offset_std_error_pct"))


# a fit's drift metrics, and between what each compares: (strength, offset, when, what fits)
ACROSS = {
    "drift": (
        "in the second half of the recording than in the first",
        "from the first half of the recording to the second",
        "while recording",
        "both halves",
    ),
    "validation_drift": (
        "in the validation recording than in the training one",
        "from the training recording to the validation one",
        "between the two recordings",
        "both",
    ),
}


def drift_warnings(metrics: dict[str, Any], sensor: str) -> list[str]:
    """The warnings of every drift metric in a fit's `metrics`, with what to do about them."""
    found = []
    for key, (stronger, moved, when, fits) in ACROSS.items():
        drift = metrics.get(key)
        if drift is None:
            continue
        said = []
        if drifted(drift):
            change = drift["change_pct"]
            said.append(
                f"the field read {abs(change):.1f}% {'weaker' if change < 0 else 'stronger'} "
                f"{stronger}, at the same orientations"
            )
        if offset_moved(drift):
            shift = np.asarray(drift["offset_shift_pct"])
            axis = int(np.argmax(np.abs(shift)))
            said.append(
                f"the sensor's offset moved by {np.linalg.norm(shift):.1f}% of the field "
                f"{moved}, mostly towards {'-' if shift[axis] < 0 else '+'}{'xyz'[axis]}"
            )
        found += [
            f"{what}: the sensor or its surroundings changed {when}, and no one calibration "
            f"fits {fits}; {ADVICE.get(sensor, 'record again')}"
            for what in said
        ]
    return found
