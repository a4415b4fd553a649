"""Which model a tumble that reaches too little of the sphere to fix the full one should keep.

Mallows' Cp carried to the sphere (see `partial_choice`): each model's expected error over every
direction, the unvisited ones too, from its parameters' covariance and its difference from the
richer models.
"""

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.ellipsoid import (
    SPHERE_DIRECTIONS,
    UnitSphereMap,
    correction_std_error,
    norm_change,
)
from tumblecal.algorithms.tumble_rows import SETTLED_HOLDS

# the largest RMS standard error over the sphere of a full ellipsoid's corrected norm, under
# partial coverage; past a few percent the linear estimate of it fails (on simulated 4 s
# captures at 1% noise, a 3% limit let through fits 20% off)
PARTIAL_CORRECTION_LIMIT = 0.02


@dataclass(frozen=True, eq=False)
class ChoiceBasis:
    """What `partial_choice` weighs the fits on, and why there is a choice to make."""

    samples: NDArray[np.float64]  # those the fits were refined on
    weights: NDArray[np.float64] | None  # and their weights (see `stillness.motion_weights`)
    share: float  # of the sphere's sections the samples (or the still ones) reach
    holds: int | None  # the distinct still sections, where the samples are still holds
    # the models the linear estimate of the error is trusted for only to
    # PARTIAL_CORRECTION_LIMIT: the full ellipsoid; under still holds, also the diagonal, as
    # the moving samples weighted in bias a fit by their own acceleration, which its
    # covariance does not see
    limited: tuple[str, ...]

    @property
    def why(self) -> str:
        if self.holds is None:
            return f"coverage {100 * self.share:.0f}% of the sphere"
        return f"{self.holds} distinct still orientations (fewer than {SETTLED_HOLDS})"

    @property
    def remedy(self) -> str:
        if self.holds is None:
            return "turn the sensor through the directions it missed for the full model"
        return f"hold the sensor still in {SETTLED_HOLDS} places or more for the full model"


def partial_choice(
    kept: dict[str, UnitSphereMap],
    basis: ChoiceBasis,
    notes: list[str],
    choice: dict[str, Any],
) -> str:
    """Of the plausible fits, richest first, of a tumble that covers under half the sphere (or
    holds still in too few places to fix the full model alone), the model whose correction has
    the least expected error over the whole sphere.

    That is Mallows' Cp carried to the sphere: a richer model's expected squared error there is
    its own variance (`correction_std_error`); a simpler one's is its squared difference from
    the richer, less the part of that which the richer one's extra variance explains, plus its
    own variance. A `basis.limited` model the samples fix to no better than
    PARTIAL_CORRECTION_LIMIT is left out: that loose, the linear estimate of its error no
    longer holds.
    """
    errors = {
        m: correction_std_error(basis.samples, fit, m, basis.weights) for m, fit in kept.items()
    }
    fixed = {  # the models whose error the estimate is trusted for, richest first
        m: e
        for m, e in errors.items()
        if e is not None and (m not in basis.limited or e <= PARTIAL_CORRECTION_LIMIT)
    }
    reasons: list[str] = []
    chosen = next(iter(fixed), list(kept)[-1])
    differences: dict[str, float] = {}
    for simpler in list(fixed)[1:]:
        change = norm_change(kept[chosen], kept[simpler], directions=SPHERE_DIRECTIONS)
        differences[simpler] = float(np.sqrt(np.mean(change**2)))
        richer, error = chosen, fixed[chosen]
        if differences[simpler] ** 2 > 2 * (error**2 - fixed[simpler] ** 2):
            break
        reasons.append(
            f"the {richer} and {simpler} models correct all directions "
            f"{100 * differences[simpler]:.2f}% apart, which the {richer} one's own "
            f"+-{100 * error:.2f}% there accounts for"
        )
        chosen = simpler
    passed_over = list(kept)[: list(kept).index(chosen)]
    reasons[:0] = [
        f"the samples fix the {m} model's correction only to +-{100 * e:.2f}% over all "
        f"directions (more than {100 * PARTIAL_CORRECTION_LIMIT:g}%)"
        if e is not None
        else f"the samples leave the {m} model undetermined"
        for m, e in errors.items()
        if m in passed_over and m not in fixed
    ]
    choice.update(
        {
            "coverage_share": basis.share,
            "still_orientations": basis.holds,
            "correction_std_error_pct": {
                m: None if e is None else 100 * e for m, e in errors.items()
            },
            "difference_from_richer_pct": {m: 100 * d for m, d in differences.items()},
            "limit_pct": 100 * PARTIAL_CORRECTION_LIMIT,
            "limited_models": list(basis.limited),
            "model": chosen,
        }
    )
    if reasons:
        notes.append(
            f"{basis.why}: {'; '.join(reasons)}: fitted the {chosen} model instead; " + basis.remedy
        )
    return chosen
