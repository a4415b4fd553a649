"""`tumblecal field LAT,LON[,ALT_M]`: the Earth's field a magnetometer reads there, offline."""

import argparse
import json
from datetime import UTC, date, datetime

from tumblecal.algorithms.local_field import decimal_year, local_field, place
from tumblecal.tui.arguments import location


def calendar_day(text: str) -> datetime:
    """--date 2026-12-24: noon UTC that day."""
    try:
        day = date.fromisoformat(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a date such as 2026-12-24") from None
    return datetime(day.year, day.month, day.day, 12, tzinfo=UTC)


def register(commands: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    field = commands.add_parser(
        "field",
        help="the Earth's field at a place, from the World Magnetic Model (what --location uses)",
    )
    field.add_argument(
        "place",
        type=location,
        metavar="LAT,LON[,ALT_M]",
        help="degrees north and east, metres above the WGS 84 ellipsoid (52.2,0.12 or "
        "-33.9,18.4,30, or 33.9S,18.4E)",
    )
    field.add_argument("--date", type=calendar_day, help="the day, YYYY-MM-DD (today)")
    field.add_argument("--json", action="store_true", help="print the field as one JSON object")
    field.set_defaults(run=run_field)


def run_field(args: argparse.Namespace) -> int:
    moment = args.date or datetime.now(UTC)
    here = local_field(*args.place, decimal_year(moment))
    if args.json:
        print(json.dumps({**here.to_dict(), "dip_deg": here.dip_deg}, indent=2))
        return 0
    print(f"{here.model} at {place(here)}, {moment:%Y-%m-%d} ({here.year:.2f}):")
    print(f"  strength     {here.total_ut:.2f} uT (--location sizes a tumble here to it)")
    below = "below" if here.inclination_deg >= 0 else "above"
    print(
        f"  inclination  {abs(here.inclination_deg):.2f} deg {below} the horizontal (dip from "
        f"up: {here.dip_deg:.2f} deg)"
    )
    side = "east" if here.declination_deg >= 0 else "west"
    print(
        f"  declination  {abs(here.declination_deg):.2f} deg {side} of true north (a true heading "
        "adds it, east +)"
    )
    return 0
