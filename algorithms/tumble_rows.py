"""Which rows of a tumble train and validate its fit: the split, and an accelerometer's holds."""

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tumblecal.algorithms.checks import as_samples
from tumblecal.algorithms.coverage import SECTIONS, section_of
from tumblecal.algorithms.ellipsoid import (
    GEOMETRIC_SUBSET,
    MODEL_PARAMETERS,
    map_size,
    sphere_fit,
)
from tumblecal.algorithms.split import repeated_share, split_samples
from tumblecal.algorithms.stillness import (
    StillnessOptions,
    motion_weights,
    rate_from_times,
    static_mask,
    window_spread,
)

if TYPE_CHECKING:
    from tumblecal.algorithms.tumble import TumbleOptions

# distinct still sections: under one per unknown of the sphere every sample is fitted instead;
# from twice the full model's unknowns the holds alone fix it, and in between each model is
# fitted and one chosen
MIN_HOLDS = 4
SETTLED_HOLDS = 18
# validation rows that repeat training rows exactly, past which both are one recording: two
# tumbles recorded apart repeat under 0.1% (the simulated BNO055's, in its counts)
REPEATED_LIMIT = 0.5


def sampled(samples: NDArray[np.float64], seed: int) -> NDArray[np.float64]:
    """At most GEOMETRIC_SUBSET of `samples`, chosen at random: all that a start, a gate or a
    stillness threshold needs of a long recording."""
    if len(samples) <= GEOMETRIC_SUBSET:
        return samples
    return samples[np.random.default_rng(seed).choice(len(samples), GEOMETRIC_SUBSET, False)]


@dataclass(frozen=True, eq=False)
class TumbleRows:
    """Which rows train and validate a tumble fit, and how they were chosen."""

    train: NDArray[np.intp]
    validation: NDArray[np.intp]
    source: NDArray[np.float64]  # the recording the validation rows index
    split: dict[str, Any]
    static_only: bool
    # what the default's geometric fit refines on when static_only: the still rows and the
    # moving rows in orientations no hold reached, with each one's weight (how little it moves)
    weighted: tuple[NDArray[np.intp], NDArray[np.float64]] | None = None
    # the accelerometer's still rows of the recording and of `source`, where holds were sought:
    # its drift is read on them alone, as motion changes its norm from one moment to the next
    at_rest: tuple[NDArray[np.bool_], NDArray[np.bool_]] | None = None


@dataclass(frozen=True, eq=False)
class Holds:
    """Where a tumble (n, 3, in time order) was held still, and where each sample points."""

    still: NDArray[np.bool_]  # (n,) at rest (`stillness.static_mask`)
    sections: NDArray[np.intp]  # (n,) of 80, about the centre of a sphere fit to the samples
    weights: NDArray[np.float64]  # (n,) in a fit (`stillness.motion_weights`)
    rate_hz: float

    def held(self, rows: NDArray[np.intp]) -> NDArray[np.bool_]:
        """The sections (SECTIONS,) a still one of `rows` points into: their count is the
        distinct orientations the accelerometer's default fit weighs its models by."""
        held = np.zeros(SECTIONS, dtype=bool)
        held[self.sections[rows[self.still[rows]]]] = True
        return held


def find_holds(
    samples: NDArray[np.float64], t_s: ArrayLike | None, rate_hz: float = 100.0, seed: int = 0
) -> Holds:
    """The holds of a tumble; `rate_hz` where it has no timestamps `t_s`. Raises
    DegenerateDataError where the samples fix no sphere."""
    start = sphere_fit(sampled(samples, seed))
    magnitude = 1.0 / map_size(start.A)
    rate = rate_from_times(None if t_s is None else np.asarray(t_s, dtype=np.float64), rate_hz)
    spread = window_spread(samples, rate)
    corrected = samples @ start.A.T + start.b
    norms = np.maximum(np.linalg.norm(corrected, axis=1, keepdims=True), 1e-300)
    return Holds(
        still=static_mask(samples, rate, magnitude, spread=spread),
        sections=section_of(corrected / norms),  # one per sample, where unit_directions drops 0s
        weights=motion_weights(spread, magnitude),
        rate_hz=rate,
    )


def split_rows(
    samples: NDArray[np.float64],
    validation: ArrayLike | None,
    options: "TumbleOptions",
    sensor: str,
    warnings: list[str],
) -> TumbleRows:
    """Every row, split into training and validation (or beside the separate validation
    recording, said in `warnings` where it repeats the training one)."""
    if validation is None:
        split = split_samples(len(samples), options.holdout, options.split_mode, options.seed)
        return TumbleRows(split.train, split.validation, samples, split.to_dict(), False)
    source = as_samples(validation, f"{sensor} validation samples")
    repeated = repeated_share(samples, source, options.seed)
    split_info = {
        "mode": "separate",
        "train_samples": len(samples),
        "validation_samples": len(source),
        "repeated_share": repeated,
    }
    if repeated >= REPEATED_LIMIT:
        warnings.append(
            f"{100 * repeated:.0f}% of the validation samples repeat training samples "
            "exactly: the validation recording holds the training one (one file given "
            "twice?), so its numbers say nothing of new samples; validate on a tumble "
            "recorded apart"
        )
    return TumbleRows(np.arange(len(samples)), np.arange(len(source)), source, split_info, False)


def still_rows(
    samples: NDArray[np.float64],
    times: NDArray[np.float64] | None,
    every: TumbleRows,
    validation_t_s: ArrayLike | None,
    options: "TumbleOptions",
    warnings: list[str],
) -> TumbleRows:
    """Of `every` row, the still ones, where there are enough of them in enough orientations;
    else say so in `warnings` and keep all.

    The still rows train (gates, metrics) and validate; the default's fit also hears, with a
    small weight, the moving rows pointing where no hold did (`stillness.motion_weights`): a
    tumble whose holds miss part of the sphere is then not extrapolated from the holds alone."""
    source, all_train, all_validation = every.source, every.train, every.validation
    holds = find_holds(samples, times, options.rate_hz, options.seed)
    other_holds = (
        holds
        if source is samples
        else find_holds(source, validation_t_s, options.rate_hz, options.seed)
    )
    split_info = dict(every.split)
    at_rest = holds.still, other_holds.still
    mask = holds.still
    still_train = all_train[mask[all_train]]
    held = holds.held(all_train)
    # moving samples only where no hold was: elsewhere their motion would bias what holds fix
    weighted = all_train[mask[all_train] | ~held[holds.sections[all_train]]]
    stillness = {
        "rate_hz": holds.rate_hz,
        "static": int(mask.sum()),
        "samples": len(mask),
        "orientations": int(held.sum()),
        "moving_fitted": len(weighted) - len(still_train),
    }
    split_info["stillness"] = {**StillnessOptions().to_dict(), **stillness}
    enough = len(still_train) >= max(2 * MODEL_PARAMETERS["ellipsoid"], 0.1 * len(all_train))
    if not enough or stillness["orientations"] < MIN_HOLDS:
        found = (
            f"only {len(still_train)} of {len(all_train)} training samples are still, in "
            f"{stillness['orientations']} orientation(s)"
            if len(still_train)
            else "no training sample is still (the sensor moved throughout"
            + (
                f", or the samples, untimed and taken as {options.rate_hz:g} Hz, are further "
                "apart: then give their rate"
                if times is None
                else ""
            )
            + ")"
        )
        warnings.append(
            f"{found}: fitted every sample, motion included; hold the sensor still for a moment "
            "at each orientation"
        )
        return TumbleRows(all_train, all_validation, source, split_info, False, at_rest=at_rest)
    still_validation = all_validation[other_holds.still[all_validation]]
    reached = int(other_holds.held(all_validation).sum())
    # fewer still samples than the full model has unknowns make an RMS a handful's luck; past
    # that they validate, however few of the whole they are: a brisk tumble's moving samples,
    # validated on, read its motion (10% on an emulated one whose holds read 1%)
    few = len(still_validation) < min(len(all_validation), 2 * MODEL_PARAMETERS["ellipsoid"])
    split_info["stillness"]["validation_still"] = not few
    split_info["stillness"]["validation_orientations"] = reached
    if few:
        warnings.append(
            f"only {len(still_validation)} of the {len(all_validation)} validation samples are "
            "still: validated on all of them, motion included; hold still at a few orientations "
            "in the validation part too"
        )
        still_validation = all_validation
    elif reached < MIN_HOLDS:
        warnings.append(
            f"the {len(still_validation)} still validation samples were held in "
            f"{reached} orientation(s): the validation numbers vouch for the fit there alone; "
            "hold still at a few more orientations in the validation part"
        )
    return TumbleRows(
        still_train,
        still_validation,
        source,
        split_info,
        True,
        (weighted, holds.weights[weighted]),
        at_rest,
    )
