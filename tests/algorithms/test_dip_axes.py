"""The dip check between a tumble's two sensors: a magnetometer mounted turned is named."""

import numpy as np
import pytest

from tumblecal.algorithms.axes import axes_matrix, canonical_axes
from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.metrics import DIP_SPREAD_LIMIT_DEG, axes_check, dip_angles_deg
from tumblecal.algorithms.session.raw import RawTable
from tumblecal.algorithms.simulate import simulate_tumble
from tumblecal.algorithms.steps import StepOptions, fit_step

COLUMNS = ("t_s", "ax", "ay", "az", "mx", "my", "mz")


def true_fields(seed: int = 3, scenario: str = "full") -> tuple[np.ndarray, np.ndarray]:
    """Gravity (g) and field (uT) at the still samples of a simulated tumble, with 1% noise."""
    tumble = simulate_tumble(3000, seed=seed, scenario=scenario)
    rng = np.random.default_rng(seed)
    accel, mag = tumble.accel_field[tumble.still], tumble.mag_field[tumble.still]
    noisy = [
        v + 0.01 * np.linalg.norm(v, axis=1).mean() * rng.normal(size=v.shape) for v in (accel, mag)
    ]
    return noisy[0], noisy[1]


def test_sensors_sharing_their_axes_pass() -> None:
    assert axes_check(*true_fields()) is None


def test_a_tenth_of_samples_disturbed_by_iron_is_no_fault_of_the_axes() -> None:
    accel, mag = true_fields(seed=1, scenario="outliers")
    assert dip_angles_deg(accel, mag).std() > 9  # the disturbed samples' dips stray far
    assert axes_check(accel, mag) is None


@pytest.mark.parametrize(
    ("logged_as", "name"),
    [
        # as logged, each column is this signed column of the field in the accelerometer's axes
        (((0, 1), (1, -1), (2, -1)), "x, -y, -z"),  # ICM-20948: AK09916's y and z reversed
        (((1, 1), (0, 1), (2, -1)), "y, x, -z"),  # MPU-9250: AK8963's x and y swapped, z reversed
    ],
)
def test_a_magnetometer_mounted_turned_is_named_with_the_axes_that_undo_it(
    logged_as: tuple[tuple[int, int], ...], name: str
) -> None:
    accel, mag = true_fields()
    logged = np.column_stack([sign * mag[:, axis] for axis, sign in logged_as])
    check = axes_check(accel, logged)
    assert check is not None
    assert check["dip_spread_deg"] > DIP_SPREAD_LIMIT_DEG
    assert check["mag_axes"] == name
    assert check["dip_spread_deg_so"] < 1.0  # the noise alone
    assert f"read as ({name})" in check["warning"]
    # read so, the field is the accelerometer's again
    axes = [("xyz".index(part[-1]), -1 if part.startswith("-") else 1) for part in name.split(", ")]
    undone = np.column_stack([sign * logged[:, axis] for axis, sign in axes])
    np.testing.assert_array_equal(undone, mag)


def test_rows_of_different_moments_are_said_with_no_axes_named() -> None:
    accel, mag = true_fields()
    shuffled = mag[np.random.default_rng(0).permutation(len(mag))]
    check = axes_check(accel, shuffled)
    assert check is not None
    assert "mag_axes" not in check
    assert "not of the same moments" in check["warning"]


def test_axes_are_read_as_the_signed_permutation_they_name() -> None:
    np.testing.assert_array_equal(axes_matrix("y,x,-z"), [[0, 1, 0], [1, 0, 0], [0, 0, -1]])
    assert canonical_axes("+Y, x,-z") == "y, x, -z"
    for wrong in ("x,y", "x,x,z", "x,--y,z", "x,y,w"):
        with pytest.raises(CalibrationError, match="each of x, y and z once"):
            axes_matrix(wrong)


@pytest.mark.parametrize(
    ("logged_as", "name"),
    [
        (((0, 1), (1, -1), (2, -1)), "x, -y, -z"),  # ICM-20948: y and z reversed
        (((1, 1), (2, 1), (0, 1)), "z, x, y"),  # turned a third about the diagonal: no mirror
    ],
)
def test_a_magnetometer_mounted_turned_is_calibrated_into_the_accelerometers_axes(
    logged_as: tuple[tuple[int, int], ...], name: str
) -> None:
    tumble = simulate_tumble(3000, seed=3, noise_fraction=0.01, counts_per_g=1000, counts_per_ut=16)
    logged = np.column_stack([sign * tumble.mag[:, axis] for axis, sign in logged_as])
    rows = RawTable(COLUMNS, np.column_stack([tumble.t_s, tumble.accel, logged]))
    own = fit_step("tumble", rows, StepOptions())
    assert own.cross_checks["axes"]["mag_axes"] == name
    turned = fit_step("tumble", rows, StepOptions(mag_axes=name))
    assert "axes" not in turned.cross_checks
    assert turned.cross_checks["dip_train"]["dip_std_deg"] < 2
    mag, was = turned.calibrations["mag"], own.calibrations["mag"]
    P = axes_matrix(name)
    np.testing.assert_allclose(mag.A, P @ was.A)
    np.testing.assert_allclose(mag.b, P @ was.b)
    errors, were = (c.metrics["fit"]["parameter_std_errors"] for c in (mag, was))
    np.testing.assert_allclose(errors["A"], np.abs(P) @ np.array(were["A"]))
    assert mag.metrics["train"] == was.metrics["train"]  # norms: every metric as it was

    # corrected, the field points as the truth's in the accelerometer's axes; as logged, not
    def off_deg(calibration) -> float:
        corrected, truth = calibration.apply(logged), tumble.mag_field
        cosine = np.sum(corrected * truth, axis=1) / (
            np.linalg.norm(corrected, axis=1) * np.linalg.norm(truth, axis=1)
        )
        return float(np.degrees(np.arccos(np.clip(cosine, -1, 1))).mean())

    assert off_deg(mag) < 3 < 60 < off_deg(was)


def test_a_turn_given_wrong_is_named_whole_from_the_magnetometers_own_axes() -> None:
    tumble = simulate_tumble(3000, seed=3, noise_fraction=0.01, counts_per_g=1000, counts_per_ut=16)
    logged = tumble.mag * [1, -1, -1]  # an ICM-20948's: y and z reversed
    rows = RawTable(COLUMNS, np.column_stack([tumble.t_s, tumble.accel, logged]))
    wrong = fit_step("tumble", rows, StepOptions(mag_axes="y, x, -z"))  # the MPU-9250's turn
    check = wrong.cross_checks["axes"]
    assert check["mag_axes"] == "x, -y, -z"  # not the turn left after "y, x, -z"
    assert "read as (y, x, -z), as asked" in check["warning"]
    assert check["warning"].endswith("--mag-axes x,-y,-z")
    right = fit_step("tumble", rows, StepOptions(mag_axes=check["mag_axes"]))
    assert "axes" not in right.cross_checks
    assert right.cross_checks["dip_train"]["dip_std_deg"] < 2
    # turning back to its own axes is named too
    needless = fit_step(
        "tumble",
        RawTable(COLUMNS, np.column_stack([tumble.t_s, tumble.accel, tumble.mag])),
        StepOptions(mag_axes="x, -y, -z"),
    )
    assert needless.cross_checks["axes"]["mag_axes"] == "x, y, z"
