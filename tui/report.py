"""Readable summaries of results for the terminal (the JSON form is `Calibration.to_dict`)."""

from collections.abc import Mapping
from typing import Any

import numpy as np

from tumblecal.algorithms.local_field import LocalField, place
from tumblecal.algorithms.replay import COMPARED_METHODS, MethodComparison, Replay
from tumblecal.algorithms.result import MODEL, Calibration
from tumblecal.algorithms.steps import StepFit
from tumblecal.tui.plots import rest_allan_plot

RESULT_WIDTH = 76  # the app's results at 80 columns, inside the screen's padding and scrollbar

# a sample set's numbers, a line each group: ours, magcal's and ArduPilot's; then MotionCal's
SET_FIELDS = (
    (
        ("samples", "samples", "{:d}"),
        ("norm_rms_pct", "norm RMS", "{:.3f} %"),
        ("fitness", "fitness", "{:.4g} {unit}"),
        ("magcal_E", "magcal E", "{:.4g}"),
        ("rms_error", "RMS error", "{:.4g} {unit}"),
    ),
    (
        ("gap_error_pct", "gap error", "{:.1f} %"),
        ("magnitude_variance_pct", "variance", "{:.2f} %"),
        ("wobble_pct", "wobble", "{:.2f} %"),
    ),
    (  # a gyroscope's from a tumble: how far each turn left gravity from the next hold's
        ("moves", "turns", "{:d}"),
        ("gravity_error_deg_rms", "gravity off", "{:.3f} deg RMS"),
        ("gravity_error_deg_max", "max", "{:.3f} deg"),
        ("nominal_error_deg_rms", "uncalibrated", "{:.3f} deg RMS"),
    ),
)
# details a summary says in lines of their own, or not at all
OWN_LINES = ("allan", "truth", "local_field", "accel")


def _matrix(rows: Any) -> list[str]:
    return ["  [" + "  ".join(f"{v: .6g}" for v in row) + "]" for row in np.atleast_2d(rows)]


def _numbers(value: Any) -> str:
    if isinstance(value, Mapping):
        return ", ".join(f"{key} {_numbers(v)}" for key, v in value.items())
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_numbers(v) for v in value) + "]"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


# a tumble's drift metrics: the later part against the earlier, at the same orientations
DRIFTS = (
    ("drift", "second half", "the first"),
    ("validation_drift", "validation", "training"),
)


def _drift(drift: Mapping[str, Any], later: str, earlier: str) -> str:
    within = f"{drift['pairs']} pairs within {drift['match_angle_deg']:g} deg"
    if drift["change_pct"] is None:
        seen = "still orientations" if drift.get("still_only") else "orientations"
        return f"{later} vs {earlier}: too few {seen} seen in both ({within})"
    shift = drift.get("offset_shift_pct")
    offset = (
        ""
        if shift is None
        else f", offset shift [{', '.join(f'{v:+.2f}' for v in shift)}] % "
        f"+- {drift['offset_std_error_pct']:.2f}"
    )
    return (
        f"{later} {drift['change_pct']:+.2f} % +- {drift['std_error_pct']:.2f} against "
        f"{earlier}{offset}, {within}"
    )


def summary(calibration: Calibration) -> str:
    """A few lines a person reads: the model, A and b, the metrics and any warnings."""
    unit = calibration.unit
    lines = [
        f"{calibration.sensor}: {calibration.algorithm.name}   {MODEL}",
        f"raw in {calibration.raw_unit}, corrected in {unit}"
        + (
            f", reference magnitude {calibration.reference_magnitude:.6g} {unit}"
            if calibration.reference_magnitude is not None
            else ""
        ),
        f"A ({unit} per {'count' if calibration.raw_unit == 'counts' else calibration.raw_unit}):",
        *_matrix(calibration.A),
        f"b ({unit}):",
        *_matrix(calibration.b),
    ]
    for name in ("train", "validation"):
        lines += _set_lines(name, calibration.metrics.get(name) or {}, unit)
    fit = calibration.metrics.get("fit") or {}
    if fit:
        lines.append(
            "fit         "
            + ", ".join(
                f"{key} {_numbers(fit[key])}"
                for key in ("model", "iterations", "converged", "cond_A", "outliers", "condition")
                if key in fit
            )
        )
    stillness = calibration.split.get("stillness")
    if stillness and fit.get("static_only"):
        lines.append(
            f"still       {stillness['static']} of {stillness['samples']} samples; training "
            f"holds in {stillness['orientations']} sections, {stillness['moving_fitted']} "
            "moving samples weighted in"
        )
    for key, later, earlier in DRIFTS:
        drift = calibration.metrics.get(key)
        if drift:
            lines.append(f"{'drift':<12}{_drift(drift, later, earlier)}")
    if calibration.coverage:
        c = calibration.coverage
        lines.append(
            f"coverage    {c['sections_visited']} of {c['sections_total']} sections, "
            f"gap error {c['gap_error_pct']:.1f} %"
            + (
                f" (the whole tumble {c['recording_gap_error_pct']:.1f} %)"
                if "recording_gap_error_pct" in c
                else ""
            )
        )
    lines += _detail_lines(calibration.details)
    lines += [f"warning: {w}" for w in calibration.warnings]
    return "\n".join(lines)


def _set_lines(name: str, numbers: Mapping[str, Any], unit: str) -> list[str]:
    """A sample set's numbers, a line for each group of SET_FIELDS it has."""
    lines: list[str] = []
    for group in SET_FIELDS:
        shown = [
            label + " " + fmt.format(numbers[key], unit=unit)
            for key, label, fmt in group
            if numbers.get(key) is not None
        ]
        if shown:
            lines.append(f"{name if not lines else '':<10}  " + ", ".join(shown))
    return lines


def _detail_lines(details: Mapping[str, Any]) -> list[str]:
    """A result's details: each as its numbers, but those OWN_LINES says in words."""
    lines = [
        f"{key:<11} {_numbers(value)}" for key, value in details.items() if key not in OWN_LINES
    ]
    if "accel" in details:  # the axes a gyroscope's tumble fit corrects into
        lines.append(
            f"accel       {details['accel']['algorithm']['name']} fit of the same "
            "tumble (its A and b in the JSON)"
        )
    if "local_field" in details:
        lines.append(f"field       {local_field_text(details['local_field'])}")
    truth = details.get("truth")
    if truth and "rate_error_left_pct" in truth:  # a simulated gyroscope's
        lines.append(
            f"truth       rate error left {truth['rate_error_left_pct']:.3f} % RMS over turn "
            f"directions (nominal {truth['nominal_rate_error_pct']:.3f} %)"
        )
    elif truth:
        bound = truth["error_in_bounds_rms"]
        lines.append(
            f"truth       distortion left {truth['distortion_left_pct']:.3f} %"
            + ("" if bound is None else f",  parameters {bound:.2f} Cramer-Rao bounds off (RMS)")
        )
    allan = details.get("allan") or {}
    lines += [
        f"{key:<11} {_numbers(allan[key])}"
        for key in ("arw_deg_per_sqrt_h", "bias_instability_deg_per_h")
        if key in allan
    ]
    return lines


def norm_rms_pct(calibration: Calibration, part: str) -> float | None:
    """A calibration's norm RMS % on `part` ("train" or "validation"), where it has one."""
    value = (calibration.metrics.get(part) or {}).get("norm_rms_pct")
    return None if value is None else float(value)


def rms_error(calibration: Calibration) -> float | None:
    """The RMS error on its training samples, in its units, of a fit that has no norm RMS: the
    course's per-axis six-position, whose files hold one axis each and so no norm."""
    if norm_rms_pct(calibration, "train") is not None:
        return None
    value = (calibration.metrics.get("train") or {}).get("rms_error")
    return None if value is None else float(value)


def describe_replay(replay: Replay) -> str:
    lines = [f"revision {replay.revision}"]
    width = max(
        (len(c.algorithm.name) for fit in replay.fits.values() for c in fit.calibrations.values()),
        default=0,
    )
    for step, fit in replay.fits.items():
        for sensor, calibration in fit.calibrations.items():
            parts = [f"{step:<12} {sensor:<5} {calibration.algorithm.name:<{width}}"]
            rms = {name: norm_rms_pct(calibration, name) for name in ("train", "validation")}
            said = [f"{name} {value:.3f}%" for name, value in rms.items() if value is not None]
            if said:
                parts.append("norm RMS " + ", ".join(said))
            error = rms_error(calibration)
            if error is not None:
                parts.append(f"train RMS error {error:.4g} {calibration.unit}")
            numbers = gyro_lines(calibration) if sensor == "gyro" else []
            if calibration.warnings:
                parts.append(f"{len(calibration.warnings)} warning(s)")
            lines.append("  ".join(parts + numbers[:1]).rstrip())
            lines += [f"    {line}" for line in numbers[1:]]
            lines += [f"    warning: {w}" for w in calibration.warnings]
        for name, check in dips(fit.cross_checks):
            lines.append(f"{step:<12} {name}: {dip_text(check)} over {check['samples']} samples")
        lines += [f"{step:<12} {line}" for line in model_dip_lines(fit)]
        lines += [f"    warning: {warning}" for _, warning in cross_check_warnings(fit)]
    lines += [f"{'gyro':<12} {line}" for line in gyro_scales_lines(replay)]
    lines += [f"{step:<12} not fitted: {why}" for step, why in replay.failed.items()]
    lines += [f"note: {note}" for note in replay.notes]
    return "\n".join(lines)


def gyro_scales_lines(replay: Replay) -> list[str]:
    """How far apart the tumble's and the known-angle turns' gyroscope scales are, where a
    session has both, and its warning."""
    check = replay.calibration.get("cross_checks", {}).get("gyro_scales")
    if check is None:
        return []
    apart = _axes(check["apart_pct"].values(), 2, axes=list(check["apart_pct"]))
    line = f"scale from the tumble vs the known-angle turns: {apart} % apart"
    return [line] + ([f"! {check['warning']}"] if "warning" in check else [])


def local_field_text(recorded: dict[str, Any]) -> str:
    """`49.36 uT, inclination 67.16 deg (WMMHR-2025 at 52.2 N, 0.12 E, 0 m, 2026.98)`."""
    field = LocalField.from_dict(recorded)
    return (
        f"{field.total_ut:.2f} uT, inclination {field.inclination_deg:.2f} deg "
        f"({field.model} at {place(field)}, {field.year:.2f})"
    )


def short_field_text(recorded: dict[str, Any]) -> str:
    """`49.4 uT, dip 157.2 deg at 52.2 N, 0.12 E, 0 m (WMMHR-2025)`: within 80 columns."""
    field = LocalField.from_dict(recorded)
    return f"{field.total_ut:.1f} uT, dip {field.dip_deg:.1f} deg at {place(field)} ({field.model})"


def model_dip_lines(fit: StepFit) -> list[str]:
    """`dip by the model: 29.41 deg (median 29.38, 0.03 off)`, where the fit had a location."""
    check = fit.cross_checks.get("field_model")
    if check is None:
        return []
    return [
        f"dip by the {check['model']}: {check['expected_dip_deg']:.2f} deg (the tumble's median "
        f"{check['dip_median_deg']:.2f}, {check['difference_deg']:+.2f} off)"
    ]


# the cross checks that may warn, and whose: the dip between the two sensors says turned axes
# or a disturbed field; the gyroscope's turns say why they gave no calibration
CHECKS_OF = {"axes": "accel+mag", "field_model": "accel+mag", "gyro": "gyro"}


def cross_check_warnings(fit: StepFit) -> list[tuple[str, str]]:
    """(whose, warning) of each cross check that warns."""
    return [
        (whose, fit.cross_checks[name]["warning"])
        for name, whose in CHECKS_OF.items()
        if "warning" in fit.cross_checks.get(name, {})
    ]


def dips(cross_checks: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """The dip summaries of a tumble's cross checks, train then validation."""
    return [(name, check) for name, check in cross_checks.items() if name.startswith("dip_")]


def dip_text(check: dict[str, Any]) -> str:
    """A dip summary as `29.45 +- 0.80 deg`."""
    return f"{check['dip_mean_deg']:.2f} +- {check['dip_std_deg']:.2f} deg"


def _axes(values: Any, digits: int, sign: str = "+", axes: Any = "xyz") -> str:
    """x y z values as `x -0.600  y -0.476  z +0.505` (`sign` "" for magnitudes); `axes` names
    them where a recording holds fewer (a gy column alone: `y ...`)."""
    return "  ".join(
        f"{axis[-1]} {'-' if v is None else f'{v:{sign}.{digits}f}'}"
        for axis, v in zip(axes, values, strict=False)
    )


def _scale_line(scale: list[float], axes: Any) -> str:
    """A gyroscope's scale (x, y, z) on the `axes` named: `scale x 0.9836  y 1.0084`."""
    by_axis = dict(zip("xyz", scale, strict=True))
    return "scale " + "  ".join(f"{axis} {by_axis[axis]:.4f}" for axis in axes)


def gyro_lines(calibration: Calibration) -> list[str]:
    """A gyro step's numbers, for the app's results: the bias, its drift and noise, or the
    scale from the turns."""
    details = calibration.details
    allan = details.get("allan") or {}
    axes = details.get("axes", "xyz")
    if "drift_deg_per_h" in details:
        lines = [f"drift {_axes(details['drift_deg_per_h'], 1, axes=axes)} deg/h"]
        if "arw_deg_per_sqrt_h" in allan:
            arw = _axes(allan["arw_deg_per_sqrt_h"], 2, "", axes)
            lines.append(f"ARW {arw} deg/sqrt(h)")
        if "bias_instability_deg_per_h" in allan:
            instability = _axes(allan["bias_instability_deg_per_h"], 1, "", axes)
            lines.append(f"bias instability {instability} deg/h")
        return lines
    if "misalignment_deg" in details:  # from a tumble's turns between holds
        held = calibration.metrics.get("validation") or calibration.metrics.get("train") or {}
        lines = [  # the scale as gyro-scale's turns give it, beside the axes' misalignment
            _scale_line(details["scale"], "xyz"),
            f"axes off {_axes(details['misalignment_deg'].values(), 2, '')} deg",
        ]
        if held:
            lines.append(  # under 48 columns, beside the sensor's name and method
                f"gravity after {held['moves']} turns {held['gravity_error_deg_rms']:.2f} deg "
                f"off, was {held['nominal_error_deg_rms']:.2f}"
            )
        return lines
    if "measured_angle_deg" in details:
        return [_scale_line(details["scale"], details["measured_angle_deg"])]
    if "bias_dps" in details:
        spread = (calibration.metrics.get("train") or {}).get("std_dps") or []
        return [
            f"bias {_axes(details['bias_dps'], 3, axes=axes)} dps"
            + (f", std {max(spread):.3f}" if spread else "")
        ]
    return []


def step_results(replay: Replay, step: str) -> str:
    """One step's fits in lines under 80 columns, for the app: a line a sensor, then warnings.

    A validation tumble has no fit of its own: it shows the tumble's, validated on it."""
    validating = step == "tumble-validation"
    shown = "tumble" if validating else step
    fit = replay.fits.get(shown)
    if shown in replay.failed:
        return f"revision {replay.revision}: {shown} not fitted: {replay.failed[shown]}"
    if fit is None and validating:
        return (
            f"revision {replay.revision}: no tumble yet; this recording validates the tumble's "
            "fit: record the tumble too"
        )
    if fit is None:
        return f"revision {replay.revision}: no fit for {step}"
    lines = [
        f"revision {replay.revision}, {shown}"
        + (", validated on this recording:" if validating else ":")
    ]
    warnings = []
    for sensor, calibration in fit.calibrations.items():
        parts = [f"  {sensor:<5} {calibration.algorithm.name:<18}"]
        for name in ("train", "validation"):
            rms = norm_rms_pct(calibration, name)
            if rms is not None:
                parts.append(f"{name} {rms:.3f}%")
        error = rms_error(calibration)
        if error is not None:
            parts.append(f"train {error:.4g} {calibration.unit}")
        numbers = gyro_lines(calibration) if sensor == "gyro" else []
        if "axes" in calibration.details and sensor == "mag":
            numbers = [f"axes {calibration.details['axes']}"]  # the accelerometer's, as turned
        lines.append("  ".join(parts + numbers[:1]))
        lines += [" " * 28 + line for line in numbers[1:]]  # under the first line's numbers
        warnings += [f"  ! {sensor}: {warning}" for warning in calibration.warnings]
    for name, check in dips(fit.cross_checks):
        lines.append(f"  {name}: {dip_text(check)}")
    lines += [f"  {line}" for line in model_dip_lines(fit)]
    if shown in ("tumble", "gyro-scale"):
        lines += [f"  {line}" for line in gyro_scales_lines(replay)]
    warnings += [f"  ! {whose}: {warning}" for whose, warning in cross_check_warnings(fit)]
    if "mag_axes" in fit.cross_checks.get("axes", {}):
        warnings.append(f"  a: calibrate so here ({fit.cross_checks['axes']['mag_axes']})")
    # the numbers first: at 80x24 the warnings below them, and a rest's Allan deviation, may
    # need a scroll (up, down)
    return "\n".join(lines + warnings + allan_lines(fit))


def allan_lines(fit: StepFit) -> list[str]:
    """A blank line, then the Allan deviation of a rest's fit, for the app's results."""
    gyro = fit.calibrations.get("gyro")
    plot = None if gyro is None else rest_allan_plot(gyro, RESULT_WIDTH)
    return [] if plot is None else ["", *plot.plain.splitlines()]


def methods_text(session_id: str, comparisons: list[MethodComparison]) -> str:
    """Each method's train and validation norm RMS per sensor, validated on common samples."""
    lines = [
        f"{session_id}'s tumble by each method, each on the same samples:",
        f"{'':<7}{'method':<14}{'train %':>9}{'validation %':>14}",
    ]
    for comparison in comparisons:
        # every method the printed figure cannot tell from the lowest: a difference in the
        # fourth decimal is no reason to change methods
        lowest = round(min(comparison.validation_pct.values()), 3)
        best = {m for m, pct in comparison.validation_pct.items() if round(pct, 3) == lowest}
        for row, method in enumerate(COMPARED_METHODS):
            sensor = comparison.sensor if row == 0 else ""
            if method in comparison.failed:
                lines.append(f"{sensor:<7}{method:<14}  not fitted: {comparison.failed[method]}")
                continue
            lines.append(
                f"{sensor:<7}{method:<14}{comparison.train_pct[method]:>9.3f}"
                f"{comparison.validation_pct[method]:>14.3f}" + ("  best" if method in best else "")
            )
        still = "still " if comparison.still else ""
        # an accelerometer's norm moves with the hand: its numbers then say more of the motion
        moving = ", motion included" if comparison.sensor == "accel" and not still else ""
        lines.append(
            f"{'':<7}(on the default's training and {comparison.samples} {still}validation "
            f"samples{moving})"
        )
    return "\n".join(lines)
