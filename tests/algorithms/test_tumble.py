"""The tumble pipeline on simulated data with known truth, and its refusals."""

import json

import numpy as np
import pytest

from tumblecal.algorithms.coverage import section_of
from tumblecal.algorithms.ellipsoid import UnitSphereMap, fibonacci_sphere, sphere_fit
from tumblecal.algorithms.errors import (
    BadSamplesError,
    CalibrationError,
    DegenerateDataError,
    TooFewSamplesError,
)
from tumblecal.algorithms.live_quality import live_holds
from tumblecal.algorithms.simulate import (
    SensorTruth,
    distortion_left,
    simulate_session,
    simulate_tumble,
)
from tumblecal.algorithms.split import repeated_share, split_samples
from tumblecal.algorithms.stillness import motion_weights, static_mask, window_spread
from tumblecal.algorithms.tumble import TumbleOptions, fit_simulated_tumble, fit_tumble
from tumblecal.algorithms.tumble_gates import plausibility_problem
from tumblecal.algorithms.tumble_rows import SETTLED_HOLDS


def fit(tumble, sensor: str, **options):
    return fit_simulated_tumble(tumble, sensor, TumbleOptions(**options)), tumble.sensor(sensor)[1]


@pytest.mark.parametrize("sensor", ["accel", "mag"])
def test_noise_free_tumble_is_calibrated_exactly(sensor: str) -> None:
    tumble = simulate_tumble(1500, seed=2, noise_fraction=0.0)
    result, truth = fit(tumble, sensor)
    # what is left is the rounding to whole counts (a mag count is 0.3% of F)
    assert distortion_left(truth, result.A, result.b) < 3e-4
    assert result.metrics["fit"]["model"] == "ellipsoid"
    assert result.metrics["validation"]["norm_rms_pct"] < 0.15  # 0.29 counts of rounding noise


def bound_ratio(scenario: str, method: str, seeds: range, noise: float) -> float:
    """RMS over seeds, sensors and parameters of the fits' errors in Cramer-Rao bounds."""
    errors = []
    for seed in seeds:
        tumble = simulate_tumble(2000, seed, scenario, noise_fraction=noise)
        for sensor in ("accel", "mag"):
            result, truth = fit(tumble, sensor, method=method)
            train = tumble.sensor(sensor)[0][result.rows["train"]]
            errors.append(truth.errors_in_bounds(result.A, result.b, train, noise))
    return float(np.sqrt(np.mean(np.square(errors))))


def test_truth_reads_back_from_its_file_form() -> None:
    truth = simulate_tumble(100, seed=1).mag_truth
    back = SensorTruth.from_dict(json.loads(json.dumps(truth.to_dict())))
    np.testing.assert_array_equal(back.A, truth.A)
    np.testing.assert_array_equal(back.b, truth.b)
    with pytest.raises(CalibrationError, match="counts_per_unit"):
        SensorTruth.from_dict({**truth.to_dict(), "counts_per_unit": 0})
    with pytest.raises(CalibrationError, match="3x3"):
        SensorTruth.from_dict({**truth.to_dict(), "D": [[1, 0], [0, 1]]})


def test_default_fit_reaches_the_cramer_rao_bound() -> None:
    # 8 seeds x 2 sensors x 9 parameters: an efficient, unbiased fit's RMS is 1 +- 0.05; a bound
    # off by a factor, or a fit that leaves part of the distortion, lands outside 0.8..1.25
    assert 0.8 < bound_ratio("full", "default", range(8), 0.01) < 1.25
    assert 0.8 < bound_ratio("partial", "default", range(8), 0.01) < 1.25
    # where one half of the sphere is rarely visited, the course's ILS stops far from it
    assert bound_ratio("partial", "ils", range(8), 0.01) > 5


@pytest.mark.parametrize("method", ["default", "ils", "li-griffiths"])
def test_course_tumble_meets_tolerance(method: str) -> None:
    tumble = simulate_tumble(3000, seed=5)
    result, truth = fit(tumble, "mag", method=method)
    assert distortion_left(truth, result.A, result.b) < 0.015
    oracle = np.linalg.norm(tumble.mag @ truth.A.T + truth.b, axis=1)
    oracle_rms = 100 * np.sqrt(np.mean((oracle / truth.reference_magnitude - 1) ** 2))
    assert result.metrics["validation"]["norm_rms_pct"] == pytest.approx(oracle_rms, rel=0.1)


def test_result_records_split_and_model() -> None:
    result, _ = fit(simulate_tumble(1000, seed=1), "mag")
    data = result.to_dict()
    assert data["model"] == "corrected = A @ raw + b"
    assert data["split"]["mode"] == "time"
    assert data["split"]["validation_samples"] == 300
    assert data["algorithm"]["options"]["seed"] == 0
    again, _ = fit(simulate_tumble(1000, seed=1), "mag")
    np.testing.assert_array_equal(again.A, result.A)


def test_rows_repeated_exactly_are_counted_however_their_axes_are_ordered() -> None:
    train = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [0.0, 7.0, 8.0]])
    validation = np.array([[1.0, 2.0, 3.0], [3.0, 2.0, 1.0], [-0.0, 7.0, 8.0], [4.0, 5.0, 7.0]])
    assert repeated_share(train, validation) == 0.5  # the first and the third
    assert repeated_share(train, validation[1:2]) == 0.0


def test_a_validation_recording_that_is_the_training_one_is_said_to_be() -> None:
    steps, _, _ = simulate_session(2)
    train, apart = steps["tumble"].data[:, 4:7], steps["tumble-validation"].data[:, 4:7]
    same = fit_tumble(train, "mag", 1.0, "normalised", validation=train[::2])
    assert same.split["repeated_share"] == 1.0
    assert any("one file given twice?" in w for w in same.warnings)
    recorded_apart = fit_tumble(train, "mag", 1.0, "normalised", validation=apart)
    assert recorded_apart.split["repeated_share"] < 0.01
    assert not any("given twice" in w for w in recorded_apart.warnings)


def test_partial_tumble_stays_close_where_the_course_ils_lands_far_off() -> None:
    # the target over a few seeds and both sensors, as the bench holds it over 20; at 1%
    # noise, where the coverage and not the noise sets the errors
    left: dict[str, list[float]] = {"full": [], "partial": [], "ils": []}
    for seed in range(4):
        for sensor in ("accel", "mag"):
            full, truth = fit(simulate_tumble(2000, seed, noise_fraction=0.01), sensor)
            partial_tumble = simulate_tumble(2000, seed, "partial", noise_fraction=0.01)
            partial, _ = fit(partial_tumble, sensor)
            ils, _ = fit(partial_tumble, sensor, method="ils")
            for name, result in {"full": full, "partial": partial, "ils": ils}.items():
                left[name].append(distortion_left(truth, result.A, result.b))
            assert partial.coverage["gap_error_pct"] > full.coverage["gap_error_pct"]
    rms = {name: float(np.sqrt(np.mean(np.square(values)))) for name, values in left.items()}
    assert rms["partial"] < 3 * rms["full"]
    assert rms["ils"] > 10 * rms["partial"]


def test_the_course_ils_does_not_converge_on_a_partial_tumble() -> None:
    partial_tumble = simulate_tumble(2000, seed=2, scenario="partial", noise_fraction=0.01)
    ils, _ = fit(partial_tumble, "accel", method="ils")
    assert not ils.metrics["fit"]["converged"]  # its 20 steps from the mean are not enough


def test_outliers_are_resisted() -> None:
    clean, truth = fit(simulate_tumble(3000, seed=4, scenario="full"), "mag")
    disturbed, _ = fit(simulate_tumble(3000, seed=4, scenario="outliers"), "mag")
    ils, _ = fit(simulate_tumble(3000, seed=4, scenario="outliers"), "mag", method="ils")
    left = {
        name: distortion_left(truth, r.A, r.b)
        for name, r in {"clean": clean, "disturbed": disturbed, "ils": ils}.items()
    }
    assert left["disturbed"] < 2 * left["clean"]
    assert left["ils"] > 2 * left["disturbed"]
    assert disturbed.metrics["fit"]["outliers"] > 100


def test_stillness_detector_finds_the_holds() -> None:
    tumble = simulate_tumble(4000, seed=3, scenario="motion")
    still = static_mask(tumble.accel, 100.0, tumble.accel_truth.counts_per_unit)
    assert np.mean(tumble.still[still]) > 0.9  # what it keeps is truly still
    assert np.mean(still[tumble.still]) > 0.5  # and it keeps most of the holds
    default, truth = fit(tumble, "accel")
    ils, _ = fit(tumble, "accel", method="ils")
    assert default.metrics["fit"]["static_only"]
    assert distortion_left(truth, default.A, default.b) < 0.5 * distortion_left(truth, ils.A, ils.b)


def test_a_recording_moving_throughout_has_no_still_samples() -> None:
    # a new attitude every sample, as a slow logger samples a hand tumble: its calmest tenth
    # of windows is still moving, and must not pass for holds
    tumble = simulate_tumble(3000, seed=4, noise_fraction=0.01)
    still = static_mask(tumble.accel, 100.0, tumble.accel_truth.counts_per_unit)
    assert not still.any()
    result, _ = fit(tumble, "accel")
    assert not result.metrics["fit"]["static_only"]
    assert any("fitted every sample" in w for w in result.warnings)
    # untimed, its rate was assumed: a slower logger's holds would be missed, and it says so
    untimed = fit_tumble(tumble.accel, "accel", 1.0, "g", TumbleOptions(rate_hz=100.0))
    (said,) = [w for w in untimed.warnings if w.startswith("no training sample is still")]
    assert "untimed and taken as 100 Hz, are further apart: then give their rate" in said
    assert "untimed" not in next(w for w in result.warnings if "fitted every sample" in w)


def _steady_turn(turning: np.ndarray, rate_hz: float = 100.0) -> np.ndarray:
    """An accelerometer turned at 75 deg/s where `turning` (n,) is true, else held still, with
    1% noise: gravity in counts of 1 mg (the course's distortion aside)."""
    angle = np.radians(75) * np.cumsum(turning) / rate_hz
    g = np.column_stack(
        [
            np.cos(angle) * np.cos(0.55 * angle),
            np.sin(angle) * np.cos(0.55 * angle),
            np.sin(0.55 * angle),
        ]
    )
    return np.round(1000 * g + np.random.default_rng(7).normal(0, 10, g.shape))


def test_a_sensor_turned_steadily_without_a_pause_is_never_held_still() -> None:
    """Its calmest windows spread by the turn: taken for the noise at rest, half of its samples
    passed as held still (a board turned so read `held still in 9 places`)."""
    turning = _steady_turn(np.ones(3000, dtype=bool))
    assert not static_mask(turning, 100.0, 1000.0).any()
    assert live_holds(turning, 100.0) == 0
    # the same turn paused for 1 s every 2 s: the pauses, and only they, are still
    paused = np.arange(3000) % 200 >= 100
    still = static_mask(_steady_turn(~paused), 100.0, 1000.0)
    assert np.mean(still[paused]) > 0.8
    assert not still[~paused].any()


def _brisk_validation(tumble, hold_rows: int, seed: int) -> np.ndarray:
    """Another tumble of `tumble`'s accelerometer along its path, each hold cut to `hold_rows`
    samples: as briskly turned, held still only a moment each time (fresh noise, 1%)."""
    truth = tumble.accel_truth
    starts = np.flatnonzero(np.diff(np.r_[False, tumble.still].astype(int)) == 1)
    kept = ~tumble.still
    for start in starts:
        kept[start : start + hold_rows] = True
    field = tumble.accel_field[kept]
    noise = 0.01 * np.random.default_rng(seed).normal(size=field.shape)
    F = truth.reference_magnitude
    return np.floor(truth.counts_per_unit * (field @ truth.D.T + truth.B * F + F * noise))


def test_a_brisk_validation_tumble_is_validated_on_its_few_still_samples() -> None:
    """Still samples a few percent of a validation tumble, as a brisk one has, validate: on
    every sample, its motion set the numbers (10% on an emulated tumble whose holds read 1%)."""
    tumble = simulate_tumble(4000, 5, "motion", noise_fraction=0.01)
    F = tumble.accel_truth.reference_magnitude
    for hold_rows, orientations in ((33, 4), (22, 3)):
        validation = _brisk_validation(tumble, hold_rows, seed=1)
        result = fit_tumble(
            tumble.accel, "accel", F, "g", TumbleOptions(), t_s=tumble.t_s,
            validation=validation, validation_t_s=np.arange(len(validation)) / 100,
        )  # fmt: skip
        stillness = result.split["stillness"]
        still = len(result.rows["validation"])
        assert stillness["validation_still"]
        assert 2 * 9 <= still < 0.05 * len(validation)
        assert stillness["validation_orientations"] == orientations
        # near the training samples' 0.97%, where all of them, motion and all, read several %
        assert result.metrics["validation"]["norm_rms_pct"] < 1.6
        moving = result.apply(validation)
        assert 100 * np.sqrt(np.mean((np.linalg.norm(moving, axis=1) / F - 1) ** 2)) > 5
        few = [w for w in result.warnings if "still validation samples were held in" in w]
        assert few == ([] if orientations >= 4 else [
            f"the {still} still validation samples were held in 3 orientation(s): the validation "
            "numbers vouch for the fit there alone; hold still at a few more orientations in the "
            "validation part"
        ])  # fmt: skip


def test_motion_weights_trust_holds_and_doubt_motion() -> None:
    rng = np.random.default_rng(0)
    hold = np.tile([0.0, 0.0, 1000.0], (200, 1))  # quantised to a constant: spread exactly 0
    turn = 1000 * np.column_stack([np.sin(np.linspace(0, 3, 200)), np.zeros(200), np.ones(200)])
    turn += rng.normal(scale=30.0, size=turn.shape)
    weights = motion_weights(window_spread(np.vstack([hold, turn]), 100.0), 1000.0)
    assert np.all(np.isfinite(weights))
    assert weights.max() == 1.0
    assert np.all(weights[15:185] == 1.0)  # 25-sample windows wholly inside the hold
    assert np.all(weights[215:] < 1e-3)  # a moving sample counts for less than a thousandth


def test_moving_samples_fill_the_orientations_the_holds_missed() -> None:
    # holds only where gravity points up in the sensor's frame; the turns go everywhere
    tumble = simulate_tumble(8000, seed=5, scenario="motion", noise_fraction=0.01)
    truth = tumble.accel_truth
    up = tumble.accel_field[:, 2] > 0.2
    keep = ~tumble.still | up
    result = fit_tumble(tumble.accel[keep], "accel", 1.0, "g", t_s=tumble.t_s[keep])
    assert result.metrics["fit"]["static_only"]
    assert result.split["stillness"]["moving_fitted"] > 0
    holds_alone = fit_tumble(
        tumble.accel[tumble.still & up], "accel", 1.0, "g", TumbleOptions(static_only=False)
    )
    ils = fit_tumble(tumble.accel[keep], "accel", 1.0, "g", TumbleOptions(method="ils"))
    left = {
        name: distortion_left(truth, r.A, r.b)
        for name, r in {"weighted": result, "holds": holds_alone, "ils": ils}.items()
    }
    assert left["weighted"] < 0.5 * left["holds"], left
    assert left["weighted"] < 0.5 * left["ils"], left


def test_a_short_tumble_of_holds_gets_the_full_model_and_validates_near_the_oracle() -> None:
    # 20 s: about 14 training holds at 1% noise, one section each. A diagonal fit leaves the
    # misalignment (1.5x the oracle's validation); the full model through them does not.
    ours, oracle = [], []
    for seed in range(4):
        tumble = simulate_tumble(2000, seed=seed, scenario="motion", noise_fraction=0.01)
        result, truth = fit(tumble, "accel")
        assert result.metrics["fit"]["model"] == "ellipsoid"
        held = result.rows["validation"]
        held = held[tumble.still[held]]
        ours.append(np.linalg.norm(result.apply(tumble.accel[held]), axis=1) - 1)
        oracle.append(np.linalg.norm(tumble.accel[held] @ truth.A.T + truth.b, axis=1) - 1)
    rms = {
        name: np.sqrt(np.mean(np.concatenate(e) ** 2))
        for name, e in (("ours", ours), ("oracle", oracle))
    }
    assert rms["ours"] < 1.3 * rms["oracle"], rms


def test_poor_coverage_falls_back_with_a_reason() -> None:
    tumble = simulate_tumble(4000, seed=0)  # the course's 5% noise
    direction = tumble.mag_field / np.linalg.norm(tumble.mag_field, axis=1, keepdims=True)
    keep = direction[:, 2] > 0.3  # a cap of a third of the sphere
    result = fit_tumble(tumble.mag[keep], "mag", tumble.mag_truth.reference_magnitude, "uT")
    assert result.metrics["fit"]["model"] in ("diag", "sphere")
    assert any("fell back to fewer parameters" in w for w in result.warnings)
    assert result.metrics["fit"]["model_choice"]["model"] == result.metrics["fit"]["model"]


def short_capture(
    seed: int, seconds: float, sensor: str = "mag"
) -> tuple[np.ndarray, np.ndarray, SensorTruth]:
    """The first seconds of the simulated BNO055's tumble (1% noise): under half the sphere,
    in holds of 0.4 s joined by turns of 0.4 s."""
    steps, truth, _ = simulate_session(seed, {"tumble": seconds})
    data = steps["tumble"].data
    columns = slice(1, 4) if sensor == "accel" else slice(4, 7)
    return data[:, columns], data[:, 0], SensorTruth.from_dict(truth["sensors"][sensor])


def test_a_short_capture_keeps_the_full_ellipsoid_where_its_samples_fix_it() -> None:
    # 8 s turn 40% of the sphere; the diag model, which coverage alone would pick, leaves the
    # sensor's cross-axis terms uncorrected everywhere (a median 0.36% left against 1.19%)
    ours, diag, choices = [], [], []
    for seed in range(8):
        raw, t_s, truth = short_capture(seed, 8.0)
        F = truth.reference_magnitude
        result = fit_tumble(raw, "mag", F, "uT", t_s=t_s)
        assert result.coverage["sections_share"] < 0.5
        assert result.metrics["fit"]["model"] == "ellipsoid", result.warnings
        choices.append(result.metrics["fit"]["model_choice"])
        ours.append(distortion_left(truth, result.A, result.b))
        fixed = fit_tumble(raw, "mag", F, "uT", TumbleOptions(method="diag"), t_s=t_s)
        diag.append(distortion_left(truth, fixed.A, fixed.b))
    assert np.median(ours) < 0.5 * np.median(diag), (ours, diag)
    # each chosen so, where the start's coverage put it to the choice (not seed 2's: 50% there)
    assert [c and c["model"] for c in choices] == ["ellipsoid"] * 2 + [None] + ["ellipsoid"] * 5


@pytest.mark.parametrize(
    ("seed", "reason"),
    [(2, "correct all directions"), (3, "only to +-2.83% over all directions")],
)
def test_a_shorter_capture_fits_fewer_parameters_saying_why(seed: int, reason: str) -> None:
    # 4 s: a quarter of the sphere; the full ellipsoid is either loose where the samples never
    # reached, or no better there than the diag model
    raw, t_s, truth = short_capture(seed, 4.0)
    result = fit_tumble(raw, "mag", truth.reference_magnitude, "uT", t_s=t_s)
    assert result.metrics["fit"]["model"] == "diag"
    note = next(w for w in result.warnings if w.startswith("coverage"))
    assert reason in note, note
    assert note.endswith(
        "fitted the diag model instead; turn the sensor through the directions it missed for "
        "the full model"
    ), note
    errors = result.metrics["fit"]["model_choice"]["correction_std_error_pct"]
    assert errors["ellipsoid"] > errors["diag"]


def test_a_full_tumble_is_not_put_to_the_partial_choice() -> None:
    tumble = simulate_tumble(2000, seed=1, noise_fraction=0.01)
    result, _ = fit(tumble, "mag")
    assert result.metrics["fit"]["model_choice"] is None


def test_directions_only_the_held_out_blocks_visited_are_named_as_such() -> None:
    tumble = simulate_tumble(4000, seed=0, noise_fraction=0.01)
    direction = tumble.mag_field / np.linalg.norm(tumble.mag_field, axis=1, keepdims=True)
    cap = direction[:, 2] > 0.5
    split = split_samples(len(cap), 0.3)
    # the cap's samples recorded in the validation stretches only, the rest where they fall
    order = np.empty(len(cap), dtype=np.intp)
    order[split.validation] = np.concatenate([np.flatnonzero(cap), np.flatnonzero(~cap)])[
        : len(split.validation)
    ]
    order[split.train] = np.flatnonzero(~cap)[len(split.validation) - cap.sum() :]
    result = fit_tumble(tumble.mag[order], "mag", tumble.mag_truth.reference_magnitude, "uT")
    gap = result.coverage
    assert gap["gap_error_pct"] > 15 >= gap["recording_gap_error_pct"], gap
    assert any("held out for validation" in w for w in result.warnings), result.warnings
    assert not any("never visited" in w for w in result.warnings)

    thin = fit_tumble(tumble.mag[~cap], "mag", tumble.mag_truth.reference_magnitude, "uT")
    assert thin.coverage["recording_gap_error_pct"] > 15
    assert any("never visited" in w for w in thin.warnings), thin.warnings


def test_a_method_asked_for_on_a_cap_that_cannot_fix_its_centre_is_warned_of() -> None:
    tumble = simulate_tumble(4000, seed=0)
    direction = tumble.mag_field / np.linalg.norm(tumble.mag_field, axis=1, keepdims=True)
    F = tumble.mag_truth.reference_magnitude
    for method in ("ils", "li-griffiths"):
        result = fit_tumble(tumble.mag[direction[:, 2] > 0.6], "mag", F, "uT",
                            TumbleOptions(method=method))  # fmt: skip
        assert any(
            w.startswith("the samples fix its centre only to") and f"the {method} fit" in w
            for w in result.warnings
        ), result.warnings
        full = fit_tumble(tumble.mag, "mag", F, "uT", TumbleOptions(method=method))
        assert not any("centre" in w for w in full.warnings)


def test_few_still_orientations_fit_fewer_parameters() -> None:
    # 10 holds, 8 sections of them for training: too few for the holds alone to fix the full model
    tumble = simulate_tumble(1000, seed=3, scenario="motion", noise_fraction=0.01)
    result, _ = fit(tumble, "accel")
    assert result.metrics["fit"]["static_only"]
    assert result.metrics["fit"]["model"] in ("diag", "sphere")
    choice = result.metrics["fit"]["model_choice"]
    assert choice["model"] == result.metrics["fit"]["model"]
    assert choice["still_orientations"] < SETTLED_HOLDS


def test_a_short_accelerometer_capture_keeps_the_model_its_holds_and_turns_fix() -> None:
    # 8 s, 5 to 11 holds: a full ellipsoid through them and the turns' weighted samples is fixed
    # only to about 3% where they never reached, and not kept; a fixed count of holds per model
    # kept it from 9 (a median 5.1% left over these seeds, the worst 17.6%)
    left, loose_seeds = [], []
    for seed in range(8):
        raw, t_s, truth = short_capture(seed, 8.0, "accel")
        result = fit_tumble(raw, "accel", 1.0, "g", t_s=t_s)
        choice = result.metrics["fit"]["model_choice"]
        assert choice["still_orientations"] < SETTLED_HOLDS
        loose = (choice["correction_std_error_pct"].get("ellipsoid") or 0) > choice["limit_pct"]
        if loose:
            loose_seeds.append(seed)
            assert result.metrics["fit"]["model"] != "ellipsoid"
            note = next(w for w in result.warnings if "distinct still orientations" in w)
            assert "the ellipsoid model's correction only to" in note, note
            assert f"fitted the {choice['model']} model instead; hold the sensor still" in note
        left.append(100 * distortion_left(truth, result.A, result.b))
    assert np.median(left) < 2.5, left  # measured 1.89
    assert max(left) < 8, left  # measured 5.95
    assert len(loose_seeds) >= 3, loose_seeds  # 0, 1, 3, 5 and 7


def held_in(directions: np.ndarray, seed: int = 0) -> np.ndarray:
    """An accelerometer (g) held still for 0.5 s at each of `directions` in turn (0.5% noise),
    turned 0.3 s from one to the next with a push of up to 0.3 g an axis: 100 Hz."""
    rng = np.random.default_rng(seed)
    rows = []
    for here, there in zip(directions, np.roll(directions, -1, axis=0), strict=True):
        rows.append(here + 0.005 * rng.normal(size=(50, 3)))
        s = np.linspace(0, 1, 30)[:, None]
        path = (1 - s) * here + s * there
        rows.append(path / np.linalg.norm(path, axis=1, keepdims=True) + 0.3 * np.sin(np.pi * s))
    return np.vstack(rows)


def test_the_live_count_of_holds_is_the_places_held_and_the_fits_own() -> None:
    directions = fibonacci_sphere(12)
    raw = held_in(directions)
    every = TumbleOptions(holdout=0.0)
    held = len(np.unique(section_of(directions)))  # 12: each in a section of its own
    assert live_holds(raw, 100.0, every) == held
    result = fit_tumble(raw, "accel", 1.0, "g", every, t_s=np.arange(len(raw)) / 100)
    assert result.split["stillness"]["orientations"] == held
    # under SETTLED_HOLDS: the models are put to the choice, which says how many places it had
    assert result.metrics["fit"]["model_choice"]["still_orientations"] == held
    # under the default split, the count of the part it trains on
    for seed in range(3):
        raw, t_s, _ = short_capture(seed, 8.0, "accel")
        fitted = fit_tumble(raw, "accel", 1.0, "g", t_s=t_s)
        assert live_holds(raw, 100.0) == fitted.split["stillness"]["orientations"]


def test_a_full_accelerometer_tumble_rests_on_its_holds() -> None:
    steps, _, _ = simulate_session(0)
    data = steps["tumble"].data
    result = fit_tumble(data[:, 1:4], "accel", 1.0, "g", t_s=data[:, 0])
    assert result.split["stillness"]["orientations"] >= SETTLED_HOLDS
    assert result.metrics["fit"]["model"] == "ellipsoid"
    assert result.metrics["fit"]["model_choice"] is None


def test_degenerate_tumbles_are_refused() -> None:
    tumble = simulate_tumble(2000, seed=0)
    one_sided = tumble.accel[tumble.accel_field[:, 2] > 0.97]
    with pytest.raises(DegenerateDataError, match=r"one-sided|flat|no plausible"):
        fit_tumble(one_sided, "accel", 1.0, "g")
    flat = tumble.accel[np.abs(tumble.accel_field[:, 2]) < 0.02]
    with pytest.raises(DegenerateDataError, match="flat"):
        fit_tumble(flat, "accel", 1.0, "g")
    with pytest.raises(TooFewSamplesError):
        fit_tumble(tumble.accel[:5], "accel", 1.0, "g")
    broken = tumble.accel.copy()
    broken[7, 1] = np.nan
    with pytest.raises(BadSamplesError, match="row 7"):
        fit_tumble(broken, "accel", 1.0, "g")


def test_a_map_that_shrinks_every_sample_onto_one_point_is_implausible() -> None:
    # |A x + b| - 1 -> 0 as A -> 0 with |b| = 1: a vanishing residual, and no calibration
    raw = simulate_tumble(500, seed=2).accel
    assert plausibility_problem(sphere_fit(raw), raw) is None
    collapsed = UnitSphereMap(A=1e-12 * np.eye(3), b=np.array([0.0, 0.6, 0.8]))
    assert np.allclose(np.linalg.norm(raw @ collapsed.A.T + collapsed.b, axis=1), 1)
    problem = plausibility_problem(collapsed, raw)
    assert problem is not None
    assert "samples' spread" in problem
