"""A log whose counts are not the step's nominal sensitivity is said, with the counts it has.

The course's simulator counts as an ICM-20948 does (16383.5 per g, 1 / 0.15 per uT); these
tumbles count as a BNO055 (1000, 16), then are scaled to another sensor's counts."""

import re

import numpy as np
import pytest

from tumblecal.algorithms.ellipsoid import map_size
from tumblecal.algorithms.session.raw import RawTable
from tumblecal.algorithms.simulate import COURSE_FIELD_UT, simulate_session, simulate_tumble
from tumblecal.algorithms.steps import StepOptions, fit_step

COLUMNS = ("t_s", "ax", "ay", "az", "mx", "my", "mz")
TUMBLE = simulate_tumble(3000, seed=5, noise_fraction=0.01, counts_per_g=1000, counts_per_ut=16)


def tumble_fit(accel_scale: float = 1.0, mag_scale: float = 1.0, **options: object) -> dict:
    """The tumble step's warnings per sensor, on a simulated BNO055 tumble whose counts are
    scaled as another sensor's would be (its step read at the BNO055's 1000 and 16)."""
    rows = np.column_stack([TUMBLE.t_s, TUMBLE.accel * accel_scale, TUMBLE.mag * mag_scale])
    fit = fit_step("tumble", RawTable(COLUMNS, rows), StepOptions(**options))  # type: ignore[arg-type]
    return {sensor: c.warnings for sensor, c in fit.calibrations.items()}


def sensitivity(warnings: tuple[str, ...]) -> list[str]:
    return [w for w in warnings if "gravity reads" in w or "outside the Earth's" in w]


def test_a_bno055s_own_counts_pass() -> None:
    warnings = tumble_fit()
    assert sensitivity(warnings["accel"]) == sensitivity(warnings["mag"]) == []


def test_an_icm_20948s_counts_are_named_with_the_sensitivity_they_have() -> None:
    # 16384 counts per g, 1 / 0.15 counts per uT: as Magneto's ICM-20948 logs
    warnings = tumble_fit(accel_scale=16.384, mag_scale=(1 / 0.15) / 16)
    (accel,) = sensitivity(warnings["accel"])
    # the sensor's own gain, |det D|^(1/3) (the course's distortion), comes with the counts
    gain = float(np.cbrt(abs(np.linalg.det(TUMBLE.accel_truth.D))))
    assert f"gravity reads {16.384 * gain:.3g} g at 1000 counts per g" in accel
    stated = int(accel.split("--units accel=")[1].split(" ")[0])
    assert stated == pytest.approx(16384 * gain, rel=0.01)
    (mag,) = sensitivity(warnings["mag"])
    gain = float(np.cbrt(abs(np.linalg.det(TUMBLE.mag_truth.D))))
    field = np.linalg.norm(COURSE_FIELD_UT) * gain * (1 / 0.15) / 16  # as 16 counts per uT read
    assert mag.startswith("the field reads ")
    assert " uT at 16 counts per uT, outside the Earth's 22 to 67 uT" in mag
    assert float(mag.split()[3]) == pytest.approx(field, rel=0.02)


def test_a_stated_field_or_sensitivity_is_taken_as_given() -> None:
    scales = {"accel_scale": 16.384, "mag_scale": (1 / 0.15) / 16}
    told = tumble_fit(**scales, counts_per_unit={"accel": 16384, "mag": 1 / 0.15})
    assert sensitivity(told["accel"]) == sensitivity(told["mag"]) == []
    referenced = tumble_fit(**scales, reference={"mag": 48.0, "accel": 1.0})
    assert sensitivity(referenced["mag"]) == []


@pytest.mark.parametrize(
    ("accel_per_g", "accel_unit", "mag_per_ut", "mag_unit"),
    [(9.80665, "m/s^2", 1.0, "uT"), (1.0, "g", 0.01, "gauss")],
)
def test_a_log_of_physical_values_is_named_with_the_counts_that_read_it(
    accel_per_g: float, accel_unit: str, mag_per_ut: float, mag_unit: str
) -> None:
    # a sketch that prints the values in m/s^2 and uT, or g and mG, read as the BNO055's counts
    gain = float(np.cbrt(abs(np.linalg.det(TUMBLE.accel_truth.D))))
    warnings = tumble_fit(accel_scale=accel_per_g / 1000, mag_scale=mag_per_ut / 16)
    (accel,) = sensitivity(warnings["accel"])
    assert f"about {accel_per_g * gain:.3g} per g, as a log in {accel_unit} reads" in accel
    assert accel.endswith(f"--units accel={accel_per_g:g} (capture, import, replay) or fit "
                          f"--counts-per-unit {accel_per_g:g}")  # fmt: skip
    (mag,) = sensitivity(warnings["mag"])
    gain = float(np.cbrt(abs(np.linalg.det(TUMBLE.mag_truth.D))))
    field = np.linalg.norm(COURSE_FIELD_UT) * gain  # the field in uT, as the log's unit reads it
    read = re.search(
        rf"at {mag_per_ut:g} per uT, as a log in {mag_unit} reads, it is (\S+) uT", mag
    )
    assert read is not None, mag
    assert float(read[1]) == pytest.approx(field, rel=0.01)
    assert mag.endswith(
        f"--units mag={mag_per_ut:g} (capture, import, replay) or fit --counts-per-unit "
        f"{mag_per_ut:g}"
    )
    # the counts named read it: nothing more is said
    told = tumble_fit(
        accel_scale=accel_per_g / 1000,
        mag_scale=mag_per_ut / 16,
        counts_per_unit={"accel": accel_per_g, "mag": mag_per_ut},
    )
    assert sensitivity(told["accel"]) == sensitivity(told["mag"]) == []


def test_a_magnetometers_field_is_read_off_its_fit_however_the_samples_fall() -> None:
    """Unstated, the field is the fitted ellipsoid's size at 16 counts per uT: the truth's
    field through the sensor's own gain. A median radius about the samples' median read the
    first 8 s of this tumble 14.7% low, and the whole 40 s 2.7% low; the fit, 0.24% and 0.04%
    off, at 1% noise."""
    steps, truth, _ = simulate_session(0)
    recording, mag = steps["tumble"], truth["sensors"]["mag"]
    expected = mag["reference_magnitude"] / (map_size(np.array(mag["A"])) * 16)
    for rows in (800, len(recording.data)):
        table = RawTable(recording.columns, recording.data[:rows])
        fit = fit_step("tumble", table, StepOptions())
        assert fit.calibrations["mag"].reference_magnitude == pytest.approx(expected, rel=0.005)
