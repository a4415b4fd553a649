"""The gyroscope's scale and misalignment from the turns between a tumble's holds."""

import numpy as np
import pytest
import scipy

from tumblecal.algorithms.errors import DegenerateDataError
from tumblecal.algorithms.gyro_tumble import (
    FULL_MODEL_MOVES,
    TumbleRates,
    fit_gyro_tumble,
    gravity_errors_deg,
    hold_spans,
    misalignment_deg,
    tumble_moves,
)
from tumblecal.algorithms.replay import replay_session
from tumblecal.algorithms.result import Algorithm, Calibration
from tumblecal.algorithms.session.directory import Session
from tumblecal.algorithms.session.raw import RawTable
from tumblecal.algorithms.simulate import simulate_imu_tumble, simulate_session
from tumblecal.algorithms.steps import StepOptions, fit_step, gyro_scales_check
from tumblecal.algorithms.tumble_rows import find_holds

RATE_HZ = 100.0


def _turns(axes_and_angles: list[tuple[np.ndarray, float]], hold: int = 40, move: int = 50):
    """Exact rates (dps) and gravity (g) of holds joined by turns about fixed axes, each a
    smooth rate profile, from lying flat: what an ideal gyroscope and accelerometer read."""
    rotation = scipy.spatial.transform.Rotation
    attitude = rotation.identity()  # maps world vectors into the sensor
    rates, gravity, still = [], [], []
    for axis, angle in axes_and_angles:
        rates.append(np.zeros((hold, 3)))
        gravity.append(np.tile(attitude.apply([0, 0, 1.0]), (hold, 1)))
        still.append(np.ones(hold, dtype=bool))
        profile = np.sin(np.pi * (np.arange(move) + 0.5) / move) ** 2
        step_deg = angle * profile / profile.sum()  # each interval's angle
        unit = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
        for k in range(move):
            rates.append(unit[None, :] * step_deg[k] * RATE_HZ)
            gravity.append(attitude.apply([0, 0, 1.0])[None, :])
            still.append(np.zeros(1, dtype=bool))
            attitude = rotation.from_rotvec(-np.radians(step_deg[k]) * unit) * attitude
    rates.append(np.zeros((hold, 3)))
    gravity.append(np.tile(attitude.apply([0, 0, 1.0]), (hold, 1)))
    still.append(np.ones(hold, dtype=bool))
    rates_dps = np.vstack(rates)
    # each sample's rate holds over the interval after it; the fit takes an interval at the mean
    # of its two samples, so give samples the rates that average to each interval's
    return (
        _samples_of_intervals(rates_dps),
        np.vstack(gravity),
        np.concatenate(still),
        np.arange(len(rates_dps)) / RATE_HZ,
    )


def _samples_of_intervals(intervals: np.ndarray) -> np.ndarray:
    """Sample rates whose neighbours' means are `intervals` (the last interval unused)."""
    samples = np.zeros_like(intervals)
    for k in range(len(intervals) - 1):
        samples[k + 1] = 2 * intervals[k] - samples[k]
    return samples


def test_hold_spans_are_the_still_runs_long_enough() -> None:
    still = np.array([1, 1, 1, 0, 1, 0, 0, 1, 1, 1, 1], dtype=bool)
    np.testing.assert_array_equal(hold_spans(still, 3), [[0, 3], [7, 11]])
    np.testing.assert_array_equal(hold_spans(still, 1), [[0, 3], [4, 5], [7, 11]])


def test_a_turn_about_x_carries_gravity_from_z_to_y() -> None:
    # turned +90 deg about its x axis, a sensor reads the up it read on z on its y
    rates, gravity, still, t_s = _turns([([1, 0, 0], 90.0)])
    moves = tumble_moves(gravity, t_s, still)
    np.testing.assert_allclose(moves.before, [[0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(moves.after, [[0, 1, 0]], atol=1e-12)
    np.testing.assert_allclose(moves.turned_deg, [90.0])
    errors = gravity_errors_deg(np.eye(3), np.zeros(3), rates, t_s, moves)
    assert errors[0] < 1e-9
    # read backwards, the turn would leave gravity on -y, 180 deg from where it is
    backwards = gravity_errors_deg(-np.eye(3), np.zeros(3), rates, t_s, moves)
    assert backwards[0] == pytest.approx(180.0)


def test_exact_turns_give_back_the_gain_that_distorted_them() -> None:
    rng = np.random.default_rng(3)
    turns = [(rng.normal(size=3), rng.uniform(40, 170)) for _ in range(24)]
    rates_dps, gravity, still, t_s = _turns(turns)
    gain = np.eye(3) + np.array([[0.03, 0.01, -0.02], [0.015, -0.02, 0.01], [-0.01, 0.02, 0.01]])
    bias = np.array([12.0, -7.0, 3.0])
    raw = 16.0 * rates_dps @ np.linalg.inv(gain).T + bias  # raw such that gain @ (raw-b)/16 = w
    tumble = TumbleRates.of(raw, t_s, gravity, still, 16.0)
    calibration = fit_gyro_tumble(tumble, 16.0, holdout=0.0)  # the holds read the bias exactly
    np.testing.assert_allclose(calibration.A, gain / 16.0, atol=1e-7)
    np.testing.assert_allclose(calibration.b, -gain / 16.0 @ bias, atol=1e-5)
    assert calibration.metrics["train"]["gravity_error_deg_rms"] < 1e-4
    assert calibration.metrics["train"]["nominal_error_deg_rms"] > 1.0
    assert calibration.algorithm.options["model"] == "full"


def _fitted(seed: int, **changes):
    """A simulated tumble's gyroscope fitted with the true accelerometer's correction, so the
    axes it corrects into are the true ones."""
    tumble = simulate_imu_tumble(seed, **changes)
    t_s, accel, rates = tumble.data[:, 0], tumble.data[:, 1:4], tumble.data[:, 4:7]
    corrected = accel @ tumble.accel.A.T + tumble.accel.b
    still = find_holds(accel, t_s).still
    rates_of = TumbleRates.of(rates, t_s, corrected, still, 16.0)
    return tumble, fit_gyro_tumble(rates_of, 16.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_simulated_tumble_fixes_scale_and_misalignment(seed: int) -> None:
    tumble, calibration = _fitted(seed)
    truth = tumble.gyro
    # every entry within 0.4% of the gain, where the nominal is off by about 2%
    left = np.abs(calibration.A @ np.linalg.inv(truth.A) - np.eye(3)).max()
    nominal = np.abs(np.eye(3) / 16.0 @ np.linalg.inv(truth.A) - np.eye(3)).max()
    assert left < 0.004 < nominal / 3
    # dps: the bias wanders by about 0.015 dps in a minute
    assert np.allclose(calibration.b, truth.b, atol=0.03)
    validation = calibration.metrics["validation"]
    assert validation["moves"] >= 10
    assert validation["gravity_error_deg_rms"] < validation["nominal_error_deg_rms"] / 4
    found = misalignment_deg(calibration.A)
    true = misalignment_deg(truth.A)
    assert max(abs(found[a] - true[a]) for a in "xyz") < 0.3


def test_turns_about_one_axis_cannot_tell_the_others_apart() -> None:
    rates, gravity, still, t_s = _turns([([1, 0, 0], a) for a in (60, -120, 90, 45, -80) * 3])
    tumble = TumbleRates.of(16.0 * rates, t_s, gravity, still, 16.0)
    with pytest.raises(DegenerateDataError, match="all three of the gyroscope's axes"):
        fit_gyro_tumble(tumble, 16.0, holdout=0.0)


def test_few_turns_fit_the_scales_alone_and_say_so() -> None:
    rng = np.random.default_rng(5)
    turns = [(rng.normal(size=3), rng.uniform(60, 150)) for _ in range(FULL_MODEL_MOVES - 4)]
    rates, gravity, still, t_s = _turns(turns)
    scale = np.array([1.02, 0.97, 1.01])
    tumble = TumbleRates.of(16.0 * rates / scale, t_s, gravity, still, 16.0)
    calibration = fit_gyro_tumble(tumble, 16.0, holdout=0.0)
    assert calibration.algorithm.options["model"] == "diagonal"
    np.testing.assert_allclose(calibration.A, np.diag(scale) / 16.0, rtol=1e-6, atol=1e-12)
    assert any("the three scales alone" in w for w in calibration.warnings)
    rates, gravity, still, t_s = _turns(turns[:3])
    with pytest.raises(DegenerateDataError, match=r"3 turn\(s\) between still holds"):
        fit_gyro_tumble(TumbleRates.of(16.0 * rates, t_s, gravity, still, 16.0), 16.0)


def test_turns_past_the_range_and_turns_that_lost_samples_are_left_out() -> None:
    tumble = simulate_imu_tumble(4)
    t_s, accel, rates = tumble.data[:, 0], tumble.data[:, 1:4], tumble.data[:, 4:7]
    corrected = accel @ tumble.accel.A.T + tumble.accel.b
    still = find_holds(accel, t_s).still
    whole = TumbleRates.of(rates, t_s, corrected, still, 16.0)
    # a range of 400 dps: the fastest turns read their largest value sample after sample
    clipped = TumbleRates.of(np.clip(rates, -6400, 6400), t_s, corrected, still, 16.0)
    assert 0 < clipped.moves.clipped < len(whole.moves)
    assert len(clipped.moves) + clipped.moves.clipped == len(whole.moves)
    calibration = fit_gyro_tumble(clipped, 16.0)
    assert any("faster than the gyroscope's range" in w for w in calibration.warnings)
    left = np.abs(calibration.A @ np.linalg.inv(tumble.gyro.A) - np.eye(3)).max()
    assert left < 0.005
    # a fifth of a second lost from the middle of the third turn
    middle = (whole.moves.begin[2] + whole.moves.end[2]) // 2
    kept = np.r_[0 : middle - 10, middle + 10 : len(t_s)]
    lost = TumbleRates.of(rates[kept], t_s[kept], corrected[kept], still[kept], 16.0)
    assert lost.moves.gaps == 1
    assert len(lost.moves) == len(whole.moves) - 1
    assert any("lost samples" in w for w in fit_gyro_tumble(lost, 16.0).warnings)


def test_the_tumble_step_fits_the_gyroscope_in_the_accelerometers_axes() -> None:
    tumble = simulate_imu_tumble(6)
    table = RawTable(tumble.columns, tumble.data)
    fit = fit_step("tumble", table, StepOptions())
    assert set(fit.calibrations) == {"accel", "gyro"}
    accel, gyro = fit.calibrations["accel"], fit.calibrations["gyro"]
    assert gyro.details["accel"]["A"] == accel.A.tolist()
    # the fitted accelerometer corrects into its own axes, a small turn Q from the true ones:
    # the gyroscope is corrected into them too
    turn = accel.A @ np.linalg.inv(tumble.accel.A)
    u, _, vt = np.linalg.svd(turn)
    expected = u @ vt @ tumble.gyro.A
    assert np.abs(gyro.A @ np.linalg.inv(expected) - np.eye(3)).max() < 0.005
    alone = fit_step("tumble", table, StepOptions(sensors=("gyro",)))
    assert set(alone.calibrations) == {"gyro"}
    np.testing.assert_allclose(alone.calibrations["gyro"].A, gyro.A)
    fields = fit_step("tumble", table, StepOptions(sensors=("accel", "mag")))
    assert set(fields.calibrations) == {"accel"}


def test_a_tumble_without_holds_keeps_its_fields_and_says_why_no_gyroscope() -> None:
    tumble = simulate_imu_tumble(7, hold_s=0.0, move_s=0.5)  # turning throughout
    table = RawTable(tumble.columns, tumble.data)
    fit = fit_step("tumble", table, StepOptions())
    assert set(fit.calibrations) == {"accel"}
    said = fit.cross_checks["gyro"]["warning"]
    assert said.startswith("no gyroscope calibration from the tumble")
    with pytest.raises(DegenerateDataError):
        fit_step("tumble", table, StepOptions(sensors=("gyro",)))
    lacking = RawTable(("t_s", "ax", "ay", "az"), tumble.data[:, :4])
    with pytest.raises(ValueError, match="has no gx, gy, gz"):
        fit_step("tumble", lacking, StepOptions(sensors=("gyro",)))


def test_a_turn_the_gyroscope_never_saw_is_left_out_and_said() -> None:
    # a recording played twice over, as the simulator loops it: between its last hold and its
    # first the attitude jumps, and no rate says so
    tumble = simulate_imu_tumble(8, seconds=30.0)
    again = tumble.data.copy()
    again[:, 0] += tumble.data[-1, 0] + 0.01
    data = np.vstack([tumble.data, again])
    t_s, accel, rates = data[:, 0], data[:, 1:4], data[:, 4:7]
    corrected = accel @ tumble.accel.A.T + tumble.accel.b
    looped = TumbleRates.of(rates, t_s, corrected, find_holds(accel, t_s).still, 16.0)
    calibration = fit_gyro_tumble(looped, 16.0)
    (said,) = [w for w in calibration.warnings if "far past the rest" in w]
    assert said.startswith("1 ")  # the one jump, in training or validation
    assert np.abs(calibration.A @ np.linalg.inv(tumble.gyro.A) - np.eye(3)).max() < 0.005
    for name in ("train", "validation"):
        assert calibration.metrics[name]["gravity_error_deg_max"] < 2.0


def test_a_turn_over_ten_seconds_is_left_out_and_counted() -> None:
    _, gravity, still, t_s = _turns([([1, 0, 0], 90.0), ([0, 1, 0], 60.0)], move=1100)
    moves = tumble_moves(gravity, t_s, still)
    assert (len(moves), moves.long, moves.gaps) == (0, 2, 0)
    _, gravity, still, t_s = _turns([([1, 0, 0], 90.0), ([0, 1, 0], 60.0)])
    quick = tumble_moves(gravity, t_s, still)
    assert (len(quick), quick.long) == (2, 0)


def test_two_measures_of_one_scale_are_held_against_each_other() -> None:
    def gyro(scale: list[float], turned: tuple[str, ...] = ()) -> Calibration:
        details = {"scale": scale, **({"measured_angle_deg": dict.fromkeys(turned, 180.0)})}
        return Calibration("gyro", np.eye(3), np.zeros(3), "counts", "dps", None,
                           Algorithm("test"), details=details)  # fmt: skip

    tumble = gyro([0.99, 1.0, 1.0])
    check = gyro_scales_check(tumble, gyro([1.0, 1.005, 0.9], ("x", "y")))
    assert check["apart_pct"] == pytest.approx({"x": -1.0, "y": -0.4975124})  # z unturned
    assert check["warning"].startswith("the tumble's turns read the gyroscope's x scale -1.0%")
    assert "warning" not in gyro_scales_check(tumble, gyro([0.995, 1.0, 1.0], ("x", "y", "z")))


def _session(folder, steps: tuple[str, ...]) -> Session:
    recordings, _, device = simulate_session(4, {"tumble": 40.0, "gyro-scale": 9.0})
    session = Session.create(folder, "gyro", device)
    for step in steps:
        recording = recordings[step]
        with session.begin_step(
            step, recording.columns, recording.rate_hz, {}, recording.options
        ) as writer:
            writer.append_block(recording.data)
    return session


def test_a_session_takes_the_gyroscope_from_its_tumble_without_known_angle_turns(
    tmp_path,
) -> None:
    _, truth, _ = simulate_session(4)
    alone = replay_session(_session(tmp_path / "a", ("tumble",))).calibration
    assert alone["sensors"]["gyro"]["source"]["step"] == "tumble"
    assert alone["sensors"]["gyro"]["algorithm"]["name"] == "gyro-tumble"
    true_scale = 1 / np.array(truth["sensors"]["gyro"]["scale"])  # A's diagonal over nominal
    found = np.array(alone["sensors"]["gyro"]["details"]["scale"])
    assert np.abs(found / true_scale - 1).max() < 0.003
    assert "gyro_scales" not in alone["cross_checks"]
    both = replay_session(_session(tmp_path / "b", ("gyro-bias", "gyro-scale", "tumble")))
    calibration = both.calibration
    assert calibration["sensors"]["gyro"]["source"]["step"] == "gyro-bias+gyro-scale"
    apart = calibration["cross_checks"]["gyro_scales"]["apart_pct"]
    assert set(apart) == {"x", "y", "z"}
    assert max(map(abs, apart.values())) < 0.5


def test_turns_too_fast_for_the_sample_rate_are_warned_of() -> None:
    rng = np.random.default_rng(9)
    turns = [(rng.normal(size=3), rng.uniform(60, 150)) for _ in range(8)]
    for move, warned in ((8, True), (50, False)):  # 0.08 s turns: over 20 deg a sample
        rates, gravity, still, t_s = _turns(turns, move=move)
        tumble = TumbleRates.of(16.0 * rates, t_s, gravity, still, 16.0)
        said = [w for w in fit_gyro_tumble(tumble, 16.0).warnings if "between two samples" in w]
        assert bool(said) == warned, said


def _read_at(tumble, host_hz: float) -> TumbleRates:
    """The tumble as a host reads a chip producing it at 100 Hz, every 1/host_hz s: each read
    takes the chip's latest sample, timed when the host read it."""
    t_host = np.arange(0, tumble.data[-1, 0], 1 / host_hz)
    rows = tumble.data[np.floor(t_host * 100 + 1e-9).astype(int)]
    accel = rows[:, 1:4]
    corrected = accel @ tumble.accel.A.T + tumble.accel.b
    return TumbleRates.of(rows[:, 4:7], t_host, corrected, find_holds(accel, t_host).still, 16.0)


@pytest.mark.parametrize("seed", [0, 3])
def test_reads_that_slip_against_the_chips_samples_are_said_to(seed: int) -> None:
    tumble = simulate_imu_tumble(seed)
    # read a little slower than the chip, as a polling driver's schedule runs: a sample is
    # skipped about once a second, and a turn then loses its rotation
    slipped = fit_gyro_tumble(_read_at(tumble, 99.1), 16.0)
    (said,) = [w for w in slipped.warnings if "the rates' times are off" in w]
    assert "capture the tumble at --rate 200" in said
    # read twice as often as the chip makes samples, none is skipped
    doubled = fit_gyro_tumble(_read_at(tumble, 200.0), 16.0)
    assert not [w for w in doubled.warnings if "the rates' times are off" in w]
    assert np.abs(doubled.A @ np.linalg.inv(tumble.gyro.A) - np.eye(3)).max() < 0.004
