"""argparse types for the commands' numbers: a bad value is a usage error (status 2) that
names the flag, never a traceback or a fit on nonsense such as an infinite field."""

import argparse
import math
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from typing import Any, TypeVar

from tumblecal.algorithms.axes import canonical_axes
from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.local_field import check_place, decimal_year, local_field
from tumblecal.drivers.usb_hid import ReportLayout

Number = TypeVar("Number", int, float)


def _float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
    return value


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None


def _checked(
    parse: Callable[[str], Number], ok: Callable[[Number], bool], need: str
) -> Callable[[str], Number]:
    """`parse`, then refuse a value `ok` does not accept, saying what it must be."""

    def check(text: str) -> Number:
        value = parse(text)
        if not ok(value):
            raise argparse.ArgumentTypeError(f"must be {need}, got {text}")
        return value

    return check


positive_float = _checked(_float, lambda v: v > 0, "positive")  # rates, fields, sensitivities
non_negative_float = _checked(_float, lambda v: v >= 0, "0 or more")
nonzero_float = _checked(_float, lambda v: v != 0, "an angle turned either way (180, -90)")
holdout_share = _checked(_float, lambda v: 0 <= v < 1, "from 0 up to 1 (not 1), e.g. 0.3")
positive_int = _checked(_int, lambda v: v >= 1, "at least 1")
random_seed = _checked(_int, lambda v: v >= 0, "0 or more")  # numpy's seeds


def session_name(text: str) -> str:
    """A session id, path or label: never empty (a script's unset variable would make a
    session of no name, or name the sessions folder itself)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("is empty: give a session id, path or label")
    return text


def named_positive(names: Sequence[str], example: str) -> Callable[[str], tuple[str, float]]:
    """NAME=NUMBER, NAME one of `names` and the number positive (`--units gyro=16`,
    `--duration tumble=40`): a zero sensitivity or a negative length is a usage error."""

    def parse(text: str) -> tuple[str, float]:
        name, equals, value = (part.strip() for part in text.partition("="))
        if not equals or name not in names:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not NAME=NUMBER with NAME one of {', '.join(names)} (e.g. {example})"
            )
        try:
            return name, positive_float(value)
        except argparse.ArgumentTypeError as error:
            raise argparse.ArgumentTypeError(f"{text!r}: {error}") from None

    return parse


def signed_axes(text: str) -> str:
    """--mag-axes x,-y,-z: the magnetometer's axes that are the accelerometer's x, y, z."""
    try:
        return canonical_axes(text)
    except CalibrationError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _degrees(text: str, positive: str, negative: str) -> float:
    """`52.2`, `-33.9` or `33.9S`: a hemisphere's letter in place of a sign."""
    letter = text[-1:].upper()
    if letter in (positive, negative):
        value = _float(text[:-1])
        return -value if letter == negative else value
    return _float(text)


def location(text: str) -> tuple[float, float, float]:
    """--location LAT,LON[,ALT_M]: degrees north and east (`33.9S,18.4E` reads as
    `-33.9,18.4`), and metres above the WGS 84 ellipsoid (0)."""
    parts = [part.strip() for part in text.split(",")]
    if len(parts) not in (2, 3):
        raise argparse.ArgumentTypeError(
            f"{text!r} is not LAT,LON or LAT,LON,ALT_M (e.g. 52.2,0.12 or 33.9S,18.4E,30)"
        )
    latitude = _degrees(parts[0], "N", "S")
    longitude = _degrees(parts[1], "E", "W")
    altitude = _float(parts[2]) if len(parts) == 3 else 0.0
    try:
        check_place(latitude, longitude, altitude)
    except CalibrationError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return latitude, longitude, altitude


def located(
    place: tuple[float, float, float],
    reference: float | None,
    sensor: str,
    moment: datetime | None = None,
) -> dict[str, Any]:
    """--location's field (`LocalField.to_dict`) at `moment` (now), where it can size the
    magnetometer: never beside --reference, which sizes it too."""
    if sensor != "mag":
        raise CalibrationError(
            f"--location sizes a magnetometer to the Earth's field there, and this is the "
            f"{sensor}'s fit: leave it out"
        )
    if reference is not None:
        raise CalibrationError(
            "--location and --reference both give the field's strength: give one (--location "
            "also checks the dip)"
        )
    return local_field(*place, decimal_year(moment or datetime.now(UTC))).to_dict()


LOCATION_HELP = (
    "where the sensor turned, LAT,LON[,ALT_M] in degrees north and east and metres (52.2,0.12 "
    "or -33.9,18.4,30, or 33.9S,18.4E): the magnetometer is sized to the World Magnetic "
    "Model's field there, and the tumble's dip checked against it"
)
MAG_AXES_HELP = (
    "the magnetometer's axes that are the accelerometer's x, y, z (e.g. x,-y,-z, as the dip "
    "check names them): its calibration then corrects into the accelerometer's axes"
)


def units_flag(parser: argparse.ArgumentParser, help_text: str) -> None:
    """`--units SENSOR=COUNTS`, again for each sensor: what one g, uT or dps reads as."""
    parser.add_argument(
        "--units",
        action="append",
        default=[],
        type=named_positive(("accel", "mag", "gyro"), "accel=9.80665"),
        metavar="SENSOR=COUNTS",
        help=help_text,
    )


def hid_report(text: str) -> ReportLayout:
    """`--hid-report`: a bridge's report layout, `ID:TYPE:FIELDS` (see `ReportLayout.parse`)."""
    try:
        return ReportLayout.parse(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
