"""The dip check between a tumble's two sensors: a magnetometer mounted turned is named."""

import numpy as np
import pytest

from tumblecal.algorithms.metrics import DIP_SPREAD_LIMIT_DEG, axes_check, dip_angles_deg
from tumblecal.algorithms.simulate import simulate_tumble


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
