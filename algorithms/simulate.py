"""Simulated recordings with known ground truth.

The tumble follows the course's CreateTumbleData: random attitudes R; true accelerometer `R g`,
g = [0, 0, 1] g; true magnetometer `R H`, H = [22.770, 5.329, 41.5102] uT; one distortion
`D = I + 0.2 diag(u - 0.5) + 0.2/5 (U - 0.5)` and one bias `B = u' - 0.5` shared by both sensors and
scaled by each field's norm; Gaussian noise of 5% of the field's norm per axis; then
`counts = floor(counts_per_unit * value)`.

References
----------
.. [1] UCSC ECE 167 Lab 3, CreateTumbleData.m.
"""

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy
from numpy.typing import ArrayLike, NDArray

from tumblecal.algorithms.ellipsoid import (
    fibonacci_sphere,
    pack,
    parameter_std_errors,
    symmetric_form,
)
from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.result import jsonable

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation

GRAVITY_G = np.array([0.0, 0.0, 1.0])
COURSE_FIELD_UT = np.array([22.770, 5.329, 41.5102])
COURSE_COUNTS_PER_G = 0.5 * (2**15 - 1)
COURSE_COUNTS_PER_UT = 1 / 0.15
BNO055_COUNTS = {"accel": 1000.0, "mag": 16.0, "gyro": 16.0}  # per g, per uT, per dps
SCENARIOS = ("full", "partial", "outliers", "motion")


def device_counts(device: Mapping[str, Any]) -> dict[str, float]:
    """What one g, uT and dps read as in a device's rows: the BNO055's, but for those the
    device states (a sketch's m/s^2 and uT, a `--units`)."""
    return {**BNO055_COUNTS, **device.get("counts_per_unit", {})}


@dataclass(frozen=True, eq=False)
class SensorTruth:
    """How a simulated sensor distorts its field, and the exact correction `A @ raw + b`."""

    sensor: str
    D: NDArray[np.float64]
    B: NDArray[np.float64]
    reference_magnitude: float
    unit: str
    counts_per_unit: float

    @property
    def A(self) -> NDArray[np.float64]:
        return np.asarray(np.linalg.inv(self.D) / self.counts_per_unit, dtype=np.float64)

    @property
    def b(self) -> NDArray[np.float64]:
        # floor() lowers counts by half a count on average; the truth undoes that too
        half_count = 0.5 / self.counts_per_unit
        return np.linalg.inv(self.D) @ (half_count - self.B * self.reference_magnitude)

    def changed(
        self, raw: NDArray[np.float64], factor: float = 1.0, shift: ArrayLike = (0.0, 0.0, 0.0)
    ) -> NDArray[np.float64]:
        """What raw counts (n, 3) read once the sensor's surroundings change: a field `factor`
        times as strong (iron moved near it) and an offset moved by `shift` (3,) in the sensor's
        unit (a motor switched on beside it). The drift check's ground truth."""
        centre = -np.linalg.solve(self.A, self.b)
        moved = np.linalg.solve(self.A, np.asarray(shift, dtype=np.float64))
        return centre + factor * (np.asarray(raw, dtype=np.float64) - centre) + moved

    def cramer_rao(
        self, raw: NDArray[np.float64], noise_fraction: float
    ) -> dict[str, list[float]] | None:
        """The approximate Cramer-Rao bound of a fit of raw counts (n, 3) of this sensor: the
        smallest standard errors an unbiased fit can reach on them, of the symmetric unit-sphere
        map (the form `ellipsoid.parameter_std_errors` gives, in raw units).

        Each sample's radial noise under the true map: the per-axis noise, `noise_fraction` of
        the field and added before D acts, so `inv(D) n` once corrected, and floor()'s rounding,
        a variance of 1/12 count^2 per axis.
        """
        F = self.reference_magnitude
        A, b = self.A / F, self.b / F
        corrected = np.asarray(raw, dtype=np.float64) @ A.T + b
        u = corrected / np.linalg.norm(corrected, axis=1, keepdims=True)
        noise = noise_fraction**2 * np.sum((u @ np.linalg.inv(self.D)) ** 2, axis=1)
        rounding = np.sum((u @ A) ** 2, axis=1) / 12
        return parameter_std_errors(raw, A, b, "ellipsoid", np.sqrt(noise + rounding))

    def errors_in_bounds(
        self,
        A: NDArray[np.float64],
        b: NDArray[np.float64],
        train: NDArray[np.float64],
        noise_fraction: float,
    ) -> NDArray[np.float64] | None:
        """The errors of a correction's 9 parameters (`ellipsoid.pack` of its symmetric
        unit-sphere map) against the truth, each in units of its Cramer-Rao bound on the raw
        samples (n, 3) it was fitted to: their RMS is about 1 for a fit as good as any unbiased
        one can be, and grows with its bias. None where the samples fix no bound."""
        bound = self.cramer_rao(train, noise_fraction)
        if bound is None:
            return None
        F = self.reference_magnitude
        fitted, true = symmetric_form(A / F, b / F), symmetric_form(self.A / F, self.b / F)
        return (pack(fitted.A, fitted.b, "ellipsoid") - pack(true.A, true.b, "ellipsoid")) / pack(
            np.array(bound["A"]), np.array(bound["b"]), "ellipsoid"
        )

    def held_against(
        self,
        A: NDArray[np.float64],
        b: NDArray[np.float64],
        train: NDArray[np.float64],
        noise_fraction: float,
    ) -> dict[str, float | None]:
        """How close a correction `A @ raw + b` fitted to raw samples `train` (n, 3) lands:
        `distortion_left_pct` and `error_in_bounds_rms` (see `errors_in_bounds`)."""
        errors = self.errors_in_bounds(A, b, train, noise_fraction)
        return {
            "distortion_left_pct": 100 * distortion_left(self, A, b),
            "error_in_bounds_rms": None if errors is None else float(np.sqrt(np.mean(errors**2))),
        }

    def ideal_counts(self, field: NDArray[np.float64]) -> NDArray[np.float64]:
        """Noise-free raw values (n, 3) of true field vectors (n, 3), floor's mean included."""
        value = field @ self.D.T + self.B * self.reference_magnitude
        return self.counts_per_unit * value - 0.5

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "SensorTruth":
        """A sensor's truth as `to_dict` writes it (in a simulator's F.truth.json); anything
        else raises CalibrationError saying what is missing."""
        try:
            truth = cls(
                sensor=str(data["sensor"]),
                D=np.array(data["D"], dtype=np.float64),
                B=np.array(data["B"], dtype=np.float64),
                reference_magnitude=float(data["reference_magnitude"]),
                unit=str(data["unit"]),
                counts_per_unit=float(data["counts_per_unit"]),
            )
        except KeyError as missing:
            raise CalibrationError(f"the truth has no {missing}") from None
        except (TypeError, ValueError) as error:
            raise CalibrationError(
                f"the truth is not numbers where it needs them ({error})"
            ) from None
        numbers = np.concatenate([truth.D.ravel(), truth.B.ravel()])
        if truth.D.shape != (3, 3) or truth.B.shape != (3,) or not np.isfinite(numbers).all():
            raise CalibrationError("the truth's D is not a 3x3 matrix or its B not a 3-vector")
        if not truth.reference_magnitude > 0 or not truth.counts_per_unit > 0:
            raise CalibrationError(
                "the truth's reference_magnitude and counts_per_unit must be > 0"
            )
        return truth

    def to_dict(self) -> dict[str, Any]:
        return jsonable(
            {
                "sensor": self.sensor,
                "model": "corrected = A @ raw + b",
                "A": self.A,
                "b": self.b,
                "D": self.D,
                "B": self.B,
                "unit": self.unit,
                "reference_magnitude": self.reference_magnitude,
                "counts_per_unit": self.counts_per_unit,
            }
        )


@dataclass(frozen=True, eq=False)
class Tumble:
    """A simulated tumble: timestamps, raw counts of both sensors, and what is true."""

    t_s: NDArray[np.float64]
    accel: NDArray[np.float64]
    mag: NDArray[np.float64]
    accel_field: NDArray[np.float64]  # true specific force, g, motion included
    mag_field: NDArray[np.float64]  # true field, uT, disturbances included
    still: NDArray[np.bool_]
    clean: NDArray[np.bool_]  # not disturbed by a simulated outlier
    accel_truth: SensorTruth
    mag_truth: SensorTruth
    scenario: str
    seed: int
    noise_fraction: float

    def sensor(self, name: str) -> tuple[NDArray[np.float64], SensorTruth]:
        """Raw counts (n, 3) and truth of "accel" or "mag"."""
        if name == "accel":
            return self.accel, self.accel_truth
        return self.mag, self.mag_truth

    def truth_dict(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario,
            "seed": self.seed,
            "samples": len(self.t_s),
            "noise_fraction": self.noise_fraction,
            "field_ut": COURSE_FIELD_UT.tolist(),
            "sensors": {"accel": self.accel_truth.to_dict(), "mag": self.mag_truth.to_dict()},
            "still_samples": int(self.still.sum()),
            "clean_samples": int(self.clean.sum()),
        }


NOISE_FRACTION = 0.05


def course_distortion(rng: np.random.Generator) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The course's D and B ([1])."""
    u = rng.random(3)
    U = rng.random((3, 3))
    D = np.eye(3) + 0.2 * np.diag(u - 0.5) + 0.2 / 5 * (U - 0.5)
    B = rng.random(3) - 0.5
    return D, B


# ALGORITHMS.md's "one side of the sphere rarely visited": gravity below z = 0 (body frame), the
# sensor's upside-down half, reached by one attitude in a hundred
PARTIAL_CAP_Z = 0.0
PARTIAL_VISITS = 0.01  # the share of attitudes that still reach the cap


def _partial_attitudes(n: int, rng: np.random.Generator) -> "Rotation":
    """Attitudes that rarely turn the sensor upside down: gravity seldom points into the cap
    z < PARTIAL_CAP_Z, as in a hand-held tumble whose user never quite turns it over."""
    kept: list[Rotation] = []
    count = 0
    while count < n:
        candidates = scipy.spatial.transform.Rotation.random(2 * n, random_state=rng)
        down = candidates.apply(GRAVITY_G)[:, 2] < PARTIAL_CAP_Z
        keep = ~down | (rng.random(2 * n) < PARTIAL_VISITS)
        chosen = candidates[keep][: n - count]
        kept.append(chosen)
        count += len(chosen)
    return scipy.spatial.transform.Rotation.concatenate(kept)


def _motion_path(
    n: int, rate_hz: float, rng: np.random.Generator, hold_s: float = 0.5, move_s: float = 0.5
) -> tuple["Rotation", NDArray[np.float64], NDArray[np.bool_]]:
    """Holds at random attitudes joined by quick turns with linear acceleration (g)."""
    hold, move = round(hold_s * rate_hz), round(move_s * rate_hz)
    poses = scipy.spatial.transform.Rotation.random(n // (hold + move) + 2, random_state=rng)
    rotations: list[Rotation] = []
    linear = np.zeros((0, 3))
    still: list[NDArray[np.bool_]] = []
    for k in range(len(poses) - 1):
        rotations.append(poses[[k] * hold])
        linear = np.vstack([linear, np.zeros((hold, 3))])
        still.append(np.ones(hold, dtype=bool))
        s = np.linspace(0, 1, move + 2)[1:-1]
        ease = 3 * s**2 - 2 * s**3
        rotations.append(scipy.spatial.transform.Slerp([0, 1], poses[[k, k + 1]])(ease))
        direction = rng.normal(size=3)
        bump = (
            rng.uniform(0.2, 0.6)
            * np.sin(np.pi * s)[:, None]
            * direction
            / np.linalg.norm(direction)
        )
        linear = np.vstack([linear, bump])
        still.append(np.zeros(move, dtype=bool))
    return (
        scipy.spatial.transform.Rotation.concatenate(rotations)[:n],
        linear[:n],
        np.concatenate(still)[:n],
    )


def _random_unit(n: int, rng: np.random.Generator) -> NDArray[np.float64]:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def simulate_tumble(
    samples: int,
    seed: int,
    scenario: str = "full",
    rate_hz: float = 100.0,
    counts_per_g: float = COURSE_COUNTS_PER_G,
    counts_per_ut: float = COURSE_COUNTS_PER_UT,
    outlier_share: float = 0.1,
    noise_fraction: float = NOISE_FRACTION,
) -> Tumble:
    """A tumble of `samples` samples at `rate_hz` ([1]); same seed, same data.

    Scenarios: "full" (the course's), "partial" (one half of the sphere rarely visited),
    "outliers" (`outlier_share` of samples disturbed by 0.3..1 field norms: magnetic
    disturbances, shocks), "motion" (holds joined by quick turns with linear acceleration).
    `noise_fraction` is the per-axis noise as a share of the field's norm (the course's 5%).
    """
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}: use one of {', '.join(SCENARIOS)}")
    rng = np.random.default_rng(seed)
    D, B = course_distortion(rng)
    still = np.ones(samples, dtype=bool)
    linear = np.zeros((samples, 3))
    if scenario == "partial":
        attitudes = _partial_attitudes(samples, rng)
    elif scenario == "motion":
        attitudes, linear, still = _motion_path(samples, rate_hz, rng)
    else:
        attitudes = scipy.spatial.transform.Rotation.random(samples, random_state=rng)
    accel_field = attitudes.apply(GRAVITY_G) + linear
    mag_field = attitudes.apply(COURSE_FIELD_UT)
    # noise is drawn before the disturbances, so "outliers" and "full" of one seed share both
    accel_noise, mag_noise = rng.normal(size=(2, samples, 3)) * noise_fraction
    clean = np.ones(samples, dtype=bool)
    if scenario == "outliers":
        clean = rng.random(samples) >= outlier_share
        hit = ~clean
        size = rng.uniform(0.3, 1.0, size=(int(hit.sum()), 1))
        accel_field[hit] += size * _random_unit(int(hit.sum()), rng)
        mag_field[hit] += size * np.linalg.norm(COURSE_FIELD_UT) * _random_unit(int(hit.sum()), rng)
    accel_truth = SensorTruth("accel", D, B, 1.0, "g", counts_per_g)
    mag_truth = SensorTruth(
        "mag", D, B, float(np.linalg.norm(COURSE_FIELD_UT)), "uT", counts_per_ut
    )

    def measure(
        truth: SensorTruth, field: NDArray[np.float64], noise: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        F = truth.reference_magnitude
        return np.floor(truth.counts_per_unit * (field @ truth.D.T + truth.B * F + F * noise))

    return Tumble(
        t_s=np.arange(samples) / rate_hz,
        accel=measure(accel_truth, accel_field, accel_noise),
        mag=measure(mag_truth, mag_field, mag_noise),
        accel_field=accel_field,
        mag_field=mag_field,
        still=still,
        clean=clean,
        accel_truth=accel_truth,
        mag_truth=mag_truth,
        scenario=scenario,
        seed=seed,
        noise_fraction=noise_fraction,
    )


def distortion_left(
    truth: SensorTruth, A: NDArray[np.float64], b: NDArray[np.float64], directions: int = 2000
) -> float:
    """RMS of `|A m + b| / F - 1` over noise-free raw values m of evenly spread field vectors."""
    field = truth.reference_magnitude * fibonacci_sphere(directions)
    corrected = truth.ideal_counts(field) @ A.T + b
    return float(
        np.sqrt(np.mean((np.linalg.norm(corrected, axis=1) / truth.reference_magnitude - 1) ** 2))
    )


@dataclass(frozen=True, eq=False)
class GyroTruth:
    """A simulated gyroscope: `counts = counts_per_dps * (M @ rate + bias_dps) + noise`, M the
    scale on its diagonal and the `cross` axis sensitivity (its axes' misalignment) off it."""

    scale: NDArray[np.float64]
    bias_dps: NDArray[np.float64]
    counts_per_dps: float
    noise_dps: float  # white rate noise per sample
    bias_walk_dps_per_sqrt_s: float
    cross: NDArray[np.float64] | None = None  # (3, 3), its diagonal 0

    @property
    def M(self) -> NDArray[np.float64]:
        return np.diag(self.scale) + (0 if self.cross is None else self.cross)

    @property
    def A(self) -> NDArray[np.float64]:
        return np.linalg.inv(self.M) / self.counts_per_dps

    @property
    def b(self) -> NDArray[np.float64]:
        return -self.A @ (self.counts_per_dps * self.bias_dps)

    def bias_instability_deg_per_h(self, rate_hz: float) -> float:
        """The lowest of its Allan deviation over 0.664 (IEEE 952's reading), sampled at
        `rate_hz`: white noise, rounded to counts, and the random-walk bias give
        sigma^2 = N^2 / tau + K^2 tau / 3, lowest at tau = sqrt(3) N / K."""
        rounding = 1 / (12 * self.counts_per_dps**2)  # a uniform count's variance, in dps^2
        white = np.sqrt(self.noise_dps**2 + rounding) / np.sqrt(rate_hz)  # N, dps sqrt(s)
        walk = self.bias_walk_dps_per_sqrt_s  # K
        lowest = np.sqrt(2 * white * walk / np.sqrt(3))  # sigma at that tau
        return float(lowest / 0.664 * 3600)

    def to_dict(self) -> dict[str, Any]:
        return jsonable(
            {
                "sensor": "gyro",
                "model": "corrected = A @ raw + b",
                "A": self.A,
                "b": self.b,
                "scale": self.scale,
                "bias_dps": self.bias_dps,
                "counts_per_dps": self.counts_per_dps,
                "noise_dps": self.noise_dps,
                "bias_walk_dps_per_sqrt_s": self.bias_walk_dps_per_sqrt_s,
                **({} if self.cross is None else {"cross": self.cross}),
                "unit": "dps",
            }
        )


def simulated_gyro(
    rng: np.random.Generator, counts_per_dps: float = BNO055_COUNTS["gyro"]
) -> GyroTruth:
    """A gyroscope with a few percent of scale error and a fraction of a dps of bias."""
    return GyroTruth(
        scale=1 + 0.04 * (rng.random(3) - 0.5),
        bias_dps=rng.uniform(-1, 1, 3),
        counts_per_dps=counts_per_dps,
        noise_dps=0.1,
        bias_walk_dps_per_sqrt_s=0.002,
    )


def gyro_counts(
    truth: GyroTruth, rate_dps: NDArray[np.float64], rate_hz: float, rng: np.random.Generator
) -> NDArray[np.float64]:
    """Rounded counts (n, 3) of true rates (n, 3) with white noise and a random-walk bias."""
    walk = np.cumsum(rng.normal(size=rate_dps.shape), axis=0)
    walk *= truth.bias_walk_dps_per_sqrt_s / np.sqrt(rate_hz)
    sensed = rate_dps * truth.scale if truth.cross is None else rate_dps @ truth.M.T
    measured = sensed + truth.bias_dps + walk
    measured += truth.noise_dps * rng.normal(size=rate_dps.shape)
    return np.round(truth.counts_per_dps * measured)


def turn_rates(
    axis: int, angle_deg: float, duration_s: float, rest_s: float, rate_hz: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A rest, a smooth turn by `angle_deg` about `axis`, a rest: t_s (n,), rate (n, 3) dps."""
    n_rest, n_turn = round(rest_s * rate_hz), round(duration_s * rate_hz)
    t_s = np.arange(2 * n_rest + n_turn) / rate_hz
    rate = np.zeros((len(t_s), 3))
    s = (np.arange(n_turn) + 0.5) / n_turn
    rate[n_rest : n_rest + n_turn, axis] = angle_deg / duration_s * 2 * np.sin(np.pi * s) ** 2
    return t_s, rate


def misaligned_gyro(rng: np.random.Generator, misalignment_deg: float = 1.0) -> GyroTruth:
    """`simulated_gyro` whose axes also lean towards one another, each by `misalignment_deg`
    (RMS) towards each other axis: each axis senses that share of the others' rates."""
    cross = np.radians(misalignment_deg) * rng.normal(size=(3, 3))
    np.fill_diagonal(cross, 0.0)
    return replace(simulated_gyro(rng), cross=cross)


@dataclass(frozen=True, eq=False)
class ImuTumble:
    """A simulated tumble of the accelerometer and gyroscope held still between turns:
    rows (n, 7) of t_s, ax, ay, az (counts), gx, gy, gz (counts), and their truths."""

    data: NDArray[np.float64]
    accel: SensorTruth
    gyro: GyroTruth
    columns: tuple[str, ...] = ("t_s", "ax", "ay", "az", "gx", "gy", "gz")


def simulate_imu_tumble(
    seed: int,
    seconds: float = 60.0,
    rate_hz: float = 100.0,
    hold_s: float = 0.5,
    move_s: float = 0.5,
    misalignment_deg: float = 1.0,
    noise_fraction: float = 0.01,
    sensor_seed: int | None = None,
) -> ImuTumble:
    """A BNO055 tumbled by hand: holds at random attitudes joined by quick turns, the
    accelerometer distorted as the course's and the gyroscope scaled, misaligned and biased.
    `sensor_seed` draws the sensor apart from the tumble: two tumbles of one sensor."""
    rng = np.random.default_rng(seed)
    sensor = rng if sensor_seed is None else np.random.default_rng(sensor_seed)
    D, B = course_distortion(sensor)
    accel = SensorTruth("accel", D, B, 1.0, "g", BNO055_COUNTS["accel"])
    gyro = misaligned_gyro(sensor, misalignment_deg)
    attitudes, linear, _ = _motion_path(round(seconds * rate_hz), rate_hz, rng, hold_s, move_s)
    field = attitudes.apply(GRAVITY_G) + linear
    noisy = field @ D.T + B + noise_fraction * rng.normal(size=field.shape)
    rates = gyro_counts(gyro, _body_rates_dps(attitudes, rate_hz), rate_hz, rng)
    t_s = np.arange(len(field)) / rate_hz
    data = np.column_stack([t_s, np.floor(accel.counts_per_unit * noisy), rates])
    return ImuTumble(data, accel, gyro)


@dataclass(frozen=True, eq=False)
class StepRecording:
    """One simulated step in the session layout: columns, rows (n, k), rate and options."""

    columns: tuple[str, ...]
    data: NDArray[np.float64]
    rate_hz: float | None
    options: dict[str, Any]


SESSION_DURATIONS_S = {  # a short bench session; `simulate session` can stretch any of them
    "six-position": 6 * 3.0 + 6 * 1.0,
    "minmax": 20.0,
    "gyro-bias": 10.0,
    "gyro-drift": 60.0,
    "gyro-scale": 3 * 4.0,
    "tumble": 40.0,
    "tumble-validation": 16.0,
}
SESSION_NOISE_FRACTION = 0.01  # a BNO055 at rest: about 1% of the field per axis
NINE_AXES = ("t_s", "ax", "ay", "az", "mx", "my", "mz", "gx", "gy", "gz")


def _body_rates_dps(attitudes: "Rotation", rate_hz: float) -> NDArray[np.float64]:
    """Body angular rate (n, 3) of attitudes that map world vectors into the body frame."""
    steps = attitudes[1:] * attitudes[:-1].inv()
    rates = -np.degrees(steps.as_rotvec()) * rate_hz
    return np.vstack([rates, rates[-1:]]) if len(rates) else np.zeros((1, 3))


def _turned(rates_dps: NDArray[np.float64], rate_hz: float) -> "Rotation":
    """The attitudes (n,) of a body turning at `rates_dps` (n, 3) from lying flat: those whose
    `_body_rates_dps` they are."""
    rotation = scipy.spatial.transform.Rotation
    attitudes = [rotation.identity()]
    for step in rotation.from_rotvec(-np.radians(rates_dps[:-1]) / rate_hz):
        attitudes.append(step * attitudes[-1])
    return rotation.concatenate(attitudes)


def simulate_session(
    seed: int,
    durations_s: dict[str, float] | None = None,
    rate_hz: float = 100.0,
    noise_fraction: float = SESSION_NOISE_FRACTION,
    every_axis: bool = False,
) -> tuple[dict[str, StepRecording], dict[str, Any], dict[str, Any]]:
    """Every lab step of one simulated BNO055 (its counts: 1 mg, 1/16 uT, 1/16 dps per count),
    its accelerometer and magnetometer noise `noise_fraction` of the field per axis.

    A step's rows are its own sensor's, as a sketch printing that sensor logs them; with
    `every_axis`, all nine axes, as the chip reads them: a gyroscope's rest lies flat, its
    turns carry gravity and the field round with them. The step's own readings are the same
    either way.

    Returns the steps by name, the ground truth and the device description.
    """
    rng = np.random.default_rng(seed)
    # the other sensors of the gyro steps, drawn apart: the gyro readings do not change
    others = np.random.default_rng([seed, 1])
    durations = {**SESSION_DURATIONS_S, **(durations_s or {})}
    D, B = course_distortion(rng)
    accel = SensorTruth("accel", D, B, 1.0, "g", BNO055_COUNTS["accel"])
    mag = SensorTruth(
        "mag", D, B, float(np.linalg.norm(COURSE_FIELD_UT)), "uT", BNO055_COUNTS["mag"]
    )
    gyro = simulated_gyro(rng)

    def fields(
        attitudes: "Rotation", linear: NDArray[np.float64], draw: np.random.Generator
    ) -> list[NDArray[np.float64]]:
        """The accelerometer's and the magnetometer's counts (n, 3) at these attitudes."""
        columns = []
        for truth, field in (
            (accel, attitudes.apply(GRAVITY_G) + linear),
            (mag, attitudes.apply(COURSE_FIELD_UT)),
        ):
            F = truth.reference_magnitude
            noisy = field @ truth.D.T + truth.B * F
            noisy += noise_fraction * F * draw.normal(size=field.shape)
            columns.append(np.floor(truth.counts_per_unit * noisy))
        return columns

    def sensors(attitudes: "Rotation", linear: NDArray[np.float64]) -> NDArray[np.float64]:
        columns = [np.arange(len(attitudes)) / rate_hz, *fields(attitudes, linear, rng)]
        columns.append(gyro_counts(gyro, _body_rates_dps(attitudes, rate_hz), rate_hz, rng))
        return np.column_stack(columns)

    def with_fields(rates: NDArray[np.float64], attitudes: "Rotation") -> NDArray[np.float64]:
        """t_s, then the accelerometer and magnetometer at these attitudes, then `rates`."""
        t_s = np.arange(len(rates)) / rate_hz
        return np.column_stack([t_s, *fields(attitudes, np.zeros((len(rates), 3)), others), rates])

    def samples(step: str) -> int:
        return max(2, round(durations[step] * rate_hz))

    steps: dict[str, StepRecording] = {}
    angle = np.linspace(0, 2 * np.pi, 150, endpoint=False)
    x0, y0, a, b = rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), *rng.uniform(0.6, 2.2, 2)
    xy = np.column_stack([x0 + a * np.cos(angle), y0 + b * np.sin(angle)])
    xy += 0.02 * rng.normal(size=xy.shape)
    steps["ellipse2d"] = StepRecording(("x", "y"), xy, None, {"radius": 1.0})

    move = round(1.0 * rate_hz)  # a second to turn to the next side, the rest held still
    hold = max(10, round(samples("six-position") / 6 - move))
    sides = [np.eye(3)[i] * sign for i in range(3) for sign in (1, -1)]
    poses = [
        scipy.spatial.transform.Rotation.align_vectors([side], [GRAVITY_G])[0] for side in sides
    ]
    attitude_parts, side_parts = [], []
    for k, pose in enumerate(poses):
        attitude_parts.append(scipy.spatial.transform.Rotation.concatenate([pose] * hold))
        side_parts.append(np.full(hold, k + 1))
        following = poses[(k + 1) % len(poses)]
        s = np.linspace(0, 1, move + 2)[1:-1]
        attitude_parts.append(
            scipy.spatial.transform.Slerp(
                [0, 1], scipy.spatial.transform.Rotation.concatenate([pose, following])
            )(s)
        )
        side_parts.append(np.zeros(move))
    attitudes = scipy.spatial.transform.Rotation.concatenate(attitude_parts)
    data = sensors(attitudes, np.zeros((len(attitudes), 3)))
    kept = len(NINE_AXES) if every_axis else 4
    steps["six-position"] = StepRecording(
        (*NINE_AXES[:kept], "side"),
        np.column_stack([data[:, :kept], np.concatenate(side_parts)]),
        rate_hz,
        {},
    )

    def tumble(step: str, hold_s: float, move_s: float) -> StepRecording:
        attitudes, linear, _ = _motion_path(samples(step), rate_hz, rng, hold_s, move_s)
        return StepRecording(NINE_AXES, sensors(attitudes, linear), rate_hz, {})

    minmax = tumble("minmax", 0.2, 0.8)
    steps["minmax"] = (
        minmax
        if every_axis
        else StepRecording(("t_s", "mx", "my", "mz"), minmax.data[:, [0, 4, 5, 6]], rate_hz, {})
    )
    gyro_columns = NINE_AXES if every_axis else ("t_s", "gx", "gy", "gz")
    for step in ("gyro-bias", "gyro-drift"):
        n = samples(step)
        rates = gyro_counts(gyro, np.zeros((n, 3)), rate_hz, rng)
        rows = (
            with_fields(rates, scipy.spatial.transform.Rotation.identity(n))  # lying flat
            if every_axis
            else np.column_stack([np.arange(n) / rate_hz, rates])
        )
        steps[step] = StepRecording(gyro_columns, rows, rate_hz, {})
    turn_parts, true_rates = [], []
    per_turn_s = durations["gyro-scale"] / 3
    for axis in range(3):
        t_s, rate = turn_rates(axis, 180.0, per_turn_s / 2, per_turn_s / 4, rate_hz)
        counts = gyro_counts(gyro, rate, rate_hz, rng)
        turn_parts.append(np.column_stack([counts, np.full(len(t_s), axis + 1)]))
        true_rates.append(rate)
    turns = np.vstack(turn_parts)
    rows = np.column_stack([np.arange(len(turns)) / rate_hz, turns[:, :3]])
    if every_axis:
        rows = with_fields(turns[:, :3], _turned(np.vstack(true_rates), rate_hz))
    steps["gyro-scale"] = StepRecording(
        (*gyro_columns, "turn"),
        np.column_stack([rows, turns[:, 3]]),
        rate_hz,
        {"known_angle_deg": 180.0},
    )
    # 0.4 s holds joined by 0.4 s turns: 50 orientations in the default 40 s
    steps["tumble"] = tumble("tumble", 0.4, 0.4)
    steps["tumble-validation"] = tumble("tumble-validation", 0.4, 0.4)
    truth = {
        "seed": seed,
        "noise_fraction": noise_fraction,
        "sensors": {"accel": accel.to_dict(), "mag": mag.to_dict(), "gyro": gyro.to_dict()},
        "ellipse2d": {"x0": x0, "y0": y0, "a": a, "b": b, "radius": 1.0},
    }
    device = {
        "driver": "simulator",
        "chip": "BNO055 (simulated)",
        "chip_id": "0xA0",
        "seed": seed,
        "counts_per_unit": dict(BNO055_COUNTS),
        "reference": {"accel": 1.0, "mag": mag.reference_magnitude},
    }
    return steps, jsonable(truth), device
