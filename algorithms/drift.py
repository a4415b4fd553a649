"""Whether the field changed while a tumble was recorded: the corrected magnitude at the same
orientations, in the recording's second half against its first (or in a separate validation
recording against the training one).

A static calibration's error depends on the orientation alone, so two samples pointing the same
way read the same corrected magnitude up to noise, however far apart in time. Where every
orientation reads weaker or stronger later, the field or the sensor's scale changed in between
(iron moved near the bench, an accelerometer warmed up), and no single calibration fits both
parts: the residual it leaves is the change, not a poor fit. A fit's norm RMS cannot tell the
two apart; this can.
"""

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import KDTree

from tumblecal.algorithms.coverage import row_norms

MATCH_ANGLE_DEG = 5.0  # a pair points the same way to within this
MOST_PER_PART = 5000  # samples drawn from each part: enough pairs, a few ms on any recording
MIN_PAIRS = 20
POOR_DRIFT_PCT = 3.0  # real tumbles change by under 2.6%, but MagUncal.csv by 15% (../shared/data)
SIGNIFICANCE = 4.0  # standard errors the change must also exceed

ADVICE = {
    "mag": "keep iron, magnets and currents unchanged near the sensor and record again",
    "accel": "let the sensor warm up, then record again",
}


def norm_drift(
    early: NDArray[np.float64],
    late: NDArray[np.float64],
    A: NDArray[np.float64],
    b: NDArray[np.float64],
    seed: int = 0,
) -> dict[str, Any]:
    """The change of the corrected magnitude `|A @ raw + b|` from `early` samples to `late` ones:
    the two halves of a recording, or a training recording and a later validation one.

    Each late sample is paired with the nearest early sample that points within MATCH_ANGLE_DEG
    of it; the change is the median of the pairs' norm ratios (late / early - 1), in %. Its
    standard error (a median's, from the ratios' MAD) counts each early sample once however many
    pairs it is in (a hold's samples all pair with the same few), but takes successive samples
    as independent: on a recording sampled faster than its noise changes it is a lower bound.

    Parameters
    ----------
    early, late : (n, 3) and (m, 3) raw samples
    A : (3, 3), b : (3,) the calibration

    Returns
    -------
    {"change_pct", "std_error_pct", "pairs", "match_angle_deg"}; the change and its error are
    None when fewer than MIN_PAIRS orientations were visited in both.
    """
    result: dict[str, Any] = {
        "change_pct": None,
        "std_error_pct": None,
        "pairs": 0,
        "match_angle_deg": MATCH_ANGLE_DEG,
    }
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
        return result
    chord = 2 * np.sin(np.radians(MATCH_ANGLE_DEG) / 2)
    distance, nearest = KDTree(early_directions).query(late_directions, distance_upper_bound=chord)
    paired = np.isfinite(distance)
    result["pairs"] = int(paired.sum())
    if result["pairs"] < MIN_PAIRS:
        return result
    matched = nearest[paired]
    ratios = late_norms[paired] / early_norms[matched] - 1
    change = float(np.median(ratios))
    sigma = 1.4826 * float(np.median(np.abs(ratios - change)))
    # a median's standard error is sqrt(pi/2) times a mean's, under Gaussian noise
    independent = min(result["pairs"], len(np.unique(matched)))
    result["change_pct"] = 100 * change
    result["std_error_pct"] = float(100 * np.sqrt(np.pi / 2) * sigma / np.sqrt(independent))
    return result


def drifted(drift: dict[str, Any]) -> bool:
    """Whether `norm_drift`'s change exceeds POOR_DRIFT_PCT and SIGNIFICANCE standard errors."""
    change, error = drift["change_pct"], drift["std_error_pct"]
    return change is not None and abs(change) > max(POOR_DRIFT_PCT, SIGNIFICANCE * error)


def drift_within(
    raw: NDArray[np.float64], A: NDArray[np.float64], b: NDArray[np.float64], seed: int = 0
) -> dict[str, Any]:
    """`norm_drift` from the first half of a recording (n, 3, in time order) to its second."""
    return norm_drift(raw[: len(raw) // 2], raw[len(raw) // 2 :], A, b, seed)


# a fit's drift metrics, and what changed between what in each
ACROSS = {
    "drift": (
        "in the second half of the recording than in the first",
        "while recording",
        "both halves",
    ),
    "validation_drift": (
        "in the validation recording than in the training one",
        "between the two recordings",
        "both",
    ),
}


def drift_warning(drift: dict[str, Any], sensor: str, key: str = "drift") -> str | None:
    """The warning a fit gives when the field `drifted`, with what to do about it; `key` names
    the metric (see ACROSS)."""
    if not drifted(drift):
        return None
    change = drift["change_pct"]
    where, when, fits = ACROSS[key]
    return (
        f"the field read {abs(change):.1f}% {'weaker' if change < 0 else 'stronger'} {where}, "
        f"at the same orientations: the sensor or its surroundings changed {when}, and no one "
        f"calibration fits {fits}; {ADVICE.get(sensor, 'record again')}"
    )


def drift_warnings(metrics: dict[str, Any], sensor: str) -> list[str]:
    """The warnings of every drift metric in a fit's `metrics`."""
    found = (drift_warning(metrics[key], sensor, key) for key in ACROSS if key in metrics)
    return [said for said in found if said]
