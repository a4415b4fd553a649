"""The tumble's gates: what refuses a tumble before any fit, and what rejects a fitted model.

References
----------
.. [1] ArduPilot CompassCalibrator: coverage gating and plausibility bounds (diagonals 0.2..5,
   |off-diagonals| < 1) with a named reason on failure.
.. [2] MATLAB magcal `auto`: keep the richer fit only if it is a real, positive-definite ellipsoid.
"""

from typing import Any

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.coverage import coverage_summary
from tumblecal.algorithms.ellipsoid import (
    GEOMETRIC_SUBSET,
    MAX_CENTRE_ERROR,
    UnitSphereMap,
    normalisation,
    parameter_std_errors,
)
from tumblecal.algorithms.errors import DegenerateDataError

MIN_SECTIONS_SHARE = 0.15  # below this the centre itself is not determined
MIN_HOLD_SPREAD = 0.03
FLATNESS_LIMIT = 0.15  # smallest / largest principal spread of a tumble
MAX_RADIUS_PER_SPREAD = 5.0  # samples on a hemisphere spread 0.87 radii, on a 30-degree cap 0.25


def check_spread(raw: NDArray[np.float64]) -> None:
    """Refuse a flat tumble (samples near a plane: turned about one axis only)."""
    sample = raw[:: max(1, len(raw) // GEOMETRIC_SUBSET)]  # a plane shows in any even sample
    spread = np.linalg.svd(sample - sample.mean(axis=0), compute_uv=False)
    if spread[0] == 0:
        raise DegenerateDataError(
            "every sample reads the same: the sensor did not move (or its readings are stuck); "
            "turn it through every direction while recording"
        )
    if spread[2] / spread[0] < FLATNESS_LIMIT:
        raise DegenerateDataError(
            f"the tumble is flat: the samples lie near a plane (spread ratio "
            f"{spread[2] / spread[0]:.3f} < {FLATNESS_LIMIT}), so the sensor turned "
            "about one axis only or stayed on one side; rotate it about all three axes"
        )


def refuse_one_sided(directions: NDArray[np.float64], still: bool) -> dict[str, Any]:
    """Refuse directions (n, 3) that cover too little of the sphere to fix even a centre.

    A continuous tumble is judged by the sections it visits; still holds, one direction each,
    by their spread: the smallest eigenvalue of the mean of `d d^T` (1/3 when all-round).
    Returns the coverage summary.
    """
    coverage = coverage_summary(directions)
    share = coverage["sections_share"]
    if not still and share < MIN_SECTIONS_SHARE:
        raise DegenerateDataError(
            f"only {100 * share:.0f}% of the sphere is covered ({coverage['sections_visited']} of "
            "80 sections): the tumble is one-sided; point the sensor in every direction"
        )
    if still:
        spread = float(np.linalg.eigvalsh(directions.T @ directions / len(directions))[0])
        if spread < MIN_HOLD_SPREAD:
            raise DegenerateDataError(
                f"the still orientations are one-sided (spread {spread:.3f} < {MIN_HOLD_SPREAD}):"
                " hold the sensor still facing every direction, upside down too"
            )
    return coverage


def collapse_problem(A: NDArray[np.float64], samples: NDArray[np.float64]) -> str | None:
    """The radial residual also falls towards zero as A -> 0 with |b| = 1: a huge sphere through
    a small patch of samples, which maps every reading to one point. A's size is |det A|^(1/3),
    the geometric mean of its eigenvalues."""
    radii = 1 / (float(np.abs(np.linalg.det(A))) ** (1 / 3) * normalisation(samples)[1])
    if radii > MAX_RADIUS_PER_SPREAD:
        return (
            f"the fitted field is {radii:.3g} times the samples' spread, so they cover too "
            "little of it to fix its size"
        )
    return None


def plausibility_problem(fit: UnitSphereMap, samples: NDArray[np.float64]) -> str | None:
    """Why a unit-sphere map of `samples` is implausible [1, 2], or None when it passes."""
    eigenvalues = np.linalg.eigvalsh((fit.A + fit.A.T) / 2)
    if np.any(eigenvalues <= 0):
        return "the fitted ellipsoid is not positive definite"
    scale = float(np.exp(np.mean(np.log(eigenvalues))))
    collapse = collapse_problem(fit.A, samples)
    if collapse is not None:
        return collapse
    normalised = fit.A / scale
    diagonal = np.diag(normalised)
    if np.any(diagonal < 0.2) or np.any(diagonal > 5):
        return f"a scale factor is outside 0.2..5 ({np.round(diagonal, 3).tolist()})"
    off_diagonal = normalised[~np.eye(3, dtype=bool)]
    if np.any(np.abs(off_diagonal) >= 1):
        return "an off-diagonal term is 1 or more"
    centre = -np.linalg.solve(fit.A, fit.b)
    if np.linalg.norm(centre) * scale > 50:
        return "the offset is more than 50 field radii"
    if not fit.converged:
        return "the refinement did not converge"
    return None


def undetermined_problem(
    fit: UnitSphereMap, samples: NDArray[np.float64], model: str
) -> str | None:
    """Why `samples` cannot pin down `fit`'s centre (a cap of a few degrees, say), or None.

    A cap that the noise thickens fits a small sphere as well as the true one: only the
    parameters' standard errors show that nothing decided between them.
    """
    errors = parameter_std_errors(samples, fit.A, fit.b, model)
    if errors is None:
        return "the samples leave the fit undetermined"
    worst = max(errors["b"])
    if worst > MAX_CENTRE_ERROR:
        return f"the samples fix its centre only to +-{100 * worst:.0f}% of the field"
    return None
