"""Step 4 of the lab: the tumble test, an ellipsoid calibration of an accelerometer or magnetometer.

The default method is a robust geometric fit started from a direct ellipsoid fit, gated on coverage
and plausibility, falling back to fewer parameters (diagonal, then sphere) with a stated reason.
The gates are in `tumble_gates`, the rows a fit trains and validates on in `tumble_rows`, and
the choice of model under partial coverage in `model_choice`.
"""

from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tumblecal.algorithms.checks import as_samples, require_samples
from tumblecal.algorithms.coverage import (
    fixed_centre,
    gap_error_pct,
    sections_summary,
    unit_directions,
)
from tumblecal.algorithms.drift import (
    drift_warnings,
    drift_within,
    norm_drift,
)
from tumblecal.algorithms.ellipsoid import (
    MAX_CENTRE_ERROR,
    MODEL_PARAMETERS,
    UnitSphereMap,
    geometric_fit,
    li_griffiths,
    map_size,
    parameter_std_errors,
    sphere_fit,
    symmetric_form,
)
from tumblecal.algorithms.errors import CalibrationError, DegenerateDataError
from tumblecal.algorithms.ils import iterated_least_squares
from tumblecal.algorithms.metrics import POOR_GAP_ERROR_PCT, POOR_NORM_RMS_PCT, norm_metrics
from tumblecal.algorithms.model_choice import ChoiceBasis, partial_choice
from tumblecal.algorithms.result import Algorithm, Calibration
from tumblecal.algorithms.simulate import Tumble
from tumblecal.algorithms.six_position import minmax_map
from tumblecal.algorithms.tumble_gates import (
    check_spread,
    collapse_problem,
    plausibility_problem,
    refuse_one_sided,
    undetermined_problem,
)
from tumblecal.algorithms.tumble_rows import (
    SETTLED_HOLDS,
    TumbleRows,
    sampled,
    split_rows,
    still_rows,
)

METHODS = ("default", "ils", "li-griffiths", "diag", "sphere", "minmax")
MODELS = ("ellipsoid", "diag", "sphere")  # richest first
# under this share of sections a tumble's fit is chosen by its expected error over the sphere
ELLIPSOID_SECTIONS_SHARE = 0.5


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


@dataclass(frozen=True)
class FittedField:
    """A reference magnitude read off the fit, where none is given: the fitted ellipsoid's
    size (the geometric mean of its radii, as magcal's expected field strength) at
    `counts_per_unit`. It is the shape's, not the samples' spread: a median radius about the
    samples' median read an emulated tumble's field 39.3 uT at 8 s and 45.2 uT at 30 s, where
    the fit read 45.36 uT at both."""

    counts_per_unit: float

    def of(self, fit: UnitSphereMap) -> float:
        return 1 / (map_size(fit.A) * self.counts_per_unit)  # fit.A is sized to 1


@dataclass(frozen=True, eq=False)
class _Start:
    """A sphere fit on (a subset of) the training samples, and the coverage it shows."""

    sample: NDArray[np.float64]
    sphere: UnitSphereMap
    coverage: dict[str, Any]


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
    `partial_choice` expects to correct best where it never reached (`choice` says how).
    """
    fit_samples, weights = weighted if weighted is not None else (train, None)
    sample, start, coverage = begin.sample, begin.sphere, begin.coverage
    share = coverage["sections_share"]
    if holds is not None:
        partial = holds < SETTLED_HOLDS
        basis = ChoiceBasis(fit_samples, weights, share, holds, ("ellipsoid", "diag"))
    else:
        partial = share < ELLIPSOID_SECTIONS_SHARE
        basis = ChoiceBasis(sample, None, share, None, ("ellipsoid",))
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
        model = partial_choice(kept, basis, notes, choice)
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


def _fit_rows(
    samples: NDArray[np.float64],
    rows: TumbleRows,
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
    rows: TumbleRows,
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
    reference_magnitude: float | FittedField,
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
    reference_magnitude : F, the field's magnitude in `unit` (1 g, or the local field in uT),
        or a `FittedField` to read it off the fit at the sensor's nominal sensitivity
    t_s : (n,) timestamps, seconds; used by the accelerometer's stillness detector
    validation : (m, 3) a separately recorded validation tumble; else `options.holdout` of `raw`
        is held out
    """
    options = options or TumbleOptions()
    if options.method not in METHODS:
        raise CalibrationError(
            f"unknown method {options.method!r}: use one of {', '.join(METHODS)}"
        )
    if isinstance(reference_magnitude, FittedField):
        given, what = reference_magnitude.counts_per_unit, "counts per unit"
    else:
        given, what = reference_magnitude, "reference magnitude"
    if not 0 < given < np.inf:
        raise CalibrationError(f"the {what} must be positive and finite, got {given}")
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
    every = split_rows(samples, validation, options, sensor, warnings)
    rows = (
        still_rows(samples, times, every, validation_t_s, options, warnings)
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
    F = (
        reference_magnitude.of(fit)
        if isinstance(reference_magnitude, FittedField)
        else float(reference_magnitude)
    )
    A, b = F * fit.A, F * fit.b
    corrected_train = train @ A.T + b
    corrected_held = held_out @ A.T + b
    metrics: dict[str, Any] = {"train": norm_metrics(corrected_train, F)}
    if len(held_out):
        metrics["validation"] = norm_metrics(corrected_held, F)
    std_errors = parameter_std_errors(train, fit.A, fit.b, model)
    if options.method != "default":  # the default falls back instead (undetermined_problem)
        warnings += _guessed_centre(std_errors, options.method)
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
    held_blocks = corrected_held if split_info["mode"] != "separate" else None
    coverage = _coverage(metrics, corrected_train, held_blocks, static_only)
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


def _guessed_centre(std_errors: dict[str, Any] | None, method: str) -> list[str]:
    """A warning where the samples fix the centre of a fit asked for (not the default) to no
    better than MAX_CENTRE_ERROR of the field."""
    worst = None if std_errors is None else max(std_errors["b"])
    if worst is not None and worst <= MAX_CENTRE_ERROR:
        return []
    reach = (
        "leave it undetermined"
        if worst is None
        else f"fix its centre only to +-{100 * worst:.0f}% of the field"
    )
    return [
        f"the samples {reach}: the {method} fit stands as asked, but guesses where they do not "
        "reach; record a fuller tumble, or use the default method"
    ]


def _coverage(
    metrics: dict[str, Any],
    corrected_train: NDArray[np.float64],
    held_blocks: NDArray[np.float64] | None,
    static_only: bool,
) -> dict[str, Any]:
    """The training samples' coverage; where it is thin, also the whole recording's, with
    `held_blocks` (the corrected validation blocks split off it, None for a separate tumble)."""
    # the training metrics already hold the gap error of these samples
    gap = metrics["train"]["gap_error_pct"]
    coverage = {"gap_error_pct": gap, **sections_summary(unit_directions(corrected_train))}
    thin = gap > POOR_GAP_ERROR_PCT and not static_only
    if thin and held_blocks is not None and len(held_blocks):
        # held-out time blocks take their directions with them: the tumble as recorded may
        # have covered what the training blocks miss
        coverage["recording_gap_error_pct"] = gap_error_pct(
            np.vstack([corrected_train, held_blocks])
        )
    return coverage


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
