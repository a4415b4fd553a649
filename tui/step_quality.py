"""What a step still needs, as text, from its samples so far: the sides held (six-position), the
bias with its spread (gyro rests) and how far its angle wanders (drift), or the angle turned
about each axis (gyro-scale). The app shows it live; a headless capture ends with it."""

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.gyro import RateIntegral, rest_warnings
from tumblecal.algorithms.session.names import SIDE_CODES as SIDES
from tumblecal.algorithms.six_position import detect_sides, side_names


def shown_for(step: str) -> bool:
    return step == "six-position" or step.startswith("gyro")


def sensor_of(step: str) -> str:
    """The sensor whose samples a shown step's text is of."""
    return "accel" if step == "six-position" else "gyro"


PLOT_TITLES = {  # the steps whose angle the app plots, and what the plot shows
    "gyro-drift": "angle, bias removed (deg) against time: the drift",
    "gyro-scale": "angle turned (deg) against time",
}


def step_quality_text(
    step: str,
    rows: NDArray[np.float64],
    counts_per_unit: float,
    rate_hz: float,
    label: str = "",
    so_far: str = " so far",
) -> str:
    """Rows (n, 4) of t_s (NaN where untimed, then `rate_hz` spaces them) and the step's sensor
    in counts, `counts_per_unit` per g or dps; `label` heads a gyro-scale turn's line, and
    `so_far` ("" once the recording has ended) qualifies the bias and the angle turned."""
    values = rows[:, 1:]
    if step == "six-position":
        return sides_text(values, rate_hz)
    return gyro_text(step, rates_of(rows, counts_per_unit, rate_hz), values, label, so_far)


def rates_of(rows: NDArray[np.float64], counts_per_dps: float, rate_hz: float) -> RateIntegral:
    """The integral of rows (n, 4) of t_s (as `row_times` takes it) and rates in counts."""
    rates = RateIntegral()
    rates.add(row_times(rows, rate_hz), rows[:, 1:] / counts_per_dps)
    return rates


def row_times(rows: NDArray[np.float64], rate_hz: float) -> NDArray[np.float64]:
    """The t_s of rows (n, k), or, where any is NaN (untimed), times spaced at `rate_hz`."""
    return rows[:, 0] if not np.isnan(rows[:, 0]).any() else np.arange(len(rows)) / rate_hz


def gyro_text(
    step: str, rates: RateIntegral, counts: NDArray[np.float64], label: str, so_far: str
) -> str:
    """A gyroscope step's text from its rates so far; `counts` (n, 3) are its samples (or those
    kept of them), whose jitter tells a rest that moved."""
    if step == "gyro-scale":
        return f"{label}turned{so_far} (deg): " + turned_text(judged_angle(step, rates)[1])
    text = bias_text(rates, counts, so_far)
    if step == "gyro-drift":
        return text + "\n" + wander_text(judged_angle(step, rates)[1])
    return text


def judged_angle(step: str, rates: RateIntegral) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Times (k,) and the angle (k, 3) a rest or a turn is judged by: a rest's with its mean
    rate (the bias so far) removed, as the drift fit takes it; a turn's less the median of its
    first half second, as the scale fit takes it where no rest was recorded."""
    return rates.angle_deg(rates.rest_bias_dps if step == "gyro-scale" else rates.mean_dps)


def sides_held(accel: NDArray[np.float64], rate_hz: float) -> list[str]:
    """The sides (+x, -x, ...) the accelerometer samples (n, 3) were held still on, in order."""
    still, expected = detect_sides(accel, rate_hz)
    seen = set(side_names(expected[still])) if still.any() else set()
    return [side for side in SIDES if side in seen]


def sides_text(accel: NDArray[np.float64], rate_hz: float) -> str:
    return _sides_line(sides_held(accel, rate_hz))


def axis_sides_text(axis: NDArray[np.float64], expected: NDArray[np.float64]) -> str:
    """The sides held in the course's one-axis form: a row is an axis (0..2), its reading, and
    the value it should read (+-1 g in any unit)."""
    seen = [
        side
        for side in SIDES
        if np.any(
            (axis == "xyz".index(side[1])) & (np.sign(expected) == (-1 if side[0] == "-" else 1))
        )
    ]
    return _sides_line(seen, ", one axis a row")


def _sides_line(seen: list[str], form: str = "") -> str:
    marks = "  ".join(f"{side} {'✓' if side in seen else '·'}" for side in SIDES)
    return f"sides held: {marks}   ({len(seen)} of 6{form})"


def bias_text(rates: RateIntegral, counts: NDArray[np.float64], so_far: str) -> str:
    parts = [
        f"{axis} {m:+.3f} ± {s:.3f}"
        for axis, m, s in zip("xyz", rates.mean_dps, rates.std_dps, strict=True)
    ]
    # a rest that moves gives no bias: said where the bias is, while there is time to redo it
    label = "MOVING, hold still: " if rest_warnings(counts) else f"bias{so_far} (dps): "
    return label + "   ".join(parts)


def angle_wander(angle: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """How far the angle (k, 3) of the bias-removed rates has strayed: the drift fit's largest
    angle by axis, as the rest goes on; None before there are two samples."""
    return np.max(np.abs(angle), axis=0) if len(angle) >= 2 else None


def wander_text(angle: NDArray[np.float64]) -> str:
    wander = angle_wander(angle)
    if wander is None:
        return ""
    parts = [f"{axis} {w:.3f}" for axis, w in zip("xyz", wander, strict=True)]
    return "angle wander, bias removed (deg): " + "   ".join(parts)


def turned_text(angle: NDArray[np.float64]) -> str:
    """The angle turned about each axis by the newest sample."""
    return "   ".join(f"{axis} {a:+7.1f}" for axis, a in zip("xyz", angle[-1], strict=True))
