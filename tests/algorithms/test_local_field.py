"""The World Magnetic Model's field where a tumble was made: it sizes the magnetometer, and the
tumble's dip between gravity and field is held against its inclination."""

import datetime
import re

import numpy as np
import pytest

from tumblecal.algorithms.ellipsoid import map_size
from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.local_field import (
    DIP_TOLERANCE_DEG,
    STRENGTH_TOLERANCE,
    LocalField,
    decimal_year,
    dip_check,
    local_field,
    strength_warning,
)
from tumblecal.algorithms.session.raw import RawTable
from tumblecal.algorithms.simulate import COURSE_FIELD_UT, simulate_session
from tumblecal.algorithms.steps import StepOptions, fit_step

# NOAA's published test values of the WMMHR2025 (WMMHR2025_TEST_VALUES.txt): decimal year,
# altitude km, latitude, longitude, then declination and inclination (deg) and F (nT)
NOAA_TEST_VALUES = [
    (2025.0, 65, 43, 93, 0.51, 64.11, 55655.411699),
    (2025.0, 51, -33, 109, -5.50, -67.44, 57028.037423),
    (2026.5, 14, 0, 80, -3.15, -17.08, 41253.327594),
    (2027.5, 0, -13, -59, -17.36, -15.19, 23219.401813),
]


@pytest.mark.parametrize(("year", "km", "north", "east", "D", "I", "F"), NOAA_TEST_VALUES)
def test_the_field_is_noaas_at_its_test_points(year, km, north, east, D, I, F) -> None:
    field = local_field(north, east, km * 1000.0, year)  # the altitude is in metres
    assert field.model == "WMMHR-2025"
    assert field.total_ut == pytest.approx(F / 1000, abs=1e-6)
    assert field.inclination_deg == pytest.approx(I, abs=0.006)  # published to 0.01 deg
    assert field.declination_deg == pytest.approx(D, abs=0.006)


def test_a_place_or_date_the_model_does_not_hold_is_refused() -> None:
    for north, east, metres in ((91, 0, 0), (0, -181, 0), (0, 0, -2000), (0, 0, 9e5)):
        with pytest.raises(CalibrationError):
            local_field(north, east, metres, 2026.0)
    with pytest.raises(CalibrationError, match=r"holds from 2025 to 2030, not in 2031\.00"):
        local_field(52.2, 0.12, 0, 2031.0)
    # a longitude east of 180 is the same place west
    assert local_field(0, 280, 0, 2026.0) == local_field(0, -80, 0, 2026.0)


def test_decimal_years() -> None:
    utc = datetime.UTC
    assert decimal_year(datetime.datetime(2026, 1, 1, tzinfo=utc)) == 2026.0
    assert decimal_year(datetime.datetime(2026, 7, 2, 12, tzinfo=utc)) == 2026.5  # 182.5 / 365
    assert decimal_year(datetime.datetime(2028, 7, 2, tzinfo=utc)) == 2028.5  # 183 / 366


def field_of(total_ut: float, inclination_deg: float) -> LocalField:
    return LocalField(10.0, 20.0, 0.0, 2026.0, total_ut, inclination_deg, 1.0, "WMMHR-2025")


def test_the_strength_is_warned_of_past_its_tolerance() -> None:
    field = field_of(50.0, 60.0)
    assert strength_warning(field, 50.0 * (1 + STRENGTH_TOLERANCE) - 1e-9, 16) is None
    assert strength_warning(field, 50.0 * (1 - STRENGTH_TOLERANCE) + 1e-9, 16) is None
    weak = strength_warning(field, 40.0, 16)
    assert weak is not None
    assert "reads 40.0 uT at 16 counts per uT" in weak
    assert "gives 50.0 uT at 10 N, 20 E, 0 m (-20%, past 15%)" in weak


def test_the_dip_is_held_against_the_inclination() -> None:
    """At rest an accelerometer reads up, so the angle to a field dipping 60 deg below the
    horizontal is 150 deg."""
    field = field_of(50.0, 60.0)
    assert field.dip_deg == 150.0
    check = dip_check(field, np.array([148.0, 149.0, 152.0, 170.0]))  # a disturbed sample
    assert check["dip_median_deg"] == 150.5
    assert check["difference_deg"] == 0.5
    assert "warning" not in check
    off = dip_check(field, np.full(5, 150.0 - DIP_TOLERANCE_DEG - 0.1))
    assert off["difference_deg"] == pytest.approx(-5.1)
    assert "reads 144.9 deg, where the WMMHR-2025's inclination of 60.0 deg" in off["warning"]


def test_a_simulated_session_is_sized_to_the_model_and_its_dip_checked() -> None:
    """The simulator's field, [22.77, 5.33, 41.51] uT in a frame whose z is up, points 60.6
    deg above the horizontal: a southern place's. At 16 counts per uT its sensor reads it
    at the truth's field over its gain."""
    steps, truth, _ = simulate_session(0)
    recording, mag = steps["tumble"], truth["sensors"]["mag"]
    read = mag["reference_magnitude"] / (map_size(np.array(mag["A"])) * 16)
    horizontal = np.hypot(*COURSE_FIELD_UT[:2])
    inclination = -np.degrees(np.arctan2(COURSE_FIELD_UT[2], horizontal))
    table = RawTable(recording.columns, recording.data)
    for total, inclination_deg, strength, dip in (
        (read * 1.1, inclination, False, False),  # 10% off, a sensor's gain and a bench
        (read / 1.25, inclination, True, False),
        (read, -inclination, False, True),  # a northern place's dip
    ):
        field = field_of(total, inclination_deg)
        options = StepOptions(local_field=field.to_dict())
        fit = fit_step("tumble", table, options)
        calibration = fit.calibrations["mag"]
        assert calibration.reference_magnitude == total
        assert calibration.details["local_field"] == field.to_dict()
        corrected = calibration.apply(table.get("mx", "my", "mz"))
        assert np.median(np.linalg.norm(corrected, axis=1)) == pytest.approx(total, rel=0.01)
        warned = [w for w in calibration.warnings if "WMMHR-2025 gives" in w]
        assert bool(warned) == strength
        if strength:
            said = re.search(r"reads ([\d.]+) uT at 16 counts per uT", warned[0])
            assert said is not None
            assert float(said.group(1)) == pytest.approx(read, rel=0.005)  # the fit's reading
            assert "(+25%, past 15%)" in warned[0]
        check = fit.cross_checks["field_model"]
        assert check["expected_dip_deg"] == pytest.approx(90 + inclination_deg)
        assert ("warning" in check) == dip
        if not dip:
            assert abs(check["difference_deg"]) < 0.5  # the truth's dip, measured
    # a field given with the fit's options sizes it, and the model then only checks the dip
    given = StepOptions(reference={"mag": 47.0}, local_field=field_of(30.0, inclination).to_dict())
    fit = fit_step("tumble", table, given)
    assert fit.calibrations["mag"].reference_magnitude == 47.0
    assert "local_field" not in fit.calibrations["mag"].details
    assert "field_model" in fit.cross_checks
