"""The drift check: the corrected magnitude at the same orientations, early against late."""

import re

import numpy as np
import pytest

from tumblecal.algorithms.drift import POOR_DRIFT_PCT, drift_warnings, drift_within
from tumblecal.algorithms.ellipsoid import fibonacci_sphere
from tumblecal.algorithms.simulate import simulate_session, simulate_tumble
from tumblecal.algorithms.tumble import TumbleOptions, fit_tumble

IDENTITY = np.eye(3), np.zeros(3)


def test_the_same_directions_read_weaker_by_exactly_the_change() -> None:
    directions = fibonacci_sphere(300)
    recording = np.vstack([2.0 * directions, 1.6 * directions])
    drift = drift_within(recording, *IDENTITY)
    assert drift["pairs"] == 300
    assert drift["change_pct"] == pytest.approx(-20.0)
    assert drift["std_error_pct"] == pytest.approx(0.0, abs=1e-9)
    (said,) = drift_warnings({"drift": drift}, "mag")
    assert "20.0% weaker" in said


def test_the_calibration_is_applied_before_the_norms_are_compared() -> None:
    directions = fibonacci_sphere(300)
    A, b = np.diag([2.0, 0.5, 1.0]), np.array([0.3, -0.1, 0.2])
    raw = np.linalg.solve(A, (np.vstack([directions, 1.05 * directions]) - b).T).T
    assert drift_within(raw, A, b)["change_pct"] == pytest.approx(5.0)


def test_halves_that_share_no_orientation_give_no_number() -> None:
    directions = fibonacci_sphere(400)
    upper, lower = directions[directions[:, 2] > 0.5], directions[directions[:, 2] < -0.5]
    drift = drift_within(np.vstack([upper, 0.5 * lower]), *IDENTITY)
    assert drift["pairs"] == 0
    assert drift["change_pct"] is None
    assert drift_warnings({"drift": drift}, "accel") == []


@pytest.mark.parametrize(
    ("change", "error", "warned"),
    [(-2.9, 0.1, False), (3.5, 0.1, True), (-6.0, 2.0, False), (-6.0, 1.0, True)],
)
def test_a_change_is_warned_of_when_large_and_beyond_its_error(
    change: float, error: float, warned: bool
) -> None:
    drift = {"change_pct": change, "std_error_pct": error, "offset_shift_pct": None}
    assert bool(drift_warnings({"drift": drift}, "mag")) == warned


def test_a_hold_counts_its_first_half_samples_once() -> None:
    # the first half holds the late hold's direction for only 20 samples: all 200 late samples
    # pair with those 20, so the error is of about 20 samples, not of 200 independent pairs
    rng = np.random.default_rng(3)
    up, down = np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, -1.0])
    early = np.vstack([up + 0.02 * rng.normal(size=(20, 3)), np.tile(down, (180, 1))])
    late = up + 0.02 * rng.normal(size=(200, 3))
    drift = drift_within(np.vstack([early, late]), *IDENTITY)
    assert drift["pairs"] == 200
    ratio_sigma = 0.02 * np.sqrt(2)  # two independent noisy norms
    of_20 = 100 * np.sqrt(np.pi / 2) * ratio_sigma / np.sqrt(20)
    assert drift["std_error_pct"] == pytest.approx(of_20, rel=0.35)


@pytest.mark.parametrize("sensor", ["accel", "mag"])
@pytest.mark.parametrize("factor", [0.9, 1.06])
def test_a_field_that_changes_halfway_is_measured_and_warned_of(sensor: str, factor: float) -> None:
    tumble = simulate_tumble(2000, seed=4)
    raw, truth = tumble.sensor(sensor)
    half = len(raw) // 2
    changed = raw.copy()
    changed[half:] = truth.changed(raw[half:], factor)
    options = TumbleOptions(static_only=False)
    result = fit_tumble(changed, sensor, 1.0, "normalised", options)
    assert result.metrics["drift"]["change_pct"] == pytest.approx(100 * (factor - 1), abs=1.0)
    assert any("second half of the recording" in w for w in result.warnings)
    steady = fit_tumble(raw, sensor, 1.0, "normalised", options)
    assert abs(steady.metrics["drift"]["change_pct"]) < POOR_DRIFT_PCT / 3
    assert not any("second half of the recording" in w for w in steady.warnings)


@pytest.mark.parametrize("scenario", ["full", "partial", "outliers", "motion"])
def test_steady_simulated_tumbles_are_not_called_drifting(scenario: str) -> None:
    for seed in range(6):
        tumble = simulate_tumble(2000, seed=seed, scenario=scenario)
        for sensor in ("accel", "mag"):
            raw, _ = tumble.sensor(sensor)
            result = fit_tumble(raw, sensor, 1.0, "normalised", t_s=tumble.t_s)
            said = [w for w in result.warnings if "second half" in w or "offset moved" in w]
            assert not said, (
                seed,
                sensor,
                result.metrics["drift"],
            )


def test_an_accelerometers_drift_is_read_at_rest_not_through_its_motion() -> None:
    # 6 s of the simulated BNO055's tumble: too few holds, so every sample is fitted, and the
    # turns' own acceleration once read as gravity 5.2% stronger in the second half
    steps, _, _ = simulate_session(19, {"tumble": 6.0})
    data = steps["tumble"].data
    short = fit_tumble(data[:, 1:4], "accel", 1.0, "g", t_s=data[:, 0])
    assert not short.metrics["fit"]["static_only"]
    assert short.metrics["drift"]["still_only"]
    assert not any("second half" in w or "offset moved" in w for w in short.warnings)
    # a tumble in holds whose scale warms up by 6% halfway is still told, from its holds
    tumble = simulate_tumble(4000, seed=4, scenario="motion", noise_fraction=0.01)
    raw, truth = tumble.sensor("accel")
    changed = raw.copy()
    changed[2000:] = truth.changed(raw[2000:], 1.06)
    warmed = fit_tumble(changed, "accel", 1.0, "g", t_s=tumble.t_s)
    assert warmed.metrics["fit"]["static_only"]
    assert warmed.metrics["drift"]["change_pct"] == pytest.approx(6.0, abs=1.0)
    assert any("stronger in the second half" in w for w in warmed.warnings)


def test_a_validation_recording_made_in_a_changed_field_is_said_as_such() -> None:
    training = simulate_tumble(2000, seed=4)
    later = simulate_tumble(1000, seed=4, rate_hz=50.0)  # the same sensor, turned anew
    raw, truth = training.sensor("mag")
    other, _ = later.sensor("mag")
    weaker = truth.changed(other, 0.92)
    steady = fit_tumble(raw, "mag", 1.0, "normalised", validation=other)
    assert abs(steady.metrics["validation_drift"]["change_pct"]) < 1.0
    assert not any("validation recording" in w for w in steady.warnings)
    changed = fit_tumble(raw, "mag", 1.0, "normalised", validation=weaker)
    assert changed.metrics["validation_drift"]["change_pct"] == pytest.approx(-8.0, abs=1.0)
    assert abs(changed.metrics["drift"]["change_pct"]) < 1.0  # the training itself held still
    said = [w for w in changed.warnings if "validation recording" in w]
    assert len(said) == 1
    stated = re.search(r"read (\d+\.\d)% weaker in the validation recording", said[0])
    assert stated is not None
    assert float(stated.group(1)) == pytest.approx(8.0, abs=1.0)
    # the change explains the validation residual: not blamed on too thin a tumble
    assert not any("record a fuller tumble" in w for w in changed.warnings)


@pytest.mark.parametrize("sensor", ["accel", "mag"])
def test_an_offset_that_moves_halfway_is_measured_and_warned_of(sensor: str) -> None:
    # a motor switched on beside the sensor: its own-frame offset moves by 6% of the field
    tumble = simulate_tumble(2000, seed=4)
    raw, truth = tumble.sensor(sensor)
    shifted = raw.copy()
    shifted[1000:] = truth.changed(raw[1000:], shift=[0.0, -0.06 * truth.reference_magnitude, 0.0])
    result = fit_tumble(shifted, sensor, 1.0, "normalised", TumbleOptions(static_only=False))
    drift = result.metrics["drift"]
    np.testing.assert_allclose(drift["offset_shift_pct"], [0.0, -6.0, 0.0], atol=1.0)
    assert abs(drift["change_pct"]) < POOR_DRIFT_PCT  # every way at once: no change of strength
    (said,) = [w for w in result.warnings if "offset moved" in w]
    assert "mostly towards -y" in said
    assert not any("weaker" in w or "stronger" in w for w in result.warnings)


def test_pairs_that_point_few_ways_give_no_offset() -> None:
    # both halves on the upper cap only: a shift there looks like a change of strength
    directions = fibonacci_sphere(800)
    cap = directions[directions[:, 2] > 0.6]
    drift = drift_within(np.vstack([cap, 0.9 * cap]), *IDENTITY)
    assert drift["change_pct"] == pytest.approx(-10.0)
    assert drift["offset_shift_pct"] is None
    assert drift["offset_std_error_pct"] is None


def test_the_simulated_change_is_exactly_what_its_truth_corrects_to() -> None:
    # the ground truth of the tests above and of the bench: corrected, the changed counts are
    # the field `factor` times as strong, moved by `shift`
    raw, truth = simulate_tumble(200, seed=1).sensor("mag")
    shift = np.array([1.5, -2.0, 0.5])
    corrected = truth.changed(raw, 0.9, shift) @ truth.A.T + truth.b
    np.testing.assert_allclose(corrected, 0.9 * (raw @ truth.A.T + truth.b) + shift, atol=1e-9)
