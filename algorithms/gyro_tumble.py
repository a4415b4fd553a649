"""The gyroscope from a tumble with holds: its scale and axis misalignment from the turns between
the holds, with no known angle and no turntable ([1], the gyroscope half of the method whose
still holds `stillness` finds).

Each hold's calibrated accelerometer gives gravity's direction in the sensor. Between two holds
the sensor turned by what its calibrated rates integrate to, and that turn must carry the first
hold's gravity onto the next one's. A turn about gravity itself leaves gravity where it was, so
each move fixes two of the three axes of its turn; moves in many orientations fix all nine
entries of A. The gyroscope is so corrected into the accelerometer's corrected axes, whatever
way its chip sits beside the accelerometer.

Rates are integrated sample by sample as rotations (each interval at the mean of its two
samples' rates), not as angles per axis: a tumble turns about changing axes.

References
----------
.. [1] D. Tedaldi, A. Pretto, E. Menegatti, "A robust and easy to implement method for IMU
   calibration without external equipments", ICRA 2014 (imu_tk): gyroscope scale and
   misalignment from the rotations between static intervals, matched to gravity's directions.
"""

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy
from numpy.typing import ArrayLike, NDArray

from tumblecal.algorithms.checks import as_samples
from tumblecal.algorithms.errors import CalibrationError, DegenerateDataError
from tumblecal.algorithms.result import Algorithm, Calibration
from tumblecal.algorithms.split import split_samples

AXES = "xyz"
# a hold shorter than this gives gravity's direction from too few samples to trust
MIN_HOLD_S = 0.2
# moves (turns between two holds) that fix the nine entries of A well; fewer fit the three
# scales alone, and under MIN_MOVES none
FULL_MODEL_MOVES = 12
MIN_MOVES = 4
# the smallest singular value of the fit's Jacobian over the largest: below this, the turns went
# about too few axes to tell the misalignment apart, and the three scales alone are fitted
MIN_CONDITION = 0.02
# a move whose samples are further apart than this many times the recording's usual interval
# lost samples in between, and its turn cannot be integrated
GAP_FACTOR = 5.0
# a move longer than this is a sensor carried about, not a turn: a bias 0.05 dps off (a few
# seconds of holds read it to about that) integrates to half a degree over it
MAX_MOVE_S = 10.0
# turning past this per sample, the sampled rates miss how a turn's axis moved within an
# interval (coning): the simulator's quick half-second turns reach 7 deg a sample at 100 Hz
MAX_STEP_DEG = 10.0
# a gyroscope past its range reads its largest value sample after sample: this many in a row at
# an axis's extreme (past CLIPPED_DPS), and the turn holding them read short
CLIPPED_RUN = 3
CLIPPED_DPS = 100.0
# the robust loss's scale, as a multiple of the plain fit's median gravity error: a hold bumped
# while the detector called it still then weighs little
ROBUST_SCALE = 3.0
# the share of the holds' rates cut from either end of each axis's for its bias
BIAS_TRIM = 0.1
# a turn that leaves gravity past both of these from where the next hold reads it, once fitted,
# is no scale's doing: the sensor was knocked within a hold, or rows were lost that the times do
# not show (a resumed capture); its median turn is left a few tenths of a degree off
OUTLIER_MIN_DEG = 3.0
OUTLIER_FACTOR = 5.0
# calibrated turns that still leave gravity past both of these off (RMS, and as a share of the
# uncalibrated), where a simulated BNO055's leave 0.2 to 0.3 deg and a tenth to a fifth: the
# rates' times are off. A chip polled at its own rate slips a sample every second or so (1.3 to
# 1.4 deg, 0.5 to 0.75 of the nominal, read at 99.1 Hz against 100), or the holds moved
SLIPPED_DEG = 0.8
SLIPPED_SHARE = 0.4
# the training moves a fit takes, spread through a longer tumble: they fix A to a few hundredths
# of a percent, and every step of the solver integrates each one's samples again
MAX_FIT_MOVES = 120


@dataclass(frozen=True, eq=False)
class Moves:
    """The turns between consecutive holds of one recording.

    `before`, `after` (k, 3): gravity's unit direction in each move's first and last hold;
    `begin`, `end` (k,): the rows of the two holds' middles, between which the move's rates
    are integrated; `turned_deg` (k,): how far gravity turned.
    """

    before: NDArray[np.float64]
    after: NDArray[np.float64]
    begin: NDArray[np.intp]
    end: NDArray[np.intp]
    gaps: int = 0  # moves left out for samples lost within them
    long: int = 0  # moves left out for taking over MAX_MOVE_S
    clipped: int = 0  # moves left out for rates past the gyroscope's range

    @property
    def turned_deg(self) -> NDArray[np.float64]:
        return _angle_deg(self.before, self.after)

    def __len__(self) -> int:
        return len(self.begin)

    def subset(self, rows: NDArray[np.intp]) -> "Moves":
        return Moves(self.before[rows], self.after[rows], self.begin[rows], self.end[rows])

    def without(self, dropped: NDArray[np.bool_]) -> "Moves":
        """These moves but those (k,) `dropped` for clipped rates, counted."""
        kept = self.subset(np.flatnonzero(~dropped))
        return replace(kept, gaps=self.gaps, long=self.long, clipped=int(dropped.sum()))


def hold_spans(still: ArrayLike, min_samples: int) -> NDArray[np.intp]:
    """(k, 2) first row and one past the last of each run of `still` samples at least
    `min_samples` long."""
    flags = np.concatenate([[0], np.asarray(still, dtype=np.int8), [0]])
    spans = np.flatnonzero(np.diff(flags)).reshape(-1, 2)
    return spans[spans[:, 1] - spans[:, 0] >= max(1, min_samples)]


def _unit(vectors: NDArray[np.float64]) -> NDArray[np.float64]:
    return vectors / np.maximum(np.linalg.norm(vectors, axis=-1, keepdims=True), 1e-300)


def _angle_deg(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    return np.degrees(np.arctan2(cross, np.sum(a * b, axis=-1)))


def tumble_moves(
    gravity: ArrayLike, t_s: ArrayLike, still: ArrayLike, min_hold_s: float = MIN_HOLD_S
) -> Moves:
    """The moves between the holds of a tumble: `gravity` (n, 3) the calibrated accelerometer,
    `t_s` (n,) its times, `still` (n,) its samples at rest."""
    values = as_samples(gravity, "accelerometer samples")
    times = np.asarray(t_s, dtype=np.float64)
    interval = float(np.median(np.diff(times))) if len(times) > 1 else 0.0
    if not interval > 0:
        raise CalibrationError("the tumble's times do not increase: give its rate or timestamps")
    spans = hold_spans(still, round(min_hold_s / interval))
    direction = np.array([_unit(values[a:z].mean(axis=0)) for a, z in spans]).reshape(-1, 3)
    middle = (spans[:, 0] + spans[:, 1] - 1) // 2
    begin, end = middle[:-1], middle[1:]
    # a move with a long gap between two of its samples lost part of its turn
    steps = np.diff(times)
    longest = np.array([steps[a:z].max() for a, z in zip(begin, end, strict=True)])
    whole = longest <= GAP_FACTOR * interval if len(longest) else np.zeros(0, dtype=bool)
    short = times[end] - times[begin] <= MAX_MOVE_S
    kept = whole & short
    return Moves(
        direction[:-1][kept],
        direction[1:][kept],
        begin[kept],
        end[kept],
        gaps=int((~whole).sum()),
        long=int((whole & ~short).sum()),
    )


def clipped_samples(rates: NDArray[np.float64], counts_per_dps: float) -> NDArray[np.bool_]:
    """Samples (n,) at which an axis reads its extreme CLIPPED_RUN times or more in a row: the
    gyroscope was past its range there (a BNO055 at 2000 dps), and read less than it turned."""
    clipped = np.zeros(len(rates), dtype=bool)
    for axis in rates.T:
        extreme = np.abs(axis).max() if len(axis) else 0.0
        if extreme < CLIPPED_DPS * counts_per_dps:
            continue
        at = np.abs(axis) == extreme
        for begin, end in hold_spans(at, CLIPPED_RUN):
            clipped[begin:end] = True
    return clipped


@dataclass(frozen=True, eq=False)
class _Padded:
    """Moves of one padded length: their intervals, padded with still ones to a power of two
    so consecutive pairs can be composed in halving rounds."""

    which: NDArray[np.intp]  # (g,) the moves, of all
    mid_counts: NDArray[np.float64]  # (g, L, 3) each interval's mean raw rate, counts
    dt: NDArray[np.float64]  # (g, L) each interval's length, s (0 in the padding)


@dataclass(frozen=True, eq=False)
class _Intervals:
    """A recording's rates as the fit integrates them, its moves grouped by padded length: a
    long move pads its own group, not every move to its length."""

    groups: tuple[_Padded, ...]
    count: int

    @classmethod
    def of(cls, rates: NDArray[np.float64], t_s: NDArray[np.float64], moves: Moves) -> "_Intervals":
        lengths = moves.end - moves.begin
        widths = np.array([1 << max(0, int(n - 1).bit_length()) for n in lengths], dtype=np.intp)
        groups = []
        for width in np.unique(widths):
            which = np.flatnonzero(widths == width)
            index = moves.begin[which, None] + np.arange(width)[None, :]
            valid = np.arange(width)[None, :] < lengths[which, None]
            index = np.where(valid, index, 0)
            mid = 0.5 * (rates[index] + rates[index + 1])
            dt = np.where(valid, t_s[index + 1] - t_s[index], 0.0)
            groups.append(_Padded(which, mid, dt))
        return cls(tuple(groups), len(moves))

    def carried(self, A: NDArray[np.float64], bias: NDArray[np.float64], before: Any) -> Any:
        """Where each move's turn carries gravity's direction `before` (k, 3) in the sensor."""
        carried = np.empty((self.count, 3))
        for group in self.groups:
            rates_dps = (group.mid_counts - bias) @ A.T
            # the sensor turning by w dt turns what it reads of a fixed vector by -w dt
            turn = _quaternions(-np.radians(rates_dps) * group.dt[..., None])
            while turn.shape[1] > 1:  # the later of each pair applied after the earlier
                turn = _product(turn[:, 1::2], turn[:, 0::2])
            carried[group.which] = _rotated(turn[:, 0], before[group.which])
        return carried

    def errors_deg(self, A: NDArray[np.float64], bias: NDArray[np.float64], moves: Moves) -> Any:
        """How far (k,) each of `moves` (these intervals') turn leaves gravity from where the
        next hold reads it, degrees."""
        return _angle_deg(self.carried(A, bias, moves.before), moves.after)


# Unit quaternions (w, x, y, z) on the last axis. scipy's Rotation composes a few hundred
# thousand of them 20 times slower, and a fit composes them at every step of its solver


def _quaternions(rotvec: NDArray[np.float64]) -> NDArray[np.float64]:
    """The rotations by `rotvec` (..., 3), radians about their direction."""
    angle = np.linalg.norm(rotvec, axis=-1, keepdims=True)
    safe = np.where(angle > 1e-8, angle, 1.0)
    # sin(angle / 2) / angle, by its series where the angle is too small to divide by
    ratio = np.where(angle > 1e-8, np.sin(angle / 2) / safe, 0.5 - angle**2 / 48)
    return np.concatenate([np.cos(angle / 2), rotvec * ratio], axis=-1)


def _product(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """The rotation `b`, then `a` (Hamilton's product a b)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def _rotated(q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """The vectors `v` (..., 3) turned by the unit quaternions `q` (..., 4)."""
    w, u = q[..., :1], q[..., 1:]
    t = 2 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def gravity_errors_deg(
    A: NDArray[np.float64],
    bias_counts: NDArray[np.float64],
    rates: NDArray[np.float64],
    t_s: NDArray[np.float64],
    moves: Moves,
) -> NDArray[np.float64]:
    """How far (k,) each move's integrated turn leaves gravity from where the next hold reads it,
    degrees."""
    if not len(moves):
        return np.zeros(0)
    return _Intervals.of(rates, t_s, moves).errors_deg(A, bias_counts, moves)


def _metrics(
    errors: NDArray[np.float64], nominal: NDArray[np.float64], moves: Moves
) -> dict[str, Any]:
    if not len(errors):
        return {}
    return {
        "moves": len(errors),
        "gravity_error_deg_rms": float(np.sqrt(np.mean(errors**2))),
        "gravity_error_deg_max": float(errors.max()),
        "nominal_error_deg_rms": float(np.sqrt(np.mean(nominal**2))),
        "turned_deg_median": float(np.median(moves.turned_deg)),
    }


@dataclass(frozen=True, eq=False)
class TumbleRates:
    """One tumble's gyroscope rates (n, 3) in counts, times (n,), and its moves."""

    rates: NDArray[np.float64]
    t_s: NDArray[np.float64]
    moves: Moves
    still: NDArray[np.bool_]

    @classmethod
    def of(
        cls,
        rates: ArrayLike,
        t_s: ArrayLike,
        gravity: ArrayLike,
        still: ArrayLike,
        counts_per_dps: float,
    ) -> "TumbleRates":
        """`gravity` (n, 3) is the calibrated accelerometer; `still` (n,) its samples at rest.
        Moves whose rates clipped are left out."""
        samples = as_samples(rates, "gyroscope samples")
        times = np.asarray(t_s, dtype=np.float64)
        mask = np.asarray(still, dtype=bool)
        if not len(samples) == len(times) == len(mask) == len(np.asarray(gravity)):
            raise CalibrationError("the gyroscope, accelerometer and time columns differ in length")
        moves = tumble_moves(gravity, times, mask)
        clipped = np.cumsum(np.concatenate([[0], clipped_samples(samples, counts_per_dps)]))
        return cls(
            samples, times, moves.without(clipped[moves.end + 1] > clipped[moves.begin]), mask
        )


@dataclass(frozen=True, eq=False)
class _Problem:
    """The turns of some moves, as a least-squares problem in the gain `counts_per_dps * A`."""

    moves: Moves
    intervals: _Intervals
    bias: NDArray[np.float64]
    counts_per_dps: float

    @classmethod
    def of(
        cls, tumble: "TumbleRates", moves: Moves, bias: NDArray[np.float64], counts_per_dps: float
    ) -> "_Problem":
        return cls(moves, _Intervals.of(tumble.rates, tumble.t_s, moves), bias, counts_per_dps)

    def residuals(self, p: NDArray[np.float64]) -> NDArray[np.float64]:
        """Where each turn leaves gravity, less where the next hold reads it (3k,)."""
        A = _matrix(p, self.counts_per_dps)
        return (self.intervals.carried(A, self.bias, self.moves.before) - self.moves.after).ravel()

    def solve(self, start: NDArray[np.float64], loss: str = "linear", f_scale: float = 1.0) -> Any:
        return scipy.optimize.least_squares(self.residuals, start, loss=loss, f_scale=f_scale)


def _trimmed_mean(values: NDArray[np.float64], share: float) -> NDArray[np.float64]:
    """Each column's mean without its `share` lowest and highest values: scipy.stats's
    trim_mean, whose import alone takes a third of a second of a session's replay."""
    ordered = np.sort(values, axis=0)
    cut = int(share * len(ordered))
    return np.asarray(ordered[cut : len(ordered) - cut].mean(axis=0), dtype=np.float64)


def _spread(moves: Moves, most: int) -> Moves:
    """At most `most` of `moves`, evenly spread through the recording."""
    if len(moves) <= most:
        return moves
    return moves.subset(np.unique(np.linspace(0, len(moves) - 1, most).round().astype(np.intp)))


def _errors_deg(residuals: NDArray[np.float64]) -> NDArray[np.float64]:
    """The angles (k,) between unit vectors whose differences are `residuals` (3k,)."""
    chord = np.linalg.norm(residuals.reshape(-1, 3), axis=1)
    return np.degrees(2 * np.arcsin(np.clip(chord / 2, 0, 1)))


def _nominal(parameters: int) -> NDArray[np.float64]:
    return np.ones(parameters) if parameters == 3 else np.eye(3).ravel()


def _matrix(p: NDArray[np.float64], counts_per_dps: float) -> NDArray[np.float64]:
    gain = np.diag(p) if len(p) == 3 else p.reshape(3, 3)
    return gain / counts_per_dps


def misalignment_deg(A: NDArray[np.float64]) -> dict[str, float]:
    """How far each of the gyroscope's axes points from the corrected x, y, z it is mapped to:
    the angle of each column of A's inverse (what a turn about one corrected axis reads on the
    three raw ones) from its own axis."""
    sensing = np.linalg.inv(A)
    return {
        axis: float(np.degrees(np.arccos(np.clip(abs(col[i]) / np.linalg.norm(col), -1, 1))))
        for i, (axis, col) in enumerate(zip(AXES, sensing.T, strict=True))
    }


def rate_error_pct(A: NDArray[np.float64], reference: NDArray[np.float64]) -> float:
    """How far rates corrected by A land from those `reference` (the true correction) gives,
    % RMS over the directions of a turn: |(A inv(reference) - I) u| over unit u, whose mean
    square is the Frobenius norm's over 3."""
    return float(100 * np.linalg.norm(A @ np.linalg.inv(reference) - np.eye(3)) / np.sqrt(3))


def against_truth(
    A: NDArray[np.float64],
    accel_A: NDArray[np.float64],
    true_A: NDArray[np.float64],
    true_accel_A: NDArray[np.float64],
    counts_per_dps: float,
) -> dict[str, float]:
    """How close a simulated gyroscope's fit lands: its rate error left, in the axes of the
    accelerometer fit `accel_A` it corrects into (a small turn from the truth's, which an
    ellipsoid cannot see), beside the nominal scale's."""
    turn, _ = scipy.linalg.polar(accel_A @ np.linalg.inv(true_accel_A))
    return {
        "rate_error_left_pct": rate_error_pct(A, turn @ true_A),
        "nominal_rate_error_pct": rate_error_pct(np.eye(3) / counts_per_dps, true_A),
    }


def fit_gyro_tumble(
    tumble: TumbleRates,
    counts_per_dps: float,
    validation: TumbleRates | None = None,
    holdout: float = 0.3,
    seed: int = 0,
    raw_unit: str = "counts",
) -> Calibration:
    """The gyroscope's `corrected = A @ raw + b` (dps, in the accelerometer's corrected axes)
    from the turns between a tumble's holds.

    Parameters
    ----------
    tumble : the training recording's rates, times and moves
    counts_per_dps : the nominal sensitivity, A's start
    validation : a separately recorded tumble; else `holdout` of the moves, in blocks of
        consecutive ones, validate
    """
    moves = tumble.moves
    if not tumble.still.any():
        raise DegenerateDataError("the tumble has no still holds to read the gyroscope's bias in")
    # the bias of the holds, read as the turns were: trimmed, for a hold's edges that turned (a
    # median would round it to whole counts)
    bias = _trimmed_mean(tumble.rates[tumble.still], BIAS_TRIM)
    if validation is None:
        split = split_samples(
            len(moves), holdout if len(moves) >= 2 * MIN_MOVES else 0.0, "time", seed
        )
        train, held = moves.subset(split.train), moves.subset(split.validation)
        held_rates = tumble
        split_info = {**split.to_dict(), "of": "moves"}
    else:
        train, held, held_rates = moves, validation.moves, validation
        split_info = {
            "mode": "separate",
            "of": "moves",
            "train": len(moves),
            "validation": len(held),
        }
    if len(train) < MIN_MOVES:
        raise DegenerateDataError(
            f"the tumble holds {len(train)} turn(s) between still holds to train on, and the "
            f"gyroscope's fit needs {MIN_MOVES}: hold the sensor still for half a second in each "
            f"of at least {FULL_MODEL_MOVES + 1} orientations, turning it between them"
        )
    notes: list[str] = []
    parameters = 9 if len(train) >= FULL_MODEL_MOVES else 3
    if parameters == 3:
        notes.append(
            f"{len(train)} turns between holds train the fit, under the {FULL_MODEL_MOVES} that "
            "fix the axes' misalignment: the three scales alone are fitted"
        )
    fitted = _spread(train, MAX_FIT_MOVES)
    problem = _Problem.of(tumble, fitted, bias, counts_per_dps)
    plain = problem.solve(_nominal(parameters))
    if parameters == 9:
        singular = np.linalg.svd(plain.jac, compute_uv=False)
        if singular[-1] < MIN_CONDITION * singular[0]:
            notes.append(
                "the turns between holds went about too few axes to tell the gyroscope's axes "
                "apart: the three scales alone are fitted (turn it about every axis in turn)"
            )
            parameters = 3
            plain = problem.solve(_nominal(parameters))
    singular = np.linalg.svd(plain.jac, compute_uv=False)
    if singular[-1] < MIN_CONDITION * singular[0]:
        raise DegenerateDataError(
            "the turns between holds do not turn gravity about all three of the gyroscope's "
            "axes, so its scales cannot be told apart: tumble it through every orientation, "
            "holding it still between turns"
        )
    scale = ROBUST_SCALE * max(float(np.median(_errors_deg(plain.fun))), 1e-6)
    fit = problem.solve(plain.x, "soft_l1", np.radians(scale))
    errors = _errors_deg(fit.fun)
    limit = max(OUTLIER_MIN_DEG, OUTLIER_FACTOR * float(np.median(errors)))
    outlying = errors > limit
    if outlying.any() and (~outlying).sum() >= MIN_MOVES:
        problem = _Problem.of(
            tumble, fitted.subset(np.flatnonzero(~outlying)), bias, counts_per_dps
        )
        fit = problem.solve(fit.x, "soft_l1", np.radians(scale))
    A = _matrix(fit.x, counts_per_dps)
    nominal = np.eye(3) / counts_per_dps
    left_out: dict[str, int] = {}

    def measured(name: str, on: Moves, rates: TumbleRates) -> dict[str, Any]:
        if not len(on):
            return {}
        intervals = _Intervals.of(rates.rates, rates.t_s, on)
        errors = intervals.errors_deg(A, bias, on)
        kept = np.flatnonzero(errors <= limit)
        left_out[name] = len(errors) - len(kept)
        before = intervals.errors_deg(nominal, bias, on)
        return _metrics(errors[kept], before[kept], on.subset(kept))

    # every move's numbers, past the limit left out and counted, though a long tumble's fit
    # took MAX_FIT_MOVES of them
    metrics = {
        "train": measured("train", train, tumble),
        "validation": measured("validation", held, held_rates),
    }
    dof = max(1, fit.fun.size - parameters)
    sigma2 = float(np.sum(fit.fun**2)) / dof
    try:
        covariance = np.linalg.inv(fit.jac.T @ fit.jac) * sigma2
        std = np.sqrt(np.clip(np.diag(covariance), 0, None))
    except np.linalg.LinAlgError:
        std = np.full(parameters, np.nan)
    gain = A * counts_per_dps
    return Calibration(
        sensor="gyro",
        A=A,
        b=-A @ bias,
        raw_unit=raw_unit,
        unit="dps",
        reference_magnitude=None,
        algorithm=Algorithm(
            "gyro-tumble",
            {
                "counts_per_dps": counts_per_dps,
                "model": "full" if parameters == 9 else "diagonal",
                "loss": "soft_l1",
                "min_hold_s": MIN_HOLD_S,
            },
        ),
        metrics={
            **metrics,
            "fit": {
                "iterations": int(fit.nfev),
                "condition": float(singular[0] / singular[-1]),
                "moves_fitted": len(problem.moves),
                "outlier_limit_deg": limit,
            },
        },
        split=split_info,
        warnings=tuple(notes)
        + _rate_warnings(tumble, counts_per_dps)
        + _left_out(moves)
        + _outlying(left_out, limit)
        + _slipped(metrics["validation"] or metrics["train"]),
        details={
            "frame": "the accelerometer's corrected axes",
            "bias_counts": bias.tolist(),
            "scale": np.diag(gain).tolist(),
            "scale_error_pct": (100 * (np.diag(np.linalg.inv(gain)) - 1)).tolist(),
            "misalignment_deg": misalignment_deg(A),
            "gain_std_error": (np.diag(std) if parameters == 3 else std.reshape(3, 3)).tolist(),
        },
    )


def _rate_warnings(tumble: TumbleRates, counts_per_dps: float) -> tuple[str, ...]:
    steps = np.diff(tumble.t_s)
    if not len(steps):
        return ()
    fastest = np.linalg.norm(tumble.rates[1:], axis=1) / counts_per_dps * steps
    if fastest.max() <= MAX_STEP_DEG:
        return ()
    return (
        f"the sensor turned up to {fastest.max():.0f} deg between two samples: the integrated "
        "turns miss how their axis moved within an interval; turn it more slowly, or sample "
        "faster",
    )


def _slipped(numbers: dict[str, Any]) -> tuple[str, ...]:
    """Why calibrated turns that still leave gravity far off mean the rates' times are off."""
    if not numbers:
        return ()
    left, nominal = numbers["gravity_error_deg_rms"], numbers["nominal_error_deg_rms"]
    if left <= SLIPPED_DEG or left <= SLIPPED_SHARE * nominal:
        return ()
    return (
        f"the calibrated turns still leave gravity {left:.2f} deg off, {left / nominal:.0%} of "
        f"the uncalibrated {nominal:.2f}: the rates' times are off, or the sensor moved within "
        "its holds; a chip read at its own rate (a BNO055 at 100 samples/s) slips a sample now "
        "and then, so capture the tumble at --rate 200, and a sketch's lines with no time of "
        "their own are timed as they arrive, so have it print one (t_ms, its millis())",
    )


def _outlying(left_out: dict[str, int], limit: float) -> tuple[str, ...]:
    if not any(left_out.values()):
        return ()
    counted = " and ".join(f"{n} {name}" for name, n in left_out.items() if n)
    return (
        f"{counted} turn(s) between holds left gravity over {limit:.1f} deg from where the next "
        "hold read it, far past the rest: a knock within a hold, or a gap in the recording its "
        "times do not show (a resumed capture); they are left out of the fit and its numbers",
    )


def _left_out(moves: Moves) -> tuple[str, ...]:
    said: tuple[str, ...] = ()
    if moves.gaps:
        said += (
            f"{moves.gaps} turn(s) between holds lost samples on the way and were left out: the "
            "link dropped readings",
        )
    if moves.long:
        said += (
            f"{moves.long} turn(s) between holds took over {MAX_MOVE_S:g} s and were left out: "
            "over so long the bias's error adds up; hold the sensor still between shorter turns",
        )
    if moves.clipped:
        said += (
            f"{moves.clipped} turn(s) between holds were faster than the gyroscope's range (it "
            "read its largest value again and again) and were left out: turn it more slowly",
        )
    return said
