"""Step 4 of the lab: the tumble test, an ellipsoid calibration of an accelerometer or magnetometer.

The default method is a robust geometric fit started from a direct ellipsoid fit, gated on coverage
and plausibility, falling back to fewer parameters (diagonal, then sphere) with a stated reason.

References
----------
.. [1] ArduPilot CompassCalibrator: coverage gating and plausibility bounds (diagonals 0.2..5,
   |off-diagonals| < 1) with a named reason on failure.
.. [2] MATLAB magcal `auto`: keep the richer fit only if it is a real, positive-definite ellipsoid.
"""

from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tumblecal.algorithms.checks import as_samples, require_samples
from tumblecal.algorithms.coverage import (
    SECTIONS,
    coverage_summary,
    fixed_centre,
    gap_error_pct,
    section_of,
    sections_summary,
    unit_directions,
)
from tumblecal.algorithms.drift import (
    drift_warnings,
    drift_within,
    norm_drift,
)
from tumblecal.algorithms.ellipsoid import (
    GEOMETRIC_SUBSET,
    MAX_CENTRE_ERROR,
    MODEL_PARAMETERS,
    SPHERE_DIRECTIONS,
    UnitSphereMap,
    correction_std_error,
    geometric_fit,
    li_griffiths,
    map_size,
    norm_change,
    normalisation,
    parameter_std_errors,
    sphere_fit,
    symmetric_form,
)
from tumblecal.algorithms.errors import CalibrationError, DegenerateDataError
from tumblecal.algorithms.ils import iterated_least_squares
from tumblecal.algorithms.metrics import POOR_GAP_ERROR_PCT, POOR_NORM_RMS_PCT, norm_metrics
from tumblecal.algorithms.result import Algorithm, Calibration
from tumblecal.algorithms.simulate import Tumble
from tumblecal.algorithms.six_position import minmax_map
from tumblecal.algorithms.split import repeated_share, split_samples
from tumblecal.algorithms.stillness import (
    StillnessOptions,
    motion_weights,
    rate_from_times,
    static_mask,
    window_spread,
)

METHODS = ("default", "ils", "li-griffiths", "diag", "sphere", "minmax")
MIN_SECTIONS_SHARE = 0.15  # below this the centre itself is not determined
MODELS = ("ellipsoid", "diag", "sphere")  # richest first
# under this share of sections a tumble's fit is chosen by its expected error over the sphere
ELLIPSOID_SECTIONS_SHARE = 0.5
# the largest RMS standard error over the sphere of a full ellipsoid's corrected norm, under
# partial coverage; past a few percent the linear estimate of it fails (on simulated 4 s
# captures at 1% noise, a 3% limit let through fits 20% off)
PARTIAL_CORRECTION_LIMIT = 0.02
MIN_HOLD_SPREAD = 0.03
# distinct still sections: under one per unknown of the sphere every sample is fitted instead;
# from twice the full model's unknowns the holds alone fix it, and in between each model is
# fitted and one chosen
MIN_HOLDS = 4
SETTLED_HOLDS = 18
# validation rows that repeat training rows exactly, past which both are one recording: two
# tumbles recorded apart repeat under 0.1% (the simulated BNO055's, in its counts)
REPEATED_LIMIT = 0.5
FLATNESS_LIMIT = 0.15  # smallest / largest principal spread of a tumble
MAX_RADIUS_PER_SPREAD = 5.0  # samples on a hemisphere spread 0.87 radii, on a 30-degree cap 0.25


@dataclass(frozen=True)
class TumbleOptions:
    """How to fit a tumble; recorded in the result's algorithm options."""

    method: str = "default"
    holdout: float = 0.3
    split_mode: str = "time"
    seed: int = 0
    static_only: bool | None = None  # None: for the accelerometer under the default method
    rate_hz: float = 100.0  # used where the samples carry no timestamps
    max_iterations: int = 20  # the course's ILS runs 2 to 20 steps
    robust: bool = True


def check_spread(raw: NDArray[np.float64]) -> None:
    """Refuse a flat tumble (samples near a plane: turned about one axis only)."""
    sample = raw[:: max(1, len(raw) // GEOMETRIC_SUBSET)]  # a plane shows in any even sample
    spread = np.linalg.svd(sample - sample.mean(axis=0), compute_uv=False)
    if spread[0] == 0 or spread[2] / spread[0] < FLATNESS_LIMIT:
        raise DegenerateDataError(
            f"the tumble is flat: the samples lie near a plane (spread ratio "
            f"{spread[2] / max(spread[0], 1e-300):.3f} < {FLATNESS_LIMIT}), so the sensor turned "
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


@dataclass(frozen=True, eq=False)
class _ChoiceBasis:
    """What `_partial_choice` weighs the fits on, and why there is a choice to make."""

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


def _partial_choice(
    kept: dict[str, UnitSphereMap],
    basis: _ChoiceBasis,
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


@dataclass(frozen=True, eq=False)
class _Start:
    """A sphere fit on (a subset of) the training samples, and the coverage it shows."""

    sample: NDArray[np.float64]
    sphere: UnitSphereMap
    coverage: dict[str, Any]


def sampled(samples: NDArray[np.float64], seed: int) -> NDArray[np.float64]:
    """At most GEOMETRIC_SUBSET of `samples`, chosen at random: all that a start, a gate or a
    stillness threshold needs of a long recording."""
    if len(samples) <= GEOMETRIC_SUBSET:
        return samples
    return samples[np.random.default_rng(seed).choice(len(samples), GEOMETRIC_SUBSET, False)]


def _start(train: NDArray[np.float64], seed: int, still: bool) -> _Start:
    """Refuse a one-sided tumble before any fit, from the start a random subset gives."""
    sample = sampled(train, seed)
    start = sphere_fit(sample)
    return _Start(
        sample, start, refuse_one_sided(unit_directions(sample @ start.A.T + start.b), still)
    )


def _default_fit(
    train: NDArray[np.float64],
    begin: _Start,
    robust: bool,
    seed: int,
    notes: list[str],
    choice: dict[str, Any],
    holds: int | None,
    weighted: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
) -> tuple[UnitSphereMap, str]:
    """The gated chain ellipsoid -> diag -> sphere; `notes` collects the fallback reasons.

    `holds`, where the samples are still holds only (the accelerometer's default), is how
    many distinct sections they reach (`split.stillness.orientations`); `weighted`, the
    samples and weights the fit then refines on (see `stillness.motion_weights`). A tumble that
    covers half the sphere or more, or holds still in SETTLED_HOLDS sections, keeps the first
    plausible, determined model; one that covers less fits each and keeps the one
    `_partial_choice` expects to correct best where it never reached (`choice` says how).
    """
    fit_samples, weights = weighted if weighted is not None else (train, None)
    sample, start, coverage = begin.sample, begin.sphere, begin.coverage
    share = coverage["sections_share"]
    if holds is not None:
        partial = holds < SETTLED_HOLDS
        basis = _ChoiceBasis(fit_samples, weights, share, holds, ("ellipsoid", "diag"))
    else:
        partial = share < ELLIPSOID_SECTIONS_SHARE
        basis = _ChoiceBasis(sample, None, share, None, ("ellipsoid",))
    chain = [m for m in MODELS if len(train) >= 2 * MODEL_PARAMETERS[m]] or ["sphere"]
    require_samples(len(train), 2 * MODEL_PARAMETERS["sphere"], "training samples", "sphere fit")
    kept: dict[str, UnitSphereMap] = {}
    for model in chain:
        initial = start
        if model == "ellipsoid":
            try:
                initial = li_griffiths(sample)
            except DegenerateDataError:
                initial = start
        fit = geometric_fit(
            fit_samples, initial, model=model, robust=robust, seed=seed, weights=weights
        )
        problem = plausibility_problem(fit, train) or undetermined_problem(fit, sample, model)
        if problem is None:
            if not partial:
                return fit, model
            kept[model] = fit
        elif model != "sphere":
            notes.append(f"the {model} fit was rejected ({problem}): fell back to fewer parameters")
    if kept:
        model = _partial_choice(kept, basis, notes, choice)
        return kept[model], model
    reason = f"even the sphere fit fails ({problem})"
    if fixed_centre(sample) is None:  # the likeliest cause, said plainly
        reason = "the samples fix no centre (as when the sensor lay still, or turned along one arc)"
    raise DegenerateDataError(
        f"no plausible calibration: {reason}; record a tumble that points the sensor in every "
        "direction"
    )


def _fixed_fit(
    train: NDArray[np.float64], start: UnitSphereMap, options: TumbleOptions
) -> tuple[UnitSphereMap, str]:
    """The one method asked for; refused only where its map shrinks every sample to a point."""
    fit, model = _method_fit(train, start, options)
    problem = collapse_problem(fit.A, train)
    if problem is not None:
        raise DegenerateDataError(
            f"the {options.method} fit is no calibration: {problem}; record a fuller tumble, or "
            "use the default method, which falls back to fewer parameters"
        )
    return fit, model


def _method_fit(
    train: NDArray[np.float64], start: UnitSphereMap, options: TumbleOptions
) -> tuple[UnitSphereMap, str]:
    method = options.method
    if method == "ils":
        require_samples(len(train), 24, "training samples", "iterated least squares (12 unknowns)")
        solution = iterated_least_squares(train, max_iterations=options.max_iterations)
        sym = symmetric_form(solution.A, solution.b)
        return UnitSphereMap(sym.A, sym.b, solution.iterations, solution.converged), "ellipsoid"
    if method == "li-griffiths":
        require_samples(len(train), 20, "training samples", "direct ellipsoid fit (10 terms)")
        return li_griffiths(train), "ellipsoid"
    if method == "minmax":
        require_samples(len(train), 6, "training samples", "min/max fit")
        A, b = minmax_map(train)
        return UnitSphereMap(A, b), "diag"
    model = method
    require_samples(len(train), 2 * MODEL_PARAMETERS[model], "training samples", f"{model} fit")
    return geometric_fit(train, start, model=model, robust=options.robust, seed=options.seed), model


@dataclass(frozen=True, eq=False)
class _Rows:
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


def _split_rows(
    samples: NDArray[np.float64],
    validation: ArrayLike | None,
    options: TumbleOptions,
    sensor: str,
    warnings: list[str],
) -> _Rows:
    """Every row, split into training and validation (or beside the separate validation
    recording, said in `warnings` where it repeats the training one)."""
    if validation is None:
        split = split_samples(len(samples), options.holdout, options.split_mode, options.seed)
        return _Rows(split.train, split.validation, samples, split.to_dict(), False)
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
    return _Rows(np.arange(len(samples)), np.arange(len(source)), source, split_info, False)


def _still_rows(
    samples: NDArray[np.float64],
    times: NDArray[np.float64] | None,
    every: _Rows,
    validation_t_s: ArrayLike | None,
    options: TumbleOptions,
    warnings: list[str],
) -> _Rows:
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
        return _Rows(all_train, all_validation, source, split_info, False, at_rest=at_rest)
    still_validation = all_validation[other_holds.still[all_validation]]
    # a handful of still samples would make the validation numbers a matter of luck
    few = len(still_validation) < min(len(all_validation), max(10, 0.1 * len(all_validation)))
    split_info["stillness"]["validation_still"] = not few
    if few:
        warnings.append(
            f"only {len(still_validation)} of the {len(all_validation)} validation samples are "
            "still: validated on all of them, motion included; hold still at a few orientations "
            "in the validation part too"
        )
        still_validation = all_validation
    return _Rows(
        still_train,
        still_validation,
        source,
        split_info,
        True,
        (weighted, holds.weights[weighted]),
        at_rest,
    )


def _fit_rows(
    samples: NDArray[np.float64],
    rows: _Rows,
    options: TumbleOptions,
    notes: list[str],
    choice: dict[str, Any],
) -> tuple[UnitSphereMap, str]:
    train, still = samples[rows.train], rows.static_only
    begin = _start(train, options.seed, still)
    holds = rows.split["stillness"]["orientations"] if still else None
    if options.method == "default":
        weighted = None
        if rows.weighted is not None:
            weighted_rows, weights = rows.weighted
            weighted = samples[weighted_rows], weights
        return _default_fit(
            train, begin, options.robust, options.seed, notes, choice, holds, weighted
        )
    return _fixed_fit(train, begin.sphere, options)


def _drift_metrics(
    samples: NDArray[np.float64],
    rows: _Rows,
    A: NDArray[np.float64],
    b: NDArray[np.float64],
    seed: int,
) -> dict[str, dict[str, Any]]:
    """The field's drift within the recording, over the samples the metrics are of (of an
    accelerometer, the still ones only) in time order; with a separate validation recording,
    also between the two."""
    train_rows, validation_rows = rows.train, rows.validation
    if rows.at_rest is not None:
        train_rest, validation_rest = rows.at_rest
        train_rows = train_rows[train_rest[train_rows]]
        validation_rows = validation_rows[validation_rest[validation_rows]]
    at_rest = {"still_only": rows.at_rest is not None}
    if rows.source is not samples:
        train = samples[train_rows]
        return {
            "drift": {**drift_within(train, A, b, seed), **at_rest},
            "validation_drift": {
                **norm_drift(train, rows.source[validation_rows], A, b, seed),
                **at_rest,
            },
        }
    recorded = np.zeros(len(samples), dtype=bool)  # a mask: union1d's sort costs 0.4 s per 1M
    recorded[train_rows] = True
    recorded[validation_rows] = True
    return {"drift": {**drift_within(samples[recorded], A, b, seed), **at_rest}}


def fit_tumble(
    raw: ArrayLike,
    sensor: str,
    reference_magnitude: float,
    unit: str,
    options: TumbleOptions | None = None,
    t_s: ArrayLike | None = None,
    validation: ArrayLike | None = None,
    validation_t_s: ArrayLike | None = None,
    raw_unit: str = "counts",
) -> Calibration:
    """Calibrate a tumble: `corrected = A @ raw + b` with `|corrected| = reference_magnitude`.

    Parameters
    ----------
    raw : (n, 3) array-like, counts, the tumble
    sensor : "accel" or "mag"
    reference_magnitude : F, the field's magnitude in `unit` (1 g, or the local field in uT)
    t_s : (n,) timestamps, seconds; used by the accelerometer's stillness detector
    validation : (m, 3) a separately recorded validation tumble; else `options.holdout` of `raw`
        is held out
    """
    options = options or TumbleOptions()
    if options.method not in METHODS:
        raise CalibrationError(
            f"unknown method {options.method!r}: use one of {', '.join(METHODS)}"
        )
    if not 0 < reference_magnitude < np.inf:
        raise CalibrationError(
            f"the reference magnitude must be positive and finite, got {reference_magnitude}"
        )
    samples = as_samples(raw, f"{sensor} samples")
    require_samples(len(samples), 8, f"{sensor} samples", "tumble fit")
    times = None if t_s is None else np.asarray(t_s, dtype=np.float64)
    check_spread(samples)
    static_only = (
        sensor == "accel" and options.method == "default"
        if options.static_only is None
        else options.static_only
    )
    warnings: list[str] = []
    every = _split_rows(samples, validation, options, sensor, warnings)
    rows = (
        _still_rows(samples, times, every, validation_t_s, options, warnings)
        if static_only
        else every
    )
    notes: list[str] = []
    choice: dict[str, Any] = {}  # how a partial tumble's model was chosen
    try:
        fit, model = _fit_rows(samples, rows, options, notes, choice)
    except DegenerateDataError as error:
        if not rows.static_only:
            raise
        # the still holds alone may be too few or too clustered where the tumble is not
        warnings.append(f"the still holds gave no calibration ({error}): fitted every sample")
        rows = replace(every, at_rest=rows.at_rest)  # the drift is still read at rest
        notes, choice = [], {}
        fit, model = _fit_rows(samples, rows, options, notes, choice)
    static_only = rows.static_only
    train_index, validation_index, split_info = rows.train, rows.validation, rows.split
    train, held_out = samples[train_index], rows.source[validation_index]
    warnings += notes
    F = float(reference_magnitude)
    A, b = F * fit.A, F * fit.b
    corrected_train = train @ A.T + b
    metrics: dict[str, Any] = {"train": norm_metrics(corrected_train, F)}
    if len(held_out):
        metrics["validation"] = norm_metrics(held_out @ A.T + b, F)
    std_errors = parameter_std_errors(train, fit.A, fit.b, model)
    if options.method != "default":  # the default falls back instead (undetermined_problem)
        worst = None if std_errors is None else max(std_errors["b"])
        if worst is None or worst > MAX_CENTRE_ERROR:
            reach = (
                "leave it undetermined"
                if worst is None
                else f"fix its centre only to +-{100 * worst:.0f}% of the field"
            )
            warnings.append(
                f"the samples {reach}: the {options.method} fit stands as asked, but guesses "
                "where they do not reach; record a fuller tumble, or use the default method"
            )
    metrics["fit"] = {
        "model": model,
        "parameters": MODEL_PARAMETERS[model] if options.method != "ils" else 12,
        "iterations": fit.iterations,
        "converged": fit.converged,
        "cond_A": float(np.linalg.cond(A)),
        "parameter_std_errors": None
        if std_errors is None
        else {key: (F * np.asarray(value)).tolist() for key, value in std_errors.items()},
        "robust_scale_pct": None if fit.robust_scale is None else 100 * fit.robust_scale,
        "outliers": fit.outliers,
        "static_only": static_only,
        "fallbacks": notes,
        "model_choice": choice or None,
    }
    metrics.update(_drift_metrics(samples, rows, A, b, options.seed))
    # the training metrics already hold the gap error of these samples
    gap = metrics["train"]["gap_error_pct"]
    coverage = {"gap_error_pct": gap, **sections_summary(unit_directions(corrected_train))}
    thin = gap > POOR_GAP_ERROR_PCT and not static_only
    if thin and split_info["mode"] != "separate" and len(validation_index):
        # held-out time blocks take their directions with them: the tumble as recorded may
        # have covered what the training blocks miss
        recorded = np.vstack([corrected_train, held_out @ A.T + b])
        coverage["recording_gap_error_pct"] = gap_error_pct(recorded)
    changed = drift_warnings(metrics, sensor)
    warnings += quality_warnings(
        metrics, coverage, fit.converged, sensor, static_only, bool(changed)
    )
    warnings += changed
    return Calibration(
        sensor=sensor,
        A=A,
        b=b,
        raw_unit=raw_unit,
        unit=unit,
        reference_magnitude=F,
        algorithm=Algorithm(
            name=f"tumble-{options.method}",
            options={k: v for k, v in asdict(options).items() if k != "method"},
        ),
        metrics=metrics,
        coverage=coverage,
        split=split_info,
        warnings=tuple(warnings),
        rows={"train": train_index, "validation": validation_index},
    )


# what scatters a sensor's samples off one ellipsoid, and what to do about it
SCATTER_ADVICE = {
    "accel": "the sensor moved or shook; hold it still for a moment at each orientation",
    "mag": "keep iron, magnets and running motors away from the sensor while turning it",
}


def quality_warnings(
    metrics: dict[str, Any],
    coverage: dict[str, Any],
    converged: bool,
    sensor: str,
    still: bool = False,
    field_changed: bool = False,
) -> list[str]:
    """A fit that ran but is poor says so with numbers, and what to do.

    Still holds are one direction each, so their gaps say nothing: they were judged by how many
    distinct orientations they reach instead. Where the field changed while recording (a drift
    warning), that, not a thin tumble, is why validation is worse than training.
    """
    warnings = []

    def check(key: str) -> dict[str, Any]:
        return metrics.get(key) or {}

    for key in ("train", "validation"):
        rms = check(key).get("norm_rms_pct")
        if rms is not None and rms > POOR_NORM_RMS_PCT:
            warnings.append(
                f"{key} norm RMS {rms:.2f}% is above {POOR_NORM_RMS_PCT}%: the samples scatter "
                f"off one ellipsoid; {SCATTER_ADVICE[sensor]}"
            )
    train_rms = check("train").get("norm_rms_pct")
    validation_rms = check("validation").get("norm_rms_pct")
    if (
        not field_changed
        and train_rms
        and validation_rms
        and validation_rms > 1.5 * train_rms + 0.1
    ):
        warnings.append(
            f"validation norm RMS {validation_rms:.2f}% is well above training {train_rms:.2f}%: "
            "the fit may not hold beyond the training samples; record a fuller tumble"
        )
    gap, recorded_gap = coverage["gap_error_pct"], coverage.get("recording_gap_error_pct")
    if not still and gap > POOR_GAP_ERROR_PCT:
        if recorded_gap is not None and recorded_gap <= POOR_GAP_ERROR_PCT:
            warnings.append(
                f"gap error {gap:.1f}% of the training samples is above {POOR_GAP_ERROR_PCT}%, "
                f"though the whole tumble's is {recorded_gap:.1f}%: some directions were visited "
                "only in the stretches held out for validation, so the fit never saw them; "
                "turn the sensor through every direction more than once"
            )
        else:
            warnings.append(
                f"gap error {gap:.1f}% is above {POOR_GAP_ERROR_PCT}%: some directions were "
                "never visited; turn the sensor through them (the app's coverage maps show "
                "which)"
            )
    if not converged:
        warnings.append(
            "the fit did not converge within its iteration limit: its numbers are where it "
            "stopped; the default method refines until it converges"
        )
    return warnings


def fit_simulated_tumble(
    tumble: Tumble, sensor: str, options: TumbleOptions | None = None
) -> Calibration:
    """`fit_tumble` on one sensor of a simulated tumble, at its true reference magnitude."""
    raw, truth = tumble.sensor(sensor)
    return fit_tumble(raw, sensor, truth.reference_magnitude, truth.unit, options, t_s=tumble.t_s)
