"""Coverage of the sphere: MotionCal's gap error, ArduPilot's 80 sections, and the running
coverage a live capture shows."""

import warnings

import numpy as np
import pytest

from tumblecal.algorithms.coverage import (
    RunningCoverage,
    coverage_summary,
    fixed_centre,
    gap_error_pct,
    motioncal_quality,
    region_centres,
    region_of,
    unit_directions,
)
from tumblecal.algorithms.live_quality import live_quality
from tumblecal.algorithms.metrics import norm_metrics
from tumblecal.algorithms.simulate import simulate_tumble
from tumblecal.algorithms.thinned import MAX_KEPT


def test_hand_made_directions() -> None:
    axes = np.vstack([np.eye(3), -np.eye(3)])  # six directions: six sections of 80
    summary = coverage_summary(axes)
    assert summary["sections_visited"] == 6
    assert summary["sections_share"] == 6 / 80
    everywhere = unit_directions(np.random.default_rng(0).normal(size=(20_000, 3)))
    assert coverage_summary(everywhere)["sections_share"] == 1.0
    assert coverage_summary(everywhere)["gap_error_pct"] == 0.0
    # MotionCal's 100 regions: one region's worth of directions leaves 99 empty
    north = unit_directions(np.array([[0.01, 0.0, 1.0]] * 10))
    assert coverage_summary(north)["gap_error_pct"] == 99.0


def test_motioncal_regions() -> None:
    # MotionCal's numbering: the caps beyond latitude 78.52 deg, then 15, 34, 34 and 15 regions
    # of longitude, counted from longitude -180 deg (its atan2(y, x) + pi)
    points = np.array([[0, 0, 1], [0, 0, -1], [-1, -1e-9, 0.5], [-1, -1e-9, -0.5], [1, 0, 1.5]])
    assert region_of(points).tolist() == [0, 99, 16, 50, 1 + 7]
    assert region_of(np.array([[np.cos(0.74), 0, np.sin(0.74)]]))[0] == 16 + 17  # 42.4 deg: tropic
    assert region_of(np.array([[np.cos(0.75), 0, np.sin(0.75)]]))[0] == 1 + 7  # 43.0: temperate
    # MotionCal's sphere_region, transcribed with its latitude tests and float constants
    many = np.random.default_rng(3).normal(size=(1_000_000, 3))
    latitude = np.pi / 2 - np.arctan2(np.hypot(many[:, 0], many[:, 1]), many[:, 2])
    longitude = np.arctan2(many[:, 1], many[:, 0]) + np.pi

    def sector(regions: int) -> np.ndarray:
        return np.clip(np.floor(longitude * regions / (2 * np.pi)).astype(int), 0, regions - 1)

    theirs = np.where(latitude >= 0, 16, 50) + sector(34)
    theirs = np.where(abs(latitude) > 0.74776, np.where(latitude > 0, 1, 84) + sector(15), theirs)
    theirs = np.where(latitude > 1.37046, 0, np.where(latitude < -1.37046, 99, theirs))
    # its constants are the equal-area edges (z = 0.98, 0.68) rounded to 5 decimals: only samples
    # within that rounding of an edge may land on the other side
    differ = region_of(many) != theirs
    edges = np.arcsin([0.98, 0.68, -0.68, -0.98])
    assert np.all(np.min(np.abs(latitude[differ, None] - edges), axis=1) < 1e-5)
    assert differ.sum() < 20
    centres = region_centres()
    assert region_of(centres).tolist() == list(range(100))  # each centre in its own region
    np.testing.assert_allclose(centres.sum(axis=0), 0, atol=1e-12)
    # equal areas: a million random directions put 1% in each, to within 4 sigma
    np.testing.assert_allclose(np.bincount(region_of(many)), 10_000, atol=400)
    assert gap_error_pct(centres) == pytest.approx(20.0)  # a sample each: 100 x 0.2
    assert gap_error_pct(np.vstack([centres] * 3)) == 0.0


def test_wobble_is_the_offset_of_the_regions_means() -> None:
    centres = region_centres()
    offset = np.array([0.3, -0.6, 0.15])  # too small to move a centre out of its region
    moved = 10 * centres + offset
    radius = np.linalg.norm(moved, axis=1).mean()
    wobble = motioncal_quality(moved)["wobble_pct"]
    assert wobble == pytest.approx(100 * np.linalg.norm(offset) / radius, rel=1e-12)
    assert motioncal_quality(10 * centres)["wobble_pct"] == pytest.approx(0.0, abs=1e-12)
    # a full, centred tumble wobbles little; 3% off centre, its samples sort into regions by
    # their shifted directions, and each region's mean moves by (o . c) c: a third of 3% in all
    field = unit_directions(np.random.default_rng(4).normal(size=(50_000, 3)))
    metrics = norm_metrics(field, 1.0)
    assert metrics["wobble_pct"] < 0.3
    assert metrics["magnitude_variance_pct"] == pytest.approx(0.0, abs=1e-12)
    off_centre = field + np.array([0.03, 0.0, 0.0])
    assert norm_metrics(off_centre, 1.0)["wobble_pct"] == pytest.approx(1.0, abs=0.2)


def test_running_coverage_fills_in_and_shrugs_off_a_glitch() -> None:
    mag = simulate_tumble(3000, seed=1, noise_fraction=0.01).mag.astype(float)
    mag[100] *= 10  # one garbled reading, far outside the sphere
    running = RunningCoverage()
    shares = []
    for block in np.array_split(mag, 150):  # as a capture's blocks arrive
        if running.add(block):
            shares.append(running.summary["sections_share"])
    assert 0 < 150 - len(shares) <= 5  # a few blocks to fix a centre, then every block counts
    assert shares[0] < 0.5  # the first samples point a few ways only
    assert shares[-1] == 1.0  # a full tumble, centred by its fit and not by its extremes
    assert running.summary["gap_error_pct"] < 2
    assert running.region_counts.sum() == running.section_counts.sum() == len(mag)
    assert not running.add(np.empty((0, 3)))


def test_a_sensor_lying_still_covers_nothing_until_it_turns() -> None:
    """About the middle of a rest's blob of noise its samples point every way: a sensor left on
    the bench would fill the map. No fit fixes a centre there, so nothing is counted; once the
    sensor turns, every sample is, the rest's too, about the tumble's centre."""
    rng = np.random.default_rng(3)
    centre = np.array([30.0, -20.0, 10.0])
    rest = np.round(centre + np.array([0.0, 0.0, 500.0]) + 2 * rng.normal(size=(3000, 3)))
    running = RunningCoverage(grid=(5, 24))
    for block in np.array_split(rest, 300):
        assert not running.add(block)
    assert running.summary == {}
    assert running.grid_counts.sum() == 0
    tumble = simulate_tumble(3000, seed=1, noise_fraction=0.01).mag.astype(float)
    sphere = 500 * unit_directions(tumble - tumble.mean(axis=0)) + centre
    sphere += 2 * rng.normal(size=sphere.shape)
    for block in np.array_split(sphere, 300):
        running.add(block)
    assert running.summary["sections_share"] == 1.0
    assert running.region_counts.sum() == running.grid_counts.sum() == 6000
    assert running.grid_counts.reshape(5, 24)[0].sum() >= 3000  # the rest, pointing up


def test_a_sensor_turned_along_one_line_fixes_no_centre_and_divides_by_no_zero() -> None:
    """A magnetometer stepping along one axis (as a script counting in one column does): its
    sphere fit centres on the middle sample, which points nowhere; no centre is fixed, and no
    NaN is made on the way."""
    line = np.array([[20.0, k, -40.0] for k in range(21)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert fixed_centre(line) is None
        assert not RunningCoverage().add(line)


def test_a_long_capture_forgets_no_direction_it_swept() -> None:
    """A quick sweep over the sphere, then a minute and more at rest: the capture is thinned
    for the live fit, and its coverage stays that of every sample."""
    rng = np.random.default_rng(8)
    k = np.arange(300)  # three samples a region, pole to pole: gaps count
    z = 1 - 2 * (k + 0.5) / len(k)
    sweep = np.column_stack(
        [np.sqrt(1 - z**2) * np.cos(2.4 * k), np.sqrt(1 - z**2) * np.sin(2.4 * k), z]
    )
    centre = np.array([30.0, -20.0, 10.0])
    directions = np.vstack([sweep, np.tile([0.0, 0.0, 1.0], (3 * MAX_KEPT, 1))])
    raw = 500 * directions + centre + rng.normal(size=directions.shape)
    running = RunningCoverage(grid=(5, 24))
    for block in np.array_split(raw, len(raw) // 5):
        running.add(block)
    assert len(running.samples) < len(raw)  # thinned
    every = coverage_summary(directions)
    assert running.summary["sections_visited"] == every["sections_visited"]
    assert running.summary["gap_error_pct"] == pytest.approx(every["gap_error_pct"], abs=0.05)
    assert every["gap_error_pct"] < 1  # the thinned samples alone read 44%
    assert running.region_counts.sum() == running.grid_counts.sum() == len(raw)


def fit_error_pct(mag: np.ndarray) -> float:
    quality = live_quality(mag)
    assert quality is not None
    return quality.fit_error_pct


def test_the_live_fit_error_is_the_noise_and_not_a_glitch() -> None:
    mag = simulate_tumble(3000, seed=1, noise_fraction=0.01).mag.astype(float)
    assert 0.8 < fit_error_pct(mag) < 1.2  # 1% per axis: 1% along the radius
    mag[100] *= 10
    assert 0.8 < fit_error_pct(mag) < 1.2
    assert live_quality(mag[:20]) is None  # too few to fix an ellipsoid


def test_the_live_drift_sees_a_field_that_changed_halfway() -> None:
    tumble = simulate_tumble(3000, seed=1, noise_fraction=0.01)
    mag = tumble.mag.astype(float)
    steady = live_quality(mag)
    assert steady is not None
    assert steady.drift_pct is not None
    assert abs(steady.drift_pct) < 0.5
    assert not steady.drifting
    mag[1500:] = tumble.mag_truth.changed(mag[1500:], 0.92)
    changed = live_quality(mag)
    assert changed is not None
    assert changed.drift_pct == pytest.approx(-8.0, abs=1.0)
    assert changed.drifting


def test_the_live_drift_sees_an_offset_that_moved_halfway() -> None:
    tumble = simulate_tumble(3000, seed=1, noise_fraction=0.01)
    mag = tumble.mag.astype(float)
    truth = tumble.mag_truth
    mag[1500:] = truth.changed(mag[1500:], shift=[0.0, 0.0, 0.06 * truth.reference_magnitude])
    quality = live_quality(mag)
    assert quality is not None
    assert quality.offset_shift_pct == pytest.approx(6.0, abs=1.0)
    assert quality.offset_moving
    assert not quality.drifting
