"""Step 3 of the lab: gyroscope bias, bias drift (with the rest's Allan deviation, `allan`),
and scale from a known turn.

References
----------
.. [1] UCSC ECE 167 Lab 3: bias from a 10 s rest; drift by the cumulative trapezoid integral of
   the bias-removed rate; scale so a turn's integral equals its known angle.
"""

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy
from numpy.typing import ArrayLike, NDArray

from tumblecal.algorithms.allan import allan_summary
from tumblecal.algorithms.checks import as_samples, require_samples
from tumblecal.algorithms.errors import CalibrationError, DegenerateDataError, UnitMismatchError
from tumblecal.algorithms.result import Algorithm, Calibration
from tumblecal.algorithms.tables import SENSOR_COLUMNS
from tumblecal.algorithms.thinned import ThinnedRows

AXES = "xyz"
# mean squared step over variance (von Neumann): 2 for the white noise of a rest, under 0.7 in
# the course's turns, where the rates wander rather than jitter
REST_WHITENESS = 1.0
# a MEMS gyroscope at rest jitters by about 0.1 dps (the BNO055's 0.014 dps/sqrt(Hz) over its
# bandwidth); the course's BNO055 rests, by 1.1 to 1.2: past this, the unit is the likelier fault
MAX_REST_NOISE_DPS = 3.0
# a rest in whole numbers that jitters over several of them was logged in counts: rates in dps
# or rad/s come with fractions (the BNO055's, in steps of 1/16 dps)
MIN_WHOLE_JITTER = 1.0
# rests logged sparser than this are single readings far apart (the chip outputs 100/s): their
# short-time Allan deviation is of one reading's noise, not of the noise averaged over the gap
SPARSE_INTERVAL_S = 0.05
# a rest's uncertainties come from the means of this many stretches of it: a bias wanders
# slowly (bias instability), neighbouring samples share the wander, and a formula of
# independent samples would call the bias known far better than it is
ERROR_BLOCKS = 20
# a turn about an axis tilted by t from the sensor's reads cos(t) of its angle on that axis:
# past this the scale it gives is over 1% off
MAX_TURN_TILT_DEG = 8.0
# a turn's first half second gives its bias where no rest was recorded: its median, so a turn
# begun within it (the course's z turn starts at 0.28 s) moves it only past half of it
TURN_REST_S = 0.5
# a turn's scale read with its own first rest's bias, against the bias it was given (gyro-bias's):
# past this apart, and past BIAS_APART_ERRORS standard errors of that rest's median, the bias
# moved between the two recordings, and the scale depends on which one is right
SCALE_APART = 0.01
BIAS_APART_ERRORS = 4.0
# one recording of several turns is cut where the sensor rests between them: it turns where
# its rate, averaged over TURN_SMOOTH_S, is past TURN_MOVING_DPS (a hand turns at tens of dps,
# the course's slowest at 8; a rest averaged so jitters by well under 1); a stretch of turning
# under TURN_KNOCK_SHARE of the known angle is a knock, and turning about one axis under
# TURN_LEAST_SHARE of it (less than `gyro_scale` takes for a turn) a repositioning: neither is
# a turn of its own
TURN_SMOOTH_S = 0.25
TURN_MOVING_DPS = 3.0
TURN_KNOCK_SHARE = 0.1
TURN_LEAST_SHARE = 0.5


def _rates(rates: ArrayLike) -> NDArray[np.float64]:
    array = np.asarray(rates, dtype=np.float64)
    return as_samples(array, "gyroscope rates", columns=1 if array.ndim == 1 else array.shape[1])


def _times(t_s: ArrayLike, n: int) -> NDArray[np.float64]:
    times = np.asarray(t_s, dtype=np.float64)
    if times.shape != (n,) or not np.all(np.isfinite(times)):
        raise CalibrationError(
            f"need one finite timestamp per sample ({n}), got shape {times.shape}"
        )
    if np.any(np.diff(times) <= 0):
        raise CalibrationError("timestamps must increase: check the time column and its unit")
    return times


def rest_warnings(
    samples: NDArray[np.float64], counts_per_dps: float | None = None
) -> tuple[str, ...]:
    """A warning when rates (n, d) that should be a rest move: their bias would be a motion's.
    With `counts_per_dps`, one too when a rest that jitters does so beyond any gyroscope's
    noise: the log is then likely in another unit than the one given."""
    variance = samples.var(axis=0)
    steps = np.mean(np.diff(samples, axis=0) ** 2, axis=0)
    ratio = np.divide(steps, variance, out=np.full_like(variance, 2.0), where=variance > 0)
    moving = [AXES[axis] for axis in np.flatnonzero(ratio < REST_WHITENESS)]
    if moving:
        return (
            f"the {', '.join(moving)} rates wander rather than jitter (step/variance ratio "
            f"{float(ratio.min()):.2f}, where a rest gives 2): the sensor moved, so the bias is "
            "the mean of a motion; record it lying still",
        )
    if counts_per_dps is None:
        return ()
    if counts_per_dps >= 16:  # as many counts as the BNO055's or more: already fine
        return ()
    jitter = float(np.sqrt(variance.max()))
    noise_dps = jitter / counts_per_dps
    at_bno055 = f"At the BNO055's 16 counts/dps it reads {jitter / 16:.3g} dps"
    if noise_dps > MAX_REST_NOISE_DPS:
        return (
            f"the rest jitters by {noise_dps:.3g} dps at {counts_per_dps:g} counts/dps, more than "
            f"a gyroscope at rest ({MAX_REST_NOISE_DPS:g} dps): is the log in counts? {at_bno055}",
        )
    if jitter >= MIN_WHOLE_JITTER and np.all(samples == np.round(samples)):
        return (
            f"every rate of the rest is a whole number, jittering by {jitter:.3g}, where rates "
            f"at {counts_per_dps:g} counts/dps would show fractions: is the log in counts? "
            f"{at_bno055}",
        )
    return ()


def axis_names(axes: Sequence[str] | None, d: int) -> list[str]:
    """The rate columns' axes, in the order of A's rows: gx, gy, gz unless named."""
    names = list(axes) if axes is not None else list(SENSOR_COLUMNS["gyro"][:d])
    if len(names) != d:
        raise CalibrationError(f"{d} rate column(s) but {len(names)} axis name(s): {names}")
    return names


def block_means(values: NDArray[np.float64], blocks: int = ERROR_BLOCKS) -> NDArray[np.float64]:
    """The means of `blocks` consecutive, near-equal stretches of `values` (n, ...)."""
    edges = np.linspace(0, len(values), min(blocks, len(values)) + 1).astype(np.intp)
    sums = np.add.reduceat(values, edges[:-1], axis=0)
    return sums / np.diff(edges).reshape(-1, *([1] * (values.ndim - 1)))


def mean_std_error(samples: NDArray[np.float64]) -> NDArray[np.float64]:
    """The standard error of a rest's mean (n, d), from its stretches' means: the wander they
    share counts, where std / sqrt(n) counts only the jitter."""
    means = block_means(samples)
    return means.std(axis=0, ddof=1) / np.sqrt(len(means))


def gyro_bias(
    rates: ArrayLike,
    counts_per_dps: float,
    raw_unit: str = "counts",
    axes: Sequence[str] | None = None,
) -> Calibration:
    """Bias (mean +- std per axis) from a rest ([1]); `corrected = (raw - bias) / counts_per_dps`.

    Parameters
    ----------
    rates : (n, d) counts at rest, d = 1..3 axes
    counts_per_dps : the sensor's nominal sensitivity (16 for the BNO055)
    axes : the columns' axes (default gx, gy, gz, as many as there are), kept in the details
    """
    samples = _rates(rates)
    require_samples(len(samples), 10, "gyroscope samples", "bias estimate")
    bias = samples.mean(axis=0)
    std = samples.std(axis=0, ddof=1)
    d = samples.shape[1]
    A = np.eye(d) / counts_per_dps
    return Calibration(
        sensor="gyro",
        A=A,
        b=-A @ bias,
        raw_unit=raw_unit,
        unit="dps",
        reference_magnitude=None,
        algorithm=Algorithm("gyro-bias", {"counts_per_dps": counts_per_dps}),
        metrics={
            "train": {
                "samples": len(samples),
                "std_dps": (std / counts_per_dps).tolist(),
                "bias_std_error_dps": (mean_std_error(samples) / counts_per_dps).tolist(),
            }
        },
        details={
            "axes": axis_names(axes, d),
            "bias_counts": bias.tolist(),
            "bias_dps": (bias / counts_per_dps).tolist(),
            "std_counts": std.tolist(),
        },
        warnings=rest_warnings(samples, counts_per_dps),
    )


def integrated_angle_deg(
    rates_dps: NDArray[np.float64], t_s: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Cumulative trapezoid integral of rates (n, d) over t (n,): the angle (n, d), degrees."""
    return scipy.integrate.cumulative_trapezoid(rates_dps, t_s, axis=0, initial=0)


def _zeros() -> NDArray[np.float64]:
    return np.zeros(3)


@dataclass(eq=False)
class RateIntegral:
    """A gyroscope's rates as their blocks arrive: their mean and spread, and the angle they
    integrate to, exact at every sample kept however long the capture runs.

    The angle less a bias b is the raw angle less `b (t - t0)` (the trapezoid is linear), so it
    is kept without the bias and takes whichever is asked for: the mean so far (a drift), or
    the median of the first `rest_s` (a turn, as `gyro_scale` takes it). Integrating only the
    samples kept for a live picture instead, and removing their mean, reads a 30 min rest's
    0.3 deg wander as 9 deg.
    """

    rest_s: float = TURN_REST_S
    count: int = 0
    kept: ThinnedRows = field(default_factory=lambda: ThinnedRows(4))  # t, then the angle
    t0_s: float = 0.0
    _first: NDArray[np.float64] = field(default_factory=_zeros)  # sums are about it: no
    _sum: NDArray[np.float64] = field(default_factory=_zeros)  # cancellation in the spread
    _sum_sq: NDArray[np.float64] = field(default_factory=_zeros)
    _rest: list[NDArray[np.float64]] = field(default_factory=list)  # the first rest_s's rates
    _last: tuple[float, NDArray[np.float64], NDArray[np.float64]] = field(
        default_factory=lambda: (0.0, np.zeros(3), np.zeros(3))
    )  # the newest sample's time, rate and angle

    def add(self, t_s: NDArray[np.float64], rates_dps: NDArray[np.float64]) -> None:
        """A block: times (n,), increasing, and rates (n, 3) in dps."""
        if not len(t_s):
            return
        if not self.count:
            self.t0_s, self._first = float(t_s[0]), rates_dps[0].copy()
            self._last = (self.t0_s, self._first, np.zeros(3))
        last_t, last_rate, last_angle = self._last
        # the trapezoid goes on from the last sample of the block before
        angle = last_angle + scipy.integrate.cumulative_trapezoid(
            np.vstack([last_rate, rates_dps]), np.r_[last_t, t_s], axis=0
        )
        centred = rates_dps - self._first
        self._sum += centred.sum(axis=0)
        self._sum_sq += (centred**2).sum(axis=0)
        resting = t_s - self.t0_s <= self.rest_s
        if resting.any():
            self._rest.append(rates_dps[resting])
        self.count += len(t_s)
        self.kept.add(np.column_stack([t_s, angle]))
        self._last = (float(t_s[-1]), rates_dps[-1].copy(), angle[-1])

    @property
    def mean_dps(self) -> NDArray[np.float64]:
        return self._first + self._sum / self.count

    @property
    def std_dps(self) -> NDArray[np.float64]:
        offset = self._sum / self.count
        return np.sqrt(np.maximum(self._sum_sq / self.count - offset**2, 0.0))

    @property
    def rest_bias_dps(self) -> NDArray[np.float64]:
        """The median of the first `rest_s` seconds: a turn's bias where no rest was recorded."""
        return np.median(np.vstack(self._rest), axis=0) if self._rest else np.zeros(3)

    def angle_deg(
        self, bias_dps: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The kept samples' times (k,) and their angle (k, 3) with `bias_dps` removed."""
        t_s = self.kept.rows[:, 0]
        return t_s, self.kept.rows[:, 1:] - np.outer(t_s - self.t0_s, bias_dps)


def gyro_drift(
    rates: ArrayLike,
    t_s: ArrayLike,
    counts_per_dps: float,
    bias_counts: ArrayLike | None = None,
    raw_unit: str = "counts",
    axes: Sequence[str] | None = None,
) -> Calibration:
    """Bias drift over a long rest ([1]): the angle the bias-removed rates integrate to.

    The bias is the rest's own mean unless `bias_counts` (from a separate short rest) is given;
    with its own mean the drift shows how the bias wanders, not the bias itself.
    """
    samples = _rates(rates)
    require_samples(len(samples), 10, "gyroscope samples", "drift estimate")
    times = _times(t_s, len(samples))
    bias = samples.mean(axis=0) if bias_counts is None else np.asarray(bias_counts, dtype=float)
    if bias.shape != (samples.shape[1],):
        raise CalibrationError(
            f"a bias of {bias.size} axis(es) for rates of {samples.shape[1]}: give the rest of "
            "the same axes"
        )
    rates_dps = (samples - bias) / counts_per_dps
    angle = integrated_angle_deg(rates_dps, times)
    duration = float(times[-1] - times[0])
    slope = np.polyfit(times - times[0], angle, 1)[0]
    A = np.eye(samples.shape[1]) / counts_per_dps
    interval = float(np.median(np.diff(times)))
    allan = allan_summary(samples / counts_per_dps, 1 / interval)
    names = axis_names(axes, samples.shape[1])
    warnings = rest_warnings(samples, counts_per_dps) + allan_warnings(allan, names, duration)
    if interval > SPARSE_INTERVAL_S:
        warnings += (
            f"the rest's samples are {interval:.3g} s apart: if each is one reading, not the "
            "mean over that gap, the ARW and bias instability read off the Allan deviation are "
            "of single readings and too large (the bias and drift rate stand); record the rest "
            "at the chip's 100 samples/s to measure them",
        )
    return Calibration(
        sensor="gyro",
        A=A,
        b=-A @ bias,
        raw_unit=raw_unit,
        unit="dps",
        reference_magnitude=None,
        algorithm=Algorithm(
            "gyro-drift",
            {
                "counts_per_dps": counts_per_dps,
                "bias": "own mean" if bias_counts is None else "given",
            },
        ),
        metrics={"train": {"samples": len(samples), "duration_s": duration}},
        details={
            "axes": names,
            "bias_counts": bias.tolist(),
            "final_angle_deg": angle[-1].tolist(),
            "max_abs_angle_deg": np.max(np.abs(angle), axis=0).tolist(),
            "drift_deg_per_h": (np.atleast_1d(slope) * 3600).tolist(),
            "allan": allan,
        },
        warnings=warnings,
    )


MIN_TEMPERATURE_SPAN_C = 3.0  # a slope from fewer whole degrees is mostly their rounding


def bias_temperature_slope(
    rates_dps: NDArray[np.float64], temp_c: NDArray[np.float64]
) -> dict[str, Any] | None:
    """How a rest's bias follows the chip's temperature: the least-squares line of the rates
    (n, d) in dps against temp (n,) degC, per axis, with standard errors (None where the
    temperature spans under MIN_TEMPERATURE_SPAN_C). Reported, not applied: the model stays
    `corrected = A @ raw + b`, valid near the temperature it was made at."""
    span = float(np.ptp(temp_c)) if len(temp_c) else 0.0
    if span < MIN_TEMPERATURE_SPAN_C:
        return None
    centred = temp_c - temp_c.mean()
    slope = centred @ (rates_dps - rates_dps.mean(axis=0)) / (centred @ centred)
    # its error from the line through the stretches' means: the bias's own slow wander moves
    # neighbouring samples together, at the scale the temperature moves on. A temperature that
    # only flickers between two degrees leaves the stretches level: then the samples' own line
    block_temp = block_means(centred)
    if block_temp @ block_temp < 1e-3 * (centred @ centred) / len(centred):
        block_temp = centred
    residual = block_means(rates_dps - rates_dps.mean(axis=0), len(block_temp)) - np.outer(
        block_temp, slope
    )
    std_error = np.sqrt(
        np.sum(residual**2, axis=0) / (len(block_temp) - 2) / (block_temp @ block_temp)
    )
    return {
        "dps_per_degC": slope.tolist(),
        "std_error_dps_per_degC": std_error.tolist(),
        "from_degC": float(temp_c.min()),
        "to_degC": float(temp_c.max()),
    }


# counts per dps of the units gyro logs come in; a turn that reads within 10% of one is in it
GYRO_UNITS = {
    1.0: "a log in dps",
    np.pi / 180: "a log in rad/s",
    16.0: "the BNO055's counts",
    900 * np.pi / 180: "the BNO055's counts in rad/s mode",
}


def likely_gyro_unit(counts_per_dps: float) -> tuple[float, str]:
    """The log unit a turn's reading points to, and its name (else the reading itself, '')."""
    for value, name in GYRO_UNITS.items():
        if abs(counts_per_dps / value - 1) < 0.1:
            return float(value), f", as {name} would: {value:.6g}"
    return float(f"{counts_per_dps:.3g}"), ""


def gyro_scale(
    turns: list[tuple[ArrayLike, ArrayLike]],
    known_angle_deg: float,
    counts_per_dps: float,
    bias_counts: ArrayLike | None = None,
    rest_s: float = TURN_REST_S,
    raw_unit: str = "counts",
) -> Calibration:
    """Scale per axis from turns by a known angle ([1]): `integral * scale = known angle`; of
    turns about one axis, the last (one recorded again), and a turn cut short, none.

    Parameters
    ----------
    turns : (rates (n, 3) counts, t_s (n,)) of each turn, or of recordings of several turns
        about different axes with a rest between, which are cut into turns there (see
        `turn_spans`); each turn's axis is the one whose integral peaks highest, and the peak is
        the turn's angle (a turn out and back counts once)
    bias_counts : (3,) bias; None takes the median of each turn's first `rest_s` seconds
    """
    scale = np.ones(3)
    bias_used = np.zeros(3)
    measured: dict[str, float] = {}
    tilt: dict[str, float] = {}
    apart: list[str] = []
    spans: dict[str, list[float]] = {}
    cut: list[str] = []
    again: list[str] = []
    for samples, times in _each_turn(turns, known_angle_deg, counts_per_dps, bias_counts, rest_s):
        rest, bias = _turn_bias(samples, times, bias_counts, rest_s)
        rates_dps = (samples - bias) / counts_per_dps
        # the peak, not the end: a turn out and back (as the course recorded) ends near zero
        path = integrated_angle_deg(rates_dps, times)
        angle = path[np.argmax(np.abs(path), axis=0), np.arange(3)]
        axis = int(np.argmax(np.abs(angle)))
        still = _end_rate_dps(rates_dps, times)
        if still > TURN_MOVING_DPS:
            # stopped partway, it would read as a turn by the known angle: never a scale
            cut.append(f"{AXES[axis]} (at {angle[axis]:+.1f} deg, {still:.1f} dps)")
            continue
        if bias_counts is not None:
            apart += _bias_apart(samples, times, rest, bias, axis, known_angle_deg, counts_per_dps)
        ratio = abs(angle[axis]) / abs(known_angle_deg)
        if abs(angle[axis]) < 1.0:
            raise DegenerateDataError(
                f"the turn integrates to only {angle[axis]:.2f} deg: turn the sensor by "
                f"{known_angle_deg} deg about one axis while recording"
            )
        if not 0.5 < ratio < 2.0:  # no gyroscope is off by a factor of two
            implied, named = likely_gyro_unit(counts_per_dps * ratio)
            raise UnitMismatchError(
                f"the turn integrates to {angle[axis]:.1f} deg at {counts_per_dps:g} counts/dps, "
                f"not {known_angle_deg:g} deg: either it holds more than one turn (start each on "
                "its own: a file each, or t in the app) or the log's unit differs (it reads as "
                f"{counts_per_dps * ratio:.3g} counts/dps{named})",
                "gyro",
                implied,
            )
        if AXES[axis] in measured:  # a turn recorded again, or added since: the later stands
            again.append(AXES[axis])
        measured[AXES[axis]] = float(angle[axis])
        spans[AXES[axis]] = [float(times[0]), float(times[-1])]
        scale[axis] = abs(known_angle_deg) / abs(angle[axis])
        bias_used[axis] = bias[axis]
        # the angle about the other axes when this one peaked: how far the turn's axis leaned
        off_axis = float(np.linalg.norm(np.delete(path[np.argmax(np.abs(path[:, axis]))], axis)))
        tilt[AXES[axis]] = float(np.degrees(np.arctan2(off_axis, abs(angle[axis]))))
    if not measured:
        raise DegenerateDataError(
            f"the turn about {_listed(cut)} was still turning when its recording ended: record "
            f"each turn by {abs(known_angle_deg):g} deg from rest to rest"
            + (" (or the bias given is off by that rate)" if bias_counts is not None else "")
        )
    A = np.diag(scale) / counts_per_dps
    return Calibration(
        sensor="gyro",
        A=A,
        b=-A @ bias_used,
        raw_unit=raw_unit,
        unit="dps",
        reference_magnitude=None,
        algorithm=Algorithm(
            "gyro-scale",
            {
                "known_angle_deg": known_angle_deg,
                "counts_per_dps": counts_per_dps,
                "rest_s": rest_s,
            },
        ),
        metrics={"train": {"turns": len(spans)}},
        details={
            "turn_span_s": spans,
            "measured_angle_deg": measured,
            "tilt_deg": tilt,
            "scale": scale.tolist(),
            "scale_error_pct": {
                k: 100 * (abs(v) / abs(known_angle_deg) - 1) for k, v in measured.items()
            },
        },
        warnings=tuple(
            f"the {axis} turn's axis leaned {lean:.0f} deg off the sensor's {axis} axis (it "
            f"turned about the others as well), so its scale reads "
            f"{100 * (1 - np.cos(np.radians(lean))):.1f}% low: turn against a straight edge"
            for axis, lean in tilt.items()
            if lean > MAX_TURN_TILT_DEG
        )
        + tuple(apart)
        + tuple(
            f"the turn about {axis} was still turning when its recording ended: it is left out"
            for axis in cut
        )
        + tuple(
            f"more than one turn is about the {axis} axis: the last of them gives its scale, as a "
            "turn recorded again"
            for axis in dict.fromkeys(again)
        )
        + _unturned(measured, known_angle_deg, counts_per_dps),
    )


def _listed(names: list[str]) -> str:
    return " and ".join(names) if len(names) < 3 else ", ".join(names[:-1]) + " and " + names[-1]


def _end_rate_dps(rates_dps: NDArray[np.float64], times: NDArray[np.float64]) -> float:
    """How fast a turn's rates (n, 3) dps, bias removed, still turn over its last
    TURN_SMOOTH_S: past TURN_MOVING_DPS, its recording (or its mark) ended before the turn."""
    last = times >= times[-1] - TURN_SMOOTH_S
    return float(np.linalg.norm(rates_dps[last].mean(axis=0)))


def _unturned(
    measured: dict[str, float], known_angle_deg: float, counts_per_dps: float
) -> tuple[str, ...]:
    """A warning where some axis had no whole turn: its scale is the nominal one, unmeasured."""
    missing = [axis for axis in AXES if axis not in measured]
    if not missing:
        return ()
    named = _listed(missing)
    return (
        f"no turn about {named}: {'its scale stays' if len(missing) == 1 else 'their scales stay'}"
        f" 1 (the nominal {counts_per_dps:g} counts/dps), unmeasured; turn by "
        f"{abs(known_angle_deg):g} deg about {named} too, from rest to rest",
    )


def _turn_bias(
    samples: NDArray[np.float64],
    times: NDArray[np.float64],
    bias_counts: ArrayLike | None,
    rest_s: float,
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """A turn's first `rest_s` (a mask) and its bias: `bias_counts`, else that rest's median."""
    rest = times - times[0] <= rest_s
    if bias_counts is None:
        return rest, np.median(samples[rest], axis=0)
    return rest, np.asarray(bias_counts, dtype=float)


def _each_turn(
    recordings: list[tuple[ArrayLike, ArrayLike]],
    known_angle_deg: float,
    counts_per_dps: float,
    bias_counts: ArrayLike | None,
    rest_s: float,
) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """The rates (n, 3) and times (n,) of each turn the recordings hold."""
    parts = []
    for rates, t_s in recordings:
        samples = _rates(rates)
        if samples.shape[1] != 3:
            raise CalibrationError("a turn needs three rate columns (gx, gy, gz)")
        times = _times(t_s, len(samples))
        spans = turn_spans(samples, times, known_angle_deg, counts_per_dps, bias_counts, rest_s)
        parts += [(samples[begin:end], times[begin:end]) for begin, end in spans]
    return parts


def turn_spans(
    samples: NDArray[np.float64],
    times: NDArray[np.float64],
    known_angle_deg: float,
    counts_per_dps: float,
    bias_counts: ArrayLike | None = None,
    rest_s: float = TURN_REST_S,
) -> list[tuple[int, int]]:
    """Where a recording of rates (n, 3) counts at times (n,) holds turns about different axes
    one after another, the rows (begin, end) of each, from halfway through the rest before it
    to halfway through the rest after; else the whole recording.

    The stretches of turning each turn about the axis their angle moves furthest on; those
    about one axis in a row are one turn (out and back, or paused midway), and one that turns
    under half the known angle about it (a knock, a repositioning) is no turn: it is left out.
    The bias is `bias_counts`, else the median of the first `rest_s`, as `gyro_scale` takes it.
    """
    _, bias = _turn_bias(samples, times, bias_counts, rest_s)
    rates_dps = (samples - bias) / counts_per_dps
    interval = float(np.median(np.diff(times))) if len(times) > 1 else 1.0
    window = max(1, round(TURN_SMOOTH_S / max(interval, 1e-9)))
    smoothed = scipy.ndimage.uniform_filter1d(rates_dps, window, axis=0, mode="nearest")
    moving = np.linalg.norm(smoothed, axis=1) > TURN_MOVING_DPS
    edges = np.flatnonzero(np.diff(np.r_[0, moving.astype(np.int8), 0]))
    path = integrated_angle_deg(rates_dps, times)

    def reach(begin: int, end: int) -> NDArray[np.float64]:
        return np.abs(path[begin:end] - path[begin]).max(axis=0)

    runs = list(zip(edges[::2], edges[1::2], strict=True))
    reaches = [reach(begin, end) for begin, end in runs]
    knock = TURN_KNOCK_SHARE * abs(known_angle_deg)
    stretches = [
        (begin, end, int(np.argmax(far)))
        for (begin, end), far in zip(runs, reaches, strict=True)
        if far.max() >= knock
    ]
    turns = _about_one_axis(stretches)
    least = TURN_LEAST_SHARE * abs(known_angle_deg)
    turns = _about_one_axis([t for t in turns if reach(t[0], t[1])[t[2]] >= least])
    if len(turns) < 2:
        return [(0, len(times))]
    # each turn from halfway through the rest before it to halfway through the one after: a
    # knock or repositioning between turns is in neither, where it would read as a lean
    spans = []
    for begin, end, _ in turns:
        before = max((stop for _, stop in runs if stop <= begin), default=None)
        after = min((start for start, _ in runs if start >= end), default=None)
        spans.append(
            (
                0 if before is None else (before + begin) // 2,
                len(times) if after is None else (end + after) // 2,
            )
        )
    return spans


def _about_one_axis(stretches: list[tuple[int, int, int]]) -> list[tuple[int, int, int]]:
    """Stretches (begin, end, axis) in order, those about one axis in a row joined."""
    joined: list[tuple[int, int, int]] = []
    for begin, end, axis in stretches:
        if joined and joined[-1][2] == axis:
            joined[-1] = (joined[-1][0], end, axis)
        else:
            joined.append((begin, end, axis))
    return joined


def _bias_apart(
    samples: NDArray[np.float64],
    times: NDArray[np.float64],
    rest: NDArray[np.bool_],
    bias: NDArray[np.float64],
    axis: int,
    known_angle_deg: float,
    counts_per_dps: float,
) -> list[str]:
    """A warning where the turn's own first rest, still, reads a bias that moves its scale past
    SCALE_APART from the one the given bias gives: the bias changed between the recordings (a
    power cycle, warming), or the turns were logged already corrected (a fusion mode's rates)."""
    still = samples[rest, axis]
    own = float(np.median(still))
    spread = 1.4826 * float(np.median(np.abs(still - own)))  # the noise, past a turn's start
    if len(still) < 5 or spread / counts_per_dps > MAX_REST_NOISE_DPS:
        return []
    if abs(own - bias[axis]) <= BIAS_APART_ERRORS * 1.2533 * spread / np.sqrt(len(still)):
        return []  # within the median's standard error, 1.2533 sigma / sqrt(n)
    scales = []
    for value in (bias[axis], own):
        path = integrated_angle_deg((samples[:, axis] - value) / counts_per_dps, times)
        scales.append(abs(known_angle_deg) / max(float(np.max(np.abs(path))), 1e-12))
    if abs(scales[1] / scales[0] - 1) <= SCALE_APART:
        return []
    name = AXES[axis]
    return [
        f"the {name} turn's own first rest reads a bias {(own - bias[axis]) / counts_per_dps:+.3g} "
        f"dps from the one given (gyro-bias's, or --bias-from), which would make its scale "
        f"{scales[1]:.4f}, not {scales[0]:.4f}: the bias changed between the two recordings (a "
        "power cycle, warming), or the turns were logged already corrected; record the rest just "
        "before the turns, from the same power-up"
    ]


def allan_warnings(
    allan: dict[str, Any], axes: Sequence[str], duration_s: float
) -> tuple[str, ...]:
    """A warning of the axes whose bias instability is an upper bound: their curve still fell."""
    falling = [
        (axis[-1], value)
        for axis, value, reached in zip(
            axes,
            allan.get("bias_instability_deg_per_h", ()),
            allan.get("bias_instability_floor_reached", ()),
            strict=True,
        )
        if not reached
    ]
    if not falling:
        return ()
    names = _listed([axis for axis, _ in falling])
    values = ", ".join(f"{value:.3g}" for _, value in falling)
    bounds = "are upper bounds" if len(falling) > 1 else "is an upper bound"
    longer = (
        "of 30 min or more"
        if duration_s < 1800
        else f"longer than this one's {duration_s / 60:.0f} min"
    )
    return (
        f"the Allan deviation about {names} still falls at the longest tau read "
        f"({allan['read_to_tau_s']:.3g} s, at most a ninth of the rest): its flat part, where "
        f"bias instability is read, lies further out, so {values} deg/h {bounds}; record a "
        f"rest {longer} to read it",
    )
