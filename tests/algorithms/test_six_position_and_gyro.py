import re

import numpy as np
import pytest
from scipy.signal import lfilter

from tumblecal.algorithms.allan import allan_summary
from tumblecal.algorithms.errors import DegenerateDataError, UnitMismatchError
from tumblecal.algorithms.gyro import (
    RateIntegral,
    bias_temperature_slope,
    gyro_bias,
    gyro_drift,
    gyro_scale,
    integrated_angle_deg,
)
from tumblecal.algorithms.result import ALGORITHMS_VERSION, Algorithm, Calibration
from tumblecal.algorithms.session.raw import RawTable
from tumblecal.algorithms.simulate import gyro_counts, simulate_tumble, simulated_gyro, turn_rates
from tumblecal.algorithms.six_position import (
    detect_sides,
    fit_accel_axes,
    fit_accel_six_sides,
    fit_minmax,
    side_names,
)
from tumblecal.algorithms.steps import StepOptions, combine_gyro, fit_step
from tumblecal.algorithms.stillness import static_mask
from tumblecal.algorithms.tables import read_table
from tumblecal.algorithms.thinned import MAX_KEPT


def test_per_axis_fit_is_exact_on_hand_computed_holds() -> None:
    # reading = 1000 counts/g * e + 20: scale 0.001 g/count, bias 0.02 g
    expected = np.array([1000, 1000, -1000, -1000.0])
    axes = [(expected + 20 * (i + 1), expected) for i in range(3)]
    result = fit_accel_axes(axes)
    np.testing.assert_allclose(np.diag(result.A), 0.001)
    np.testing.assert_allclose(result.details["bias_g"], [0.02, 0.04, 0.06])


def test_six_sides_full_matrix_from_detected_holds() -> None:
    rng = np.random.default_rng(0)
    M = np.array([[1000.0, 12, -5], [8, 990, 3], [-4, 6, 1010]])
    offset = np.array([30.0, -20, 10])
    holds = [np.eye(3)[i] * s for i in range(3) for s in (1, -1)]
    samples = []
    for g in holds:  # 1 s still, then 0.5 s of turning to the next side
        samples.append(np.tile(g @ M.T + offset, (100, 1)) + rng.normal(scale=2, size=(100, 3)))
        samples.append(rng.normal(scale=400, size=(50, 3)))
    result = fit_accel_six_sides(np.vstack(samples), rate_hz=100)
    assert len(result.details["sides"]) == 6
    true_A = np.linalg.inv(M)
    np.testing.assert_allclose(result.A, true_A, rtol=0.02, atol=2e-6)
    with pytest.raises(DegenerateDataError, match="missing"):
        fit_accel_six_sides(np.vstack(samples[:8]), rate_hz=100)


def test_one_long_hold_is_not_six_sides() -> None:
    # about their own middle, a rest's noise points every way; the sides must be 2 g apart
    rest = np.array([0.0, 0, 1000]) + np.random.default_rng(1).normal(scale=5, size=(2000, 3))
    assert static_mask(rest, 100.0, 1000.0).mean() > 0.5  # it is still
    held, expected = detect_sides(rest, 100.0)
    assert not held.any()  # but on no side that can be told apart
    assert side_names(expected) == []
    with pytest.raises(DegenerateDataError, match="stayed on one face"):
        fit_accel_six_sides(rest, rate_hz=100)


def test_minmax_is_the_mid_range_and_half_range() -> None:
    raw = np.array([[10, 0, 0], [-30, 5, 1], [0, -15, 9], [0, 0, -11.0], [1, 2, 3], [-1, -2, -3]])
    result = fit_minmax(raw, 1.0, "uT")
    np.testing.assert_allclose(result.details["bias_counts"], [-10, -5, -1])
    np.testing.assert_allclose(np.diag(result.A), [1 / 20, 1 / 10, 1 / 10])


def test_minmax_warns_when_an_axis_missed_an_extreme() -> None:
    tumble = simulate_tumble(3000, seed=0, noise_fraction=0.005)
    F = tumble.mag_truth.reference_magnitude
    assert fit_minmax(tumble.mag, F, "uT").warnings == ()
    direction = tumble.mag_field / np.linalg.norm(tumble.mag_field, axis=1, keepdims=True)
    never_along_x = fit_minmax(tumble.mag[direction[:, 0] < 0.3], F, "uT")
    (warning,) = never_along_x.warnings
    assert "norm RMS" in warning
    assert "along the field and against it" in warning


def test_a_rest_logged_seconds_apart_is_warned_of_for_its_allan_numbers() -> None:
    rng = np.random.default_rng(4)
    truth = simulated_gyro(rng)
    rest = gyro_counts(truth, np.zeros((600, 3)), 100.0, rng)
    at_chip_rate = gyro_drift(rest, np.arange(600) / 100.0, truth.counts_per_dps)
    assert not [w for w in at_chip_rate.warnings if "apart" in w]
    logged = gyro_drift(rest, np.arange(600) * 3.6, truth.counts_per_dps)
    (warning,) = [w for w in logged.warnings if "apart" in w]
    assert "3.6 s apart" in warning


def wandering_rest(seed: int, wander_dps: float, n: int = 18_000) -> np.ndarray:
    """30 min at 10 Hz of a bias (0.3, -0.2, 0.5) dps that wanders as a Gauss-Markov process
    (60 s, `wander_dps`), plus 0.1 dps jitter, in the BNO055's counts."""
    rng = np.random.default_rng(seed)
    keep = np.exp(-1 / (10.0 * 60.0))
    kicks = rng.normal(0, wander_dps * np.sqrt(1 - keep**2), (n, 3))
    kicks[0] = rng.normal(0, wander_dps, 3)
    wander = lfilter([1.0], [1.0, -keep], kicks, axis=0)
    return 16 * (np.array([0.3, -0.2, 0.5]) + wander + rng.normal(0, 0.1, (n, 3)))


def test_a_rests_bias_error_counts_its_slow_wander() -> None:
    within, white_within = 0, 0
    for seed in range(40):
        rates = wandering_rest(seed, 0.05)
        fit = gyro_bias(rates, 16)
        error = np.abs(np.array(fit.details["bias_dps"]) - [0.3, -0.2, 0.5])
        within += np.sum(error < 2 * np.array(fit.metrics["train"]["bias_std_error_dps"]))
        white = rates.std(axis=0, ddof=1) / np.sqrt(len(rates)) / 16
        white_within += np.sum(error < 2 * white)
    assert within / 120 > 0.75  # 95% nominally; stretches of 1.5 time constants share a little
    assert white_within / 120 < 0.3  # std / sqrt(n) would claim ten times the precision
    still = gyro_bias(wandering_rest(0, 0.0), 16)  # jitter alone: the two agree
    ratio = np.array(still.metrics["train"]["bias_std_error_dps"]) / (0.1 / np.sqrt(18_000))
    assert np.all((ratio > 0.5) & (ratio < 1.6)), ratio


def test_the_rates_integral_taken_block_by_block_is_the_whole_rests() -> None:
    """Fed in blocks of every size and thinned for a live picture past MAX_KEPT, the angle at
    each sample kept is the one integrated over every sample at once, bias removed."""
    rng = np.random.default_rng(4)
    t_s = np.cumsum(rng.uniform(0.008, 0.012, 3 * MAX_KEPT))  # a serial port's uneven spacing
    dps = rng.normal([0.4, -0.2, 0.9], 0.1, size=(len(t_s), 3))
    rates = RateIntegral()
    cuts = np.cumsum(rng.integers(1, 400, size=len(t_s)))
    for block in np.split(np.arange(len(t_s)), cuts[cuts < len(t_s)]):
        rates.add(t_s[block], dps[block])
    assert rates.count == len(t_s)
    assert len(rates.kept.rows) <= MAX_KEPT < len(t_s)  # thinned
    np.testing.assert_allclose(rates.mean_dps, dps.mean(axis=0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(rates.std_dps, dps.std(axis=0), rtol=0, atol=1e-12)
    first = t_s - t_s[0] <= 0.5
    np.testing.assert_allclose(rates.rest_bias_dps, np.median(dps[first], axis=0), atol=1e-12)
    at = np.searchsorted(t_s, rates.kept.rows[:, 0])
    for bias in (rates.mean_dps, rates.rest_bias_dps):
        whole = integrated_angle_deg(dps - bias, t_s)
        kept_t, angle = rates.angle_deg(bias)
        np.testing.assert_array_equal(kept_t, t_s[at])
        np.testing.assert_allclose(angle, whole[at], rtol=0, atol=1e-9)


def test_gyro_bias_drift_and_scale_on_simulated_gyro() -> None:
    rng = np.random.default_rng(1)
    truth = simulated_gyro(rng)
    rest = gyro_counts(truth, np.zeros((2000, 3)), 100.0, rng)
    bias = gyro_bias(rest, truth.counts_per_dps)
    np.testing.assert_allclose(bias.details["bias_dps"], truth.bias_dps, atol=0.02)
    t_s = np.arange(len(rest)) / 100.0
    drift = gyro_drift(rest, t_s, truth.counts_per_dps)
    assert np.all(np.abs(drift.details["final_angle_deg"]) < 1.0)
    turns = []
    for axis in range(3):
        t, rate = turn_rates(axis, 90.0, 2.0, 1.0, 100.0)
        turns.append((gyro_counts(truth, rate, 100.0, rng), t))
    scale = gyro_scale(turns, 90.0, truth.counts_per_dps)
    np.testing.assert_allclose(np.diag(scale.A), np.diag(truth.A), rtol=0.01)
    assert bias.warnings == ()  # a rest: nothing moved
    (short,) = drift.warnings  # 20 s, short of the floor at 8.8 s in the taus read, and said
    assert "still falls at the longest tau read (2.02 s" in short
    # a turn recorded as the rest: the mean is no bias, and the fit says so
    (moved,) = gyro_bias(turns[0][0], truth.counts_per_dps).warnings
    assert moved.startswith("the x rates wander")
    # a rest in counts as noisy as the course's (17 counts, 1.1 dps), read as if in dps
    noisy = rng.normal(7.0, 17.0, (1000, 3))
    noise = float(np.sqrt(noisy.var(axis=0).max()))
    (unit,) = gyro_bias(noisy, 1.0).warnings
    assert unit.startswith(f"the rest jitters by {noise:.3g} dps at 1 counts/dps")
    assert unit.endswith(f"At the BNO055's 16 counts/dps it reads {noise / 16:.3g} dps")
    assert gyro_drift(noisy, np.arange(1000) / 100, 1.0).warnings[0] == unit
    assert gyro_bias(noisy, 16.0).warnings == ()  # in its unit, 1.1 dps is a rest


def test_a_turn_begun_early_and_a_bias_that_moved_between_recordings() -> None:
    """Each turn rests 0.3 s, then starts within its first half second: its bias is read from
    that rest all the same. Given another recording's bias that is 1 dps off (a power cycle
    between them), the scale follows it, and says which scale its own rest would give."""
    rng = np.random.default_rng(2)
    truth = simulated_gyro(rng)
    counts = truth.counts_per_dps
    turns = []
    for axis in range(3):
        t, rate = turn_rates(axis, 180.0, 2.0, 0.3, 100.0)
        turns.append((gyro_counts(truth, rate, 100.0, rng), t))
    own = gyro_scale(turns, 180.0, counts)
    np.testing.assert_allclose(np.diag(own.A), np.diag(truth.A), rtol=0.003)
    assert own.warnings == ()
    assert gyro_scale(turns, 180.0, counts, truth.bias_dps * counts).warnings == ()
    moved = gyro_scale(turns, 180.0, counts, np.add(truth.bias_dps, [1.0, 0, 0]) * counts)
    (warning,) = moved.warnings
    apart = re.match(
        r"the x turn's own first rest reads a bias (\S+) dps from the one given", warning
    )
    assert apart is not None, warning
    assert abs(float(apart[1]) + 1.0) < 0.1  # to a count (1/16 dps) or so
    off, back = (float(v) for v in re.findall(r"scale (\d\.\d+), not (\d\.\d+)", warning)[0])
    assert np.isclose(back, moved.details["scale"][0], atol=1e-4)  # the scale it was given
    assert np.isclose(off, own.details["scale"][0], atol=2e-4)  # its own rest's


def _in_a_row(*parts: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Recordings (times (n,), rates (n, 3)) one after another as one: times and rates."""
    times, rates, start = [], [], 0.0
    for t, rate in parts:
        times.append(t + start)
        rates.append(rate)
        start += t[-1] + 0.01
    return np.concatenate(times), np.vstack(rates)


def test_one_recording_of_three_turns_is_cut_into_each_turn() -> None:
    """Captured headless, the turns about x, y and z come in one recording with no `turn`
    column: each is cut out at the rest before it, and gives its own axis's scale."""
    rng = np.random.default_rng(4)
    truth = simulated_gyro(rng)
    t, rate = _in_a_row(*(turn_rates(axis, 180.0, 2.0, 1.0, 100.0) for axis in range(3)))
    scale = gyro_scale([(gyro_counts(truth, rate, 100.0, rng), t)], 180.0, truth.counts_per_dps)
    np.testing.assert_allclose(np.diag(scale.A), np.diag(truth.A), rtol=0.003)
    assert scale.metrics["train"] == {"turns": 3}
    assert scale.warnings == ()  # no turn leans: each is measured alone
    spans = scale.details["turn_span_s"]
    assert list(spans) == ["x", "y", "z"]
    # each turn of 4 s (a rest, 2 s turning, a rest) is cut in the rests on either side of it
    for number, axis in enumerate("xyz"):
        begin, end = spans[axis]
        assert 4.01 * number - 1.0 < begin <= 4.01 * number + 1.0
        assert 4.01 * number + 3.0 <= end < 4.01 * number + 5.0
    # the session's step, as a headless capture records it: the fit is the same
    table = RawTable(("t_s", "gx", "gy", "gz"), np.column_stack([t, 16 * rate]))
    fitted = fit_step("gyro-scale", table, StepOptions()).calibrations["gyro"]
    np.testing.assert_allclose(fitted.details["scale"], 1.0, atol=1e-3)


def test_an_axis_with_no_turn_is_said_to_keep_its_nominal_scale_unmeasured() -> None:
    t, rate = turn_rates(1, -90.0, 1.5, 1.0, 100.0)
    scale = gyro_scale([(16 * 1.02 * rate, t)], 90.0, 16.0)
    np.testing.assert_allclose(scale.details["scale"], [1.0, 1 / 1.02, 1.0], rtol=1e-3)
    assert scale.warnings == (
        "no turn about x and z: their scales stay 1 (the nominal 16 counts/dps), unmeasured; "
        "turn by 90 deg about x and z too, from rest to rest",
    )


def test_a_turn_recorded_again_gives_its_axis_the_scale() -> None:
    """x turned, then y, then x again (a turn added to the recording, its first thought
    wrong): the last x turn gives the x scale, and it is said."""
    first, y_turn, again = (turn_rates(axis, 180.0, 2.0, 1.0, 100.0) for axis in (0, 1, 0))
    t, rate = _in_a_row(first, y_turn, again)
    rate[: len(first[0])] *= 0.9  # the first x turn reads 10% short
    rate[-len(again[0]) :] *= 1.02
    scale = gyro_scale([(16 * rate, t)], 180.0, 16.0)
    np.testing.assert_allclose(scale.details["scale"][:2], [1 / 1.02, 1.0], rtol=1e-3)
    assert scale.details["turn_span_s"]["x"][0] > t[len(first[0]) + len(y_turn[0]) - 100]
    assert (
        "more than one turn is about the x axis: the last of them gives its scale, as a turn "
        "recorded again"
    ) in scale.warnings


def test_a_turn_the_recording_ends_in_is_left_out_not_taken_for_the_known_angle() -> None:
    """A capture stopped while the sensor still turned: over half the angle, it would read as a
    turn by the known angle and give a scale 50% off; it is left out, and said."""
    t, rate = _in_a_row(*(turn_rates(axis, 180.0, 2.0, 1.0, 100.0) for axis in range(2)))
    stopped = len(t) - 150  # 0.5 s before the y turn ends: at 164 deg of 180
    scale = gyro_scale([(16 * rate[:stopped], t[:stopped])], 180.0, 16.0)
    np.testing.assert_allclose(scale.details["scale"], 1.0, atol=1e-3)
    assert list(scale.details["measured_angle_deg"]) == ["x"]
    cut, unturned = scale.warnings
    assert cut.startswith("the turn about y (at +16")  # and the rate it still turned at
    assert cut.endswith("was still turning when its recording ended: it is left out")
    assert unturned.startswith("no turn about y and z: their scales stay 1")
    with pytest.raises(DegenerateDataError, match="still turning when its recording ended"):
        gyro_scale([(16 * rate[400:stopped], t[400:stopped])], 180.0, 16.0)


def test_a_turn_out_and_back_is_one_turn_and_a_knock_between_turns_none() -> None:
    """Stretches of turning about one axis in a row are one turn, and a knock or a
    repositioning between turns none: x out by 180, a pause, back; a 5 deg knock and a 60 deg
    turn about z, each from rest to rest; then y."""
    out = turn_rates(0, 180.0, 2.0, 1.0, 100.0)
    back = turn_rates(0, -180.0, 2.0, 1.0, 100.0)
    knock = turn_rates(2, 5.0, 0.2, 1.0, 100.0)
    moved = turn_rates(2, 60.0, 1.0, 1.0, 100.0)
    t, rate = _in_a_row(out, back, knock, moved, turn_rates(1, 180.0, 2.0, 1.0, 100.0))
    scale = gyro_scale([(16 * rate, t)], 180.0, 16.0)
    assert scale.details["measured_angle_deg"] == pytest.approx({"x": 180.0, "y": 180.0}, 1e-3)
    (begin, end), (after, last) = scale.details["turn_span_s"].values()
    assert (begin, last) == (0.0, t[-1])
    # the knock and the 60 deg between the back and the y turn are in neither turn
    z_turned = len(out[0]) + len(back[0]) + len(knock[0]) + 100
    assert t[len(out[0]) + len(back[0]) - 100] < end < t[len(out[0]) + len(back[0]) + 100]
    assert t[z_turned] < after < t[-len(out[0]) + 100]
    # so neither reads as a lean, and z, never turned by the known angle, is said to be unmeasured
    (unturned,) = scale.warnings
    assert unturned.startswith("no turn about z: its scale stays 1")


def test_a_session_rest_of_fewer_axes_than_the_turns_gives_way_to_their_own_and_says_so() -> None:
    t_s, rows, turn = [], [], []
    for axis in range(3):
        t, rate = turn_rates(axis, 180.0, 2.0, 1.0, 100.0)
        t_s.append(t + 10.0 * axis)
        rows.append(16 * rate + [3.0, -2.0, 1.0])  # an ideal 16 counts/dps, biased
        turn.append(np.full(len(t), axis + 1.0))
    columns = ("t_s", "gx", "gy", "gz", "turn")
    table = RawTable(
        columns, np.column_stack([np.concatenate(t_s), np.vstack(rows), np.hstack(turn)])
    )
    alone = fit_step("gyro-scale", table, StepOptions()).calibrations["gyro"]
    options = StepOptions(gyro_bias_counts=(3.0, np.nan, np.nan))  # a course rest of x alone
    given = fit_step("gyro-scale", table, options).calibrations["gyro"]
    np.testing.assert_array_equal(given.A, alone.A)
    np.testing.assert_allclose(np.diag(given.A), 1 / 16, rtol=1e-3)
    assert given.warnings == (
        *alone.warnings,
        "the gyro-bias rest holds no gy, gz rates, so each turn's own first rest gave every "
        "axis's bias: record (or import) the rest of every axis the step has",
    )


def test_a_temperature_flickering_between_two_degrees_still_gives_a_slope_and_error() -> None:
    rng = np.random.default_rng(0)
    temp = np.where(np.arange(2000) % 2 == 0, 24.0, 28.0)  # every stretch averages 26
    rates = np.outer(temp - 24, [0.02, 0.0, -0.01]) + rng.normal(0, 0.1, (2000, 3))
    found = bias_temperature_slope(rates, temp)
    assert found is not None
    np.testing.assert_allclose(found["dps_per_degC"], [0.02, 0.0, -0.01], atol=0.004)
    np.testing.assert_allclose(found["std_error_dps_per_degC"], 0.1 / 2 / np.sqrt(2000), rtol=0.1)


def test_a_turn_about_a_leaning_axis_is_measured_and_warned_of() -> None:
    lean = np.radians(12.0)  # the x turn's axis leans 12 deg towards y
    tilt = np.array([[np.cos(lean), -np.sin(lean), 0], [np.sin(lean), np.cos(lean), 0], [0, 0, 1]])
    turns = []
    for axis in range(3):
        t, rate = turn_rates(axis, 180.0, 2.0, 1.0, 100.0)
        turns.append((16 * (rate @ tilt.T if axis == 0 else rate), t))  # an ideal 16 counts/dps
    scale = gyro_scale(turns, 180.0, 16.0)
    tilts = scale.details["tilt_deg"]
    assert np.isclose(tilts["x"], 12.0, atol=0.01)
    assert tilts["y"] < 0.01
    assert tilts["z"] < 0.01
    assert np.isclose(scale.details["scale"][0], 1 / np.cos(lean), rtol=1e-3)  # reads cos low
    (warning,) = scale.warnings
    assert warning.startswith("the x turn's axis leaned 12 deg")
    assert "reads 2.2% low" in warning


def test_a_quiet_rest_in_whole_counts_given_as_dps_is_warned_of() -> None:
    rng = np.random.default_rng(3)
    counts = np.round(rng.normal(-5.0, 1.6, (1000, 3)))  # a quiet BNO055: 0.1 dps in counts
    jitter = float(np.sqrt(counts.var(axis=0).max()))
    (unit,) = gyro_bias(counts, 1.0).warnings
    assert unit.startswith(f"every rate of the rest is a whole number, jittering by {jitter:.3g}")
    assert unit.endswith(f"At the BNO055's 16 counts/dps it reads {jitter / 16:.3g} dps")
    assert gyro_bias(counts, 16.0).warnings == ()
    assert gyro_bias(counts / 16, 1.0).warnings == ()  # the same rest in dps: fractions
    # a sketch that prints whole dps: its 0.1 dps jitter shows as a few steps of one
    whole_dps = np.round(rng.normal(0.4, 0.3, (1000, 3)))
    assert gyro_bias(whole_dps, 1.0).warnings == ()


def test_constant_bias_integrates_to_a_ramp() -> None:
    t_s = np.linspace(0, 10, 101)
    rates = np.tile([16.0, 0.0, -32.0], (101, 1))
    drift = gyro_drift(rates, t_s, 16.0, bias_counts=[0.0, 0.0, 0.0])
    np.testing.assert_allclose(drift.details["final_angle_deg"], [10.0, 0.0, -20.0])
    np.testing.assert_allclose(drift.details["drift_deg_per_h"], [3600.0, 0.0, -7200.0])


def simulated_rests(seconds: float, seeds: range) -> list[tuple[Calibration, float]]:
    """Drift fits of simulated rests at 100 Hz, each with its gyroscope's bias instability."""
    fits = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        truth = simulated_gyro(rng)
        n = round(seconds * 100)
        rest = gyro_counts(truth, np.zeros((n, 3)), 100.0, rng)
        fit = gyro_drift(rest, np.arange(n) / 100.0, truth.counts_per_dps)
        fits.append((fit, truth.bias_instability_deg_per_h(100.0)))
    return fits


def test_bias_instability_is_read_where_the_rest_holds_the_tau_often_enough() -> None:
    # a minute's rest reaches the floor (at 8.8 s): its lowest deviation out to a ninth of the
    # rest reads it; out to half, the few clusters there read a median 30% low, some 8x
    ratios = [
        value / floor
        for fit, floor in simulated_rests(60.0, range(10))
        for value in fit.details["allan"]["bias_instability_deg_per_h"]
    ]
    assert np.median(ratios) == pytest.approx(1.0, abs=0.1)
    assert min(ratios) > 0.6


def test_a_rest_too_short_for_the_floor_says_its_bias_instability_is_an_upper_bound() -> None:
    for fit, floor in simulated_rests(10.0, range(5)):
        allan = fit.details["allan"]
        assert allan["read_to_tau_s"] <= 10.0 / 9
        assert min(allan["bias_instability_deg_per_h"]) > floor  # still falling: above it
        falling = [
            axis
            for axis, reached in zip("xyz", allan["bias_instability_floor_reached"], strict=True)
            if not reached
        ]
        (warning,) = [w for w in fit.warnings if "Allan" in w]
        assert re.search(rf"about {' and '.join(falling)}|about {falling[0]}, ", warning)
        assert "upper bound" in warning
        assert "record a rest of 30 min or more" in warning
    # a 30 min rest reads the floor itself, and says nothing
    ((long_fit, floor),) = simulated_rests(1800.0, range(1))
    allan = long_fit.details["allan"]
    assert all(allan["bias_instability_floor_reached"])
    np.testing.assert_allclose(allan["bias_instability_deg_per_h"], floor, rtol=0.1)
    assert not [w for w in long_fit.warnings if "Allan" in w]


def test_allan_deviation_reads_white_noise_as_angle_random_walk() -> None:
    rate_hz, sigma = 100.0, 0.1  # white rate noise: N = sigma / sqrt(rate) deg/sqrt(s)
    rates = np.random.default_rng(2).normal(scale=sigma, size=(100_000, 1))
    summary = allan_summary(rates, rate_hz)
    expected = sigma / np.sqrt(rate_hz) * 60
    assert summary["arw_deg_per_sqrt_h"][0] == pytest.approx(expected, rel=0.1)


@pytest.mark.parametrize(
    ("rate", "given", "reads_as", "named"),
    [
        (90.0, 16.0, 1.0, "a log in dps"),  # 180 deg in 2 s logged in dps reads 180 / 16 deg
        (np.pi / 2, 1.0, np.pi / 180, "a log in rad/s"),  # taken for dps: pi deg
        (90.0 * 3.3, 16.0, 3.3, None),  # no unit a log comes in: the reading itself
    ],
)
def test_a_turn_in_another_unit_says_which(rate, given, reads_as, named) -> None:
    t_s = np.arange(300) / 100
    rates = np.zeros((300, 3))
    rates[60:260, 2] = rate  # rest 0.6 s, turn 2 s about z, rest
    with pytest.raises(UnitMismatchError) as unit:
        gyro_scale([(rates, t_s)], 180.0, given)
    assert unit.value.sensor == "gyro"
    assert unit.value.counts_per_unit == pytest.approx(reads_as, rel=1e-3)
    assert ("would" in str(unit.value)) == (named is not None)
    if named:
        assert named in str(unit.value)


def test_course_six_position_and_turns(real_data) -> None:
    folder = real_data / "ece167-bno055"
    axes = [tuple(read_table(folder / f"Accel{a}.csv").data.T) for a in "XYZ"]
    result = fit_accel_axes(axes)
    np.testing.assert_allclose(np.diag(result.A), 0.0010, rtol=0.02)  # the report's ~0.0010
    assert all(-0.05 < b < 0.1 for b in result.details["bias_g"])
    turns = []
    for axis in "XYZ":
        data = read_table(folder / f"Gyro_180_{axis}.csv").data
        turns.append((data[:, :3], data[:, 3] / 1000))
    with pytest.raises(UnitMismatchError, match="as a log in dps would: 1") as unit:
        gyro_scale(turns, 180.0, 16.0)
    assert unit.value.counts_per_unit == 1.0
    scale = gyro_scale(turns, 180.0, 1.0)  # these logs are in dps
    # the rests before and after each turn read whole zeros: no bias. The x and z turns start
    # within their first half second (at 0.36 s and 0.28 s), whose mean read 0.52 and 1.64 dps
    # and set the z scale 10% off; the median reads the rest
    np.testing.assert_array_equal(scale.b, np.zeros(3))
    assert all(abs(e) < 3 for e in scale.details["scale_error_pct"].values())  # hand turns


def test_each_fit_says_the_temperature_it_was_made_at_and_a_warming_rest_is_warned_of() -> None:
    rng = np.random.default_rng(4)
    t_s = np.arange(2000) / 100
    rates = rng.normal([-5.0, 2.0, 7.0], 1.6, (2000, 3))
    columns = ("t_s", "gx", "gy", "gz", "temp")
    steady = np.column_stack([t_s, rates, np.where(t_s < 10, 24.0, 25.0)])
    (fit,) = fit_step("gyro-bias", RawTable(columns, steady), StepOptions()).calibrations.values()
    assert fit.details["temperature_degC"] == {"mean": 24.5, "min": 24.0, "max": 25.0}
    assert fit.warnings == ()
    warming = np.column_stack([t_s, rates, np.round(24 + 5 * t_s / t_s[-1])])  # 24 to 29 degC
    for step, then in (
        ("gyro-bias", "so this bias holds near 26.5 degC"),
        ("gyro-drift", "so part of the drift is the bias following it"),
    ):
        (fit,) = fit_step(step, RawTable(columns, warming), StepOptions()).calibrations.values()
        assert fit.warnings[-1] == (
            f"the chip's temperature went from 24 to 29 degC during {step}: a MEMS gyroscope's "
            f"bias moves with its temperature, {then}; let the board warm up first, or record at "
            "the temperature it will run at"
        )
    # rows without a temperature column say none
    (plain,) = fit_step(
        "gyro-bias", RawTable(columns[:4], steady[:, :4]), StepOptions()
    ).calibrations.values()
    assert "temperature_degC" not in plain.details


def test_a_long_rest_as_the_chip_warms_gives_how_its_bias_follows_temperature() -> None:
    rng = np.random.default_rng(5)
    t_s = np.arange(18_000) / 10.0  # 30 min at 10 Hz
    temp = np.round(24 + 6 * (1 - np.exp(-t_s / 600)))  # a board warming up, in whole degC
    slope = np.array([0.02, 0.0, -0.01])  # dps per degC
    rates_dps = np.array([-0.4, 0.2, 0.6]) + np.outer(temp - 24, slope)
    counts = np.round(16 * (rates_dps + rng.normal(0, 0.1, rates_dps.shape)))
    table = RawTable(("t_s", "gx", "gy", "gz", "temp"), np.column_stack([t_s, counts, temp]))
    (drift,) = fit_step("gyro-drift", table, StepOptions()).calibrations.values()
    found = drift.details["bias_vs_temperature"]
    assert (found["from_degC"], found["to_degC"]) == (24.0, 30.0)
    np.testing.assert_allclose(found["dps_per_degC"], slope, atol=0.002)
    assert all(0 < e < 0.001 for e in found["std_error_dps_per_degC"])
    assert any("temperature went from 24 to 30 degC during gyro-drift" in w for w in drift.warnings)
    # a rest at one temperature says nothing of it
    steady = table.data.copy()
    steady[:, 4] = 24 + (steady[:, 0] > 900)  # one degree: under the span a slope needs
    (flat,) = fit_step(
        "gyro-drift", RawTable(table.columns, steady), StepOptions()
    ).calibrations.values()
    assert "bias_vs_temperature" not in flat.details


def test_a_gyro_combined_from_older_fits_says_their_algorithm_version() -> None:
    # a revision is checked by combining its fits again: the combination names the version
    # they were made by (here "2"), not the running code's, or every older one fails the check
    made_by = {"raw_unit": "counts", "unit": "dps", "reference_magnitude": None}
    bias = Calibration(
        "gyro", np.eye(3) / 16, np.zeros(3), **made_by, algorithm=Algorithm("gyro-bias", {}, "2"),
        details={"bias_counts": [16.0, -32.0, 8.0]},
    )  # fmt: skip
    scale = Calibration(
        "gyro", np.diag([1.01, 0.99, 1.0]) / 16, np.zeros(3), **made_by,
        algorithm=Algorithm("gyro-scale", {}, "2"),
    )  # fmt: skip
    combined = combine_gyro(bias, scale)
    assert combined is not None
    assert combined.algorithm.version == "2" != ALGORITHMS_VERSION
    np.testing.assert_allclose(combined.b, [-1.01, 1.98, -0.5])  # -A @ bias, in dps
