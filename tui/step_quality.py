"""What a step still needs, as text, from its samples so far: the sides held (six-position), the
bias with its spread (gyro rests) and how far its angle wanders (drift), or the angle turned
about each axis (gyro-scale). The app shows it live; a headless capture ends with it."""

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.gyro import TURN_REST_S, integrated_angle_deg, rest_warnings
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
    times, dps = timed_rates(rows, counts_per_unit, rate_hz)
    if step == "gyro-scale":
        return f"{label}turned{so_far} (deg): " + turned_text(angle_deg(step, dps, times))
    if step == "gyro-drift":
        return bias_text(values, dps, so_far) + "\n" + wander_text(angle_deg(step, dps, times))
    return bias_text(values, dps, so_far)


def timed_rates(
    rows: NDArray[np.float64], counts_per_unit: float, rate_hz: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The rows' times (n,), spaced at `rate_hz` where untimed, and rates (n, 3) in dps."""
    times = rows[:, 0] if not np.isnan(rows[:, 0]).any() else np.arange(len(rows)) / rate_hz
    return times, rows[:, 1:] / counts_per_unit


def angle_deg(
    step: str, dps: NDArray[np.float64], times: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The angle (n, 3) a plotted step is judged by: a rest's with its mean rate (the bias so
    far) removed, as the drift fit takes it; a turn's less the mean of the rest before it, as
    the scale fit takes it where no rest was recorded."""
    if step == "gyro-scale":
        return integrated_angle_deg(dps - dps[times - times[0] <= TURN_REST_S].mean(axis=0), times)
    return integrated_angle_deg(dps - dps.mean(axis=0), times)


def sides_text(accel: NDArray[np.float64], rate_hz: float) -> str:
    still, expected = detect_sides(accel, rate_hz)
    seen = set(side_names(expected[still])) if still.any() else set()
    marks = "  ".join(f"{side} {'✓' if side in seen else '·'}" for side in SIDES)
    return f"sides held: {marks}   ({len(seen)} of 6)"


def bias_text(counts: NDArray[np.float64], dps: NDArray[np.float64], so_far: str) -> str:
    mean, spread = dps.mean(axis=0), dps.std(axis=0)
    parts = [f"{axis} {m:+.3f} ± {s:.3f}" for axis, m, s in zip("xyz", mean, spread, strict=True)]
    # a rest that moves gives no bias: said where the bias is, while there is time to redo it
    label = "MOVING, hold still: " if rest_warnings(counts) else f"bias{so_far} (dps): "
    return label + "   ".join(parts)


def wander_text(angle: NDArray[np.float64]) -> str:
    """How far the angle of the bias-removed rates has strayed: the drift fit's largest angle,
    as the rest goes on."""
    if len(angle) < 2:
        return ""
    wander = np.max(np.abs(angle), axis=0)
    parts = [f"{axis} {w:.3f}" for axis, w in zip("xyz", wander, strict=True)]
    return "angle wander, bias removed (deg): " + "   ".join(parts)


def turned_text(angle: NDArray[np.float64]) -> str:
    """The angle turned about each axis by the newest sample."""
    return "   ".join(f"{axis} {a:+7.1f}" for axis, a in zip("xyz", angle[-1], strict=True))
