"""The Earth's field where a tumble was recorded, from the World Magnetic Model.

A tumble fixes a magnetometer's correction up to its size; the field it is sized to is the
place's. NOAA and BGS's high-resolution model WMMHR2025 [1] (core and crustal field, 2025.0 to
2030.0) gives that field's strength and inclination for a latitude, longitude, altitude and
date. Sized to its strength, the corrected readings are in true uT; and the angle between
gravity and the field, the same at every orientation in one place, can be held against its
inclination, which no fit of one sensor alone can check.

.. [1] NOAA NCEI and BGS, The World Magnetic Model High Resolution 2025, computed by pygeomag.
"""

import datetime
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.tables import SENSOR_COLUMNS

MODEL_FILE = "wmm/WMMHR_2025.COF"  # as pygeomag ships it
ALTITUDE_M = (-1_000.0, 850_000.0)  # the model's range, from 1 km below the ellipsoid


@dataclass(frozen=True)
class LocalField:
    """The model's field at one place and date, as a fit records it."""

    latitude_deg: float
    longitude_deg: float
    altitude_m: float
    year: float  # decimal year
    total_ut: float
    inclination_deg: float  # below the horizontal: + in the north, - in the south
    declination_deg: float  # east of true north
    model: str

    @property
    def dip_deg(self) -> float:
        """The angle between an accelerometer's reading at rest, which points up, and the
        field: 90 deg plus the inclination (as `metrics.dip_angles_deg` measures it)."""
        return 90.0 + self.inclination_deg

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "LocalField":
        try:
            return cls(**data)
        except TypeError as error:
            raise CalibrationError(
                f"a recorded local field lacks a value or has one too many ({error}): replay "
                "with --location again"
            ) from None


def reads_mag(columns: Sequence[str]) -> bool:
    """Whether rows of `columns` hold the magnetometer a local field sizes."""
    return set(SENSOR_COLUMNS["mag"]) <= set(columns)


def decimal_year(moment: datetime.datetime) -> float:
    """`moment` as the model's decimal year (2026.5 is about 2 July 2026)."""
    start = datetime.datetime(moment.year, 1, 1, tzinfo=moment.tzinfo)
    end = datetime.datetime(moment.year + 1, 1, 1, tzinfo=moment.tzinfo)
    return moment.year + (moment - start) / (end - start)


def check_place(latitude_deg: float, longitude_deg: float, altitude_m: float) -> None:
    """Refuse a place the model has no field for."""
    if not -90 <= latitude_deg <= 90:
        raise CalibrationError(f"latitude {latitude_deg:g} is not from -90 to 90 degrees north")
    if not -180 <= longitude_deg <= 360:
        raise CalibrationError(
            f"longitude {longitude_deg:g} is not from -180 to 180 degrees east (or 0 to 360)"
        )
    low, high = ALTITUDE_M
    if not low <= altitude_m <= high:
        raise CalibrationError(
            f"altitude {altitude_m:g} m is outside the model's {low:g} to {high:g} m"
        )


def local_field(
    latitude_deg: float, longitude_deg: float, altitude_m: float, year: float
) -> LocalField:
    """The WMMHR2025's field at a place (degrees north and east, metres above the WGS 84
    ellipsoid) in a decimal `year`."""
    from pygeomag import GeoMag  # loads only where a place is given, not at every start

    check_place(latitude_deg, longitude_deg, altitude_m)
    model = GeoMag(coefficients_file=MODEL_FILE, high_resolution=True)
    first, last = model.life_span
    if not first <= year <= last:
        raise CalibrationError(
            f"the {model.model} model holds from {first:g} to {last:g}, not in {year:.2f}: give "
            "the field's strength in uT with --reference instead"
        )
    east = longitude_deg - 360 if longitude_deg > 180 else longitude_deg
    result = model.calculate(glat=latitude_deg, glon=east, alt=altitude_m / 1000, time=year)
    return LocalField(
        latitude_deg=float(latitude_deg),
        longitude_deg=float(east),
        altitude_m=float(altitude_m),
        year=float(year),
        total_ut=float(result.f) / 1000,  # nT
        inclination_deg=float(result.i),
        declination_deg=float(result.d),
        model=model.model,
    )


# away from steel, a tumble reads the model's strength to a few %, and a magnetometer's
# sensitivity is within a few % of its nominal: a field further off was not the Earth's alone
STRENGTH_TOLERANCE = 0.15
# where the Earth's field is the only one, a tumble's dip holds to a degree or two of the
# model's (its inclination is good to a fraction of a degree)
DIP_TOLERANCE_DEG = 5.0


def place(field: LocalField) -> str:
    """`52.2 N, 0.12 E, 30 m` for messages."""
    north = f"{abs(field.latitude_deg):g} {'N' if field.latitude_deg >= 0 else 'S'}"
    east = f"{abs(field.longitude_deg):g} {'E' if field.longitude_deg >= 0 else 'W'}"
    return f"{north}, {east}, {field.altitude_m:g} m"


def strength_warning(field: LocalField, read_ut: float, per_unit: float) -> str | None:
    """Why a magnetometer that reads the field `read_ut` at its nominal `per_unit` counts per
    uT was not turned in the model's field, where it reads it more than STRENGTH_TOLERANCE
    off; else None."""
    off = read_ut / field.total_ut - 1
    if abs(off) <= STRENGTH_TOLERANCE:
        return None
    return (
        f"the field reads {read_ut:.1f} uT at {per_unit:g} counts per uT, where the "
        f"{field.model} gives {field.total_ut:.1f} uT at {place(field)} ({100 * off:+.0f}%, past "
        f"{100 * STRENGTH_TOLERANCE:g}%): steel or magnets near the sensor as it turned "
        "changed the field, or the sensor's counts per uT are others; the calibration is sized "
        "to the model's field, so where the field was another its uT are off by as much: turn "
        "it away from steel, or give the field measured with --reference"
    )


def dip_check(field: LocalField, dips_deg: NDArray[np.float64]) -> dict[str, Any]:
    """The median dip between gravity and field of a tumble's simultaneous corrected samples,
    held against the one the model's inclination makes; a warning past DIP_TOLERANCE_DEG."""
    measured = float(np.median(dips_deg))
    difference = measured - field.dip_deg
    check: dict[str, Any] = {
        "model": field.model,
        "dip_median_deg": measured,
        "expected_dip_deg": field.dip_deg,
        "difference_deg": difference,
        "limit_deg": DIP_TOLERANCE_DEG,
    }
    if abs(difference) > DIP_TOLERANCE_DEG:
        check["warning"] = (
            f"the dip between gravity and field reads {measured:.1f} deg, where the "
            f"{field.model}'s inclination of {field.inclination_deg:.1f} deg at {place(field)} "
            f"makes it {field.dip_deg:.1f} deg ({difference:+.1f}): the field where the sensor "
            "turned was not the Earth's alone (steel in a bench or floor, a magnet), or the "
            "location is not where it turned; tumble away from steel, and check --location"
        )
    return check
