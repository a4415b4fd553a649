"""What a headless capture ends with, as lines and as one JSON object for scripts: how much of
the sphere each field covered, the sides held, the rest's bias or each turn's angle (what the
app shows live), and the session's calibration applied to the samples."""

from typing import Any

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.coverage import coverage_summary, fixed_centre, unit_directions
from tumblecal.algorithms.gyro import rest_warnings
from tumblecal.algorithms.live_check import LiveCheck
from tumblecal.algorithms.live_quality import holds_count, live_holds, live_quality
from tumblecal.algorithms.replay import session_options
from tumblecal.algorithms.session.directory import Session, same_source
from tumblecal.algorithms.session.errors import SessionError
from tumblecal.algorithms.session.raw import RawTable
from tumblecal.algorithms.steps import (
    COVERAGE_SENSORS,
    SENSOR_COLUMNS,
    StepOptions,
    field_warning,
    gravity_warning,
    turn_rows,
)
from tumblecal.algorithms.stillness import rate_from_times
from tumblecal.drivers.capture import Capture
from tumblecal.tui.step_quality import (
    angle_wander,
    judged_angle,
    rates_of,
    row_times,
    sensor_of,
    shown_for,
    sides_held,
    step_quality_text,
)

AXES = ("x", "y", "z")


def summary_lines(session: Session, step: str, table: RawTable) -> list[str]:
    """The lines under a capture's `captured ...` line."""
    coverage = coverage_facts(step, table, session.holds("tumble-validation"))
    lines = coverage_lines(coverage)
    lines += [f"warning: {warning}" for warning in units_warnings(session, step, coverage)]
    lines += quality_lines(step, table, session)
    check = calibration_check(session, step, table)
    if check is not None:
        lines.append(
            f"  calibration {check.revision} on these samples: norm error RMS {check.errors()}"
        )
    return lines


def summary_json(session: Session, step: str, table: RawTable, result: Capture) -> dict[str, Any]:
    """The capture as `capture --json` prints it: where it went, how many rows, and the facts
    its lines say, in numbers."""
    coverage = coverage_facts(step, table, session.holds("tumble-validation"))
    check = calibration_check(session, step, table)
    return {
        "id": session.id,
        "path": str(session.path),
        "step": step,
        "status": session.steps[step]["status"],
        "samples": result.samples,
        "added": result.added,
        "notes": list(result.notes),
        "coverage": coverage,
        "quality": quality_facts(step, table, session),
        "calibration_check": None
        if check is None
        else {
            "revision": check.revision,
            "norm_error_rms_pct": {name: check.rms_pct(name) for name in check.maps},
        },
        "warnings": changed_warnings(coverage) + units_warnings(session, step, coverage),
    }


def coverage_facts(
    step: str, table: RawTable, validated_apart: bool = False
) -> dict[str, dict[str, Any]]:
    """How much of the sphere each field covered, for the steps that turn the sensor: the
    sections and gap error, the places the accelerometer was held still (a tumble
    `validated_apart`, whose session holds a validation tumble, trains on every row), and the
    magnetometer's fit error and drift, as the app shows them live."""
    facts: dict[str, dict[str, Any]] = {}
    for sensor in COVERAGE_SENSORS.get(step, ()):
        names = SENSOR_COLUMNS[sensor]
        if not table.has(*names) or len(table.data) < 10:
            continue
        raw = table.get(*names)
        centre = fixed_centre(raw)
        if centre is None:
            facts[sensor] = {"centre_fixed": False}
            continue
        summary = coverage_summary(unit_directions(raw - centre))
        fact: dict[str, Any] = {
            "centre_fixed": True,
            "sections_share": float(summary["sections_share"]),
            "gap_error_pct": float(summary["gap_error_pct"]),
            # the field's size in counts, about the centre: hard iron moves it, never this
            "magnitude_counts": float(np.median(np.linalg.norm(raw - centre, axis=1))),
        }
        # an accelerometer's norm moves with the hand: where it was held still counts instead
        counted = holds_count(step, validated_apart) if sensor == "accel" else None
        if counted is not None:
            times = table.get("t_s")[:, 0] if table.has("t_s") else None
            holds = live_holds(raw, rate_from_times(times, 100.0), counted.options)
            if holds is not None:
                fact.update(holds=holds, holds_target=counted.target)
        quality = live_quality(raw) if sensor == "mag" else None
        if quality is not None:
            fact.update(
                fit_error_pct=float(quality.fit_error_pct),
                drift_pct=_number(quality.drift_pct),  # None: too few pairs to tell
                drifting=bool(quality.drifting),
                offset_moving=bool(quality.offset_moving),
                offset_shift_pct=_number(quality.offset_shift_pct),
            )
        facts[sensor] = fact
    return facts


def coverage_lines(facts: dict[str, dict[str, Any]]) -> list[str]:
    """A line of each sensor's `coverage_facts`, then a warning where a field changed."""
    lines = []
    for sensor, fact in facts.items():
        if not fact["centre_fixed"]:
            lines.append(f"  {sensor} coverage: none yet, the samples fix no centre (turn it)")
            continue
        line = (
            f"  {sensor} coverage: {100 * fact['sections_share']:.0f}% of 80 sections, "
            f"gap error {fact['gap_error_pct']:.0f}%"
        )
        if "holds" in fact:
            line += f", held still in {fact['holds']} places"
            if fact["holds_target"] is not None:
                line += f" ({fact['holds_target']} settle the full model)"
        if "fit_error_pct" in fact:
            line += f", fit error {fact['fit_error_pct']:.1f}%"
            if fact["drift_pct"] is not None:
                line += f", drift {fact['drift_pct']:+.1f}% (second half vs first)"
        lines.append(line)
    return lines + [f"warning: {warning}" for warning in changed_warnings(facts)]


def changed_warnings(facts: dict[str, dict[str, Any]]) -> list[str]:
    """Where a field read differently in the second half of the capture than in the first."""
    changed = []
    for sensor, fact in facts.items():
        if fact.get("drifting"):
            changed.append(f"the {sensor} field read {fact['drift_pct']:+.1f}%")
        if fact.get("offset_moving"):
            changed.append(
                f"the {sensor} offset moved by {fact['offset_shift_pct']:.1f}% of the field"
            )
    return [
        f"{what} in the second half of the capture against the first, at the same "
        "orientations: something near the sensor changed while recording; keep it as it will "
        "be in use and capture again"
        for what in changed
    ]


def units_warnings(session: Session, step: str, facts: dict[str, dict[str, Any]]) -> list[str]:
    """Where the field's size in counts says the step's counts per unit are not the sensor's
    (a sketch's m/s^2 read as the chip's mg): said as the capture ends, before a fit."""
    counts = session_options(session, step, StepOptions()).counts_per_unit
    said = []
    for sensor, fact in facts.items():
        magnitude = fact.get("magnitude_counts")
        if magnitude is None or sensor not in counts:
            continue
        per_unit = counts[sensor]
        if sensor == "accel":
            warning = gravity_warning(magnitude, per_unit)
        else:
            warning = field_warning(magnitude / per_unit, per_unit)
        if warning is not None:
            said.append(warning)
    return said


def quality_lines(step: str, table: RawTable, session: Session) -> list[str]:
    """What the app shows of a still or turning step, once, as a capture ends: the sides held,
    the bias and its spread, the angle's wander, or each turn's angle."""
    shown = _shown_rows(step, table, session)
    if shown is None:
        return []
    rows, counts, rate = shown
    if step != "gyro-scale":
        text = step_quality_text(step, rows, counts, rate, so_far="")
        return ["  " + line for line in text.splitlines()]
    turns = _turns(table, session, rows, rate)
    numbered = table.has("turn") or len(turns) > 1
    return [
        "  "
        + step_quality_text(step, rows[part], counts, rate, f"turn {k}: " * numbered, so_far="")
        for k, part in enumerate(turns, start=1)
    ]


def quality_facts(step: str, table: RawTable, session: Session) -> dict[str, Any]:
    """`quality_lines` in numbers: the sides held, the bias (dps, mean and spread by axis) with
    whether the rest moved, a drift's angle wander (deg), or each turn's rows and angle (deg)."""
    shown = _shown_rows(step, table, session)
    if shown is None:
        return {}
    rows, counts, rate = shown
    if step == "six-position":
        return {"sides_held": sides_held(rows[:, 1:], rate)}
    if step == "gyro-scale":
        return {
            "turns": [
                {
                    "rows": [int(part[0]), int(part[-1]) + 1],
                    "turned_deg": _by_axis(
                        judged_angle(step, rates_of(rows[part], counts, rate))[1][-1]
                    ),
                }
                for part in _turns(table, session, rows, rate)
            ]
        }
    rates = rates_of(rows, counts, rate)
    facts: dict[str, Any] = {
        "bias_dps": {
            axis: {"mean": float(m), "std": float(s)}
            for axis, m, s in zip(AXES, rates.mean_dps, rates.std_dps, strict=True)
        },
        "moving": bool(rest_warnings(rows[:, 1:])),
    }
    wander = angle_wander(judged_angle(step, rates)[1]) if step == "gyro-drift" else None
    if wander is not None:
        facts["angle_wander_deg"] = _by_axis(wander)
    return facts


def _shown_rows(
    step: str, table: RawTable, session: Session
) -> tuple[NDArray[np.float64], float, float] | None:
    """A shown step's rows (n, 4) of t_s (NaN where untimed) and its sensor's counts, its
    counts per unit and rate; None for the other steps, or too few rows."""
    sensor = sensor_of(step)
    names = SENSOR_COLUMNS[sensor]
    if not shown_for(step) or not table.has(*names) or len(table.data) < 2:
        return None
    counts = session_options(session, step, StepOptions()).counts_per_unit[sensor]
    rate = float(session.steps[step].get("rate_hz") or 100.0)
    times = table.get("t_s")[:, 0] if table.has("t_s") else np.full(len(table.data), np.nan)
    return np.column_stack([times, table.get(*names)]), counts, rate


def _turns(
    table: RawTable, session: Session, rows: NDArray[np.float64], rate: float
) -> list[NDArray[np.intp]]:
    """The turns the fit will take: those marked, each cut where it holds more than one, or
    those found in an unmarked recording, as a headless capture's is."""
    options = session_options(session, "gyro-scale", StepOptions())
    return turn_rows(table, row_times(rows, rate), options)


def _number(value: float | None) -> float | None:
    return None if value is None else float(value)


def _by_axis(values: NDArray[np.float64]) -> dict[str, float]:
    return {axis: float(v) for axis, v in zip(AXES, values, strict=True)}


def calibration_check(session: Session, step: str, table: RawTable) -> LiveCheck | None:
    """The session's calibration applied to a step's samples, as the app applies it live; none
    for a step that does not turn the sensor, where there is no calibration yet, or where it is
    of another sensor than the step's."""
    if step not in COVERAGE_SENSORS:
        return None
    try:
        check = LiveCheck.of(session.read_calibration())
    except SessionError:
        return None
    recorded = session.step_device(step)
    if check is None or not same_source(check.device, recorded):
        return None
    check.add(table.data, table.columns)
    return check
