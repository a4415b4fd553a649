"""The calibration a device holds (the BNO055's registers, a MotionCal board's, an autopilot's
parameters), read or written; and the ports a sensor may be on."""

import argparse
from typing import Any

from serial.tools import list_ports

from tumblecal.algorithms.export import bno055_profile, profile_fields
from tumblecal.algorithms.replay import checked_calibration
from tumblecal.drivers.bno055_uart import BNO055Uart
from tumblecal.drivers.usb_hid import hid_devices
from tumblecal.tui.arguments import positive_float, positive_int
from tumblecal.tui.calibration_commands import instance_flag, library_flag, refuse_flags
from tumblecal.tui.motioncal_commands import WAIT_S, run_board_profile
from tumblecal.tui.session_commands import open_session, sessions_flag
from tumblecal.tui.vehicle_commands import run_vehicle_profile


def register(commands: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    profile = commands.add_parser(
        "profile",
        help="read the BNO055's calibration registers, or write a session's to it; or read "
        "what a board running MotionCal's sketch, or an autopilot, holds",
    )
    profile.add_argument("--port", required=True, help="serial port or pyserial URL")
    profile.add_argument(
        "--device",
        choices=("bno055", "motioncal", "mavlink"),
        default="bno055",
        help="the chip's registers (bno055), what a board running MotionCal's calibration "
        "sketch prints that it holds (motioncal), or an ArduPilot or PX4 vehicle's calibration "
        "parameters (mavlink); `send` writes the last two",
    )
    library_flag(profile, "motioncal")
    profile.add_argument(
        "--baud", type=positive_int, help="motioncal, mavlink: the port's speed (115200)"
    )
    profile.add_argument(
        "--wait",
        type=positive_float,
        help=f"motioncal, mavlink: seconds to wait for its lines or heartbeat ({WAIT_S:g})",
    )
    instance_flag(profile, "mavlink")
    chosen = profile.add_mutually_exclusive_group()
    chosen.add_argument("--write", metavar="SESSION", help="write this session's calibration")
    chosen.add_argument(
        "--compare", metavar="SESSION", help="the chip's profile beside this session's"
    )
    sessions_flag(profile)
    profile.set_defaults(run=run_profile)

    ports = commands.add_parser(
        "ports", help="list serial ports and USB-HID devices a sensor may be on"
    )
    ports.set_defaults(run=run_ports)


def run_profile(args: argparse.Namespace) -> int:
    if args.device in ("motioncal", "mavlink"):  # a port whose speed and wait are given
        args.baud, args.wait = args.baud or 115200, args.wait or WAIT_S
    if args.device == "mavlink":
        return run_vehicle_profile(args)
    refuse_flags(args, ["instance"], "--device mavlink")
    if args.device == "motioncal":
        return run_board_profile(args)
    refuse_flags(
        args,
        ["baud", "wait"],
        "--device motioncal or mavlink",
        "; the BNO055's UART runs at 115200 and answers each read",
    )
    refuse_flags(args, ["library"], "--device motioncal")
    named = args.write or args.compare
    calibration = checked_calibration(open_session(named, args)) if named else None
    chip = BNO055Uart(args.port)
    try:
        profile = chip.read_profile()
        if calibration is None:
            print(f"{args.port} calibration profile 0x55..0x6A: {profile.hex(' ').upper()}")
            print_profile(profile_fields(profile), None)
            return 0
        wanted = bno055_profile(calibration, chip=profile)
        kept = ", ".join(field.replace("_", " ") for field in wanted["kept_from_chip"])
        if args.write:
            chip.write_profile(bytes(wanted["bytes"]))
            print(
                f"wrote the profile of {wanted['session']} revision {wanted['revision']} to "
                f"{args.port} (CONFIG mode, read back and checked): {wanted['hex']}"
            )
            if kept:
                print(f"  kept the chip's own {kept}: the session has no fit for them")
            for clipped in wanted["clipped"]:
                print(f"  clipped {clipped}")
        else:
            print(f"{args.port} calibration profile 0x55..0x6A: {profile.hex(' ').upper()}")
            print_profile(profile_fields(profile), wanted)
    finally:
        chip.close()
    return 0


def print_profile(chip: dict[str, list[int]], session: dict[str, Any] | None) -> None:
    """The chip's profile fields, and beside them a session's and the difference."""
    if session is not None:
        print(f"beside {session['session']} revision {session['revision']}'s:")
        print(f"  {'':<11}{'the chip':>24}   {'the session':>24}   (session - chip)")
    for field, values in chip.items():
        line = f"  {field.replace('_', ' '):<11}{' '.join(f'{v:>7d}' for v in values):>24}"
        if session is not None and field in session["kept_from_chip"]:
            line += f"   {'-':>24}   (no fit in the session)"
        elif session is not None:
            theirs = session["fields"][field]
            change = " ".join(f"{a - b:+d}" for a, b in zip(theirs, values, strict=True))
            line += f"   {' '.join(f'{v:>7d}' for v in theirs):>24}   ({change})"
        print(line)
    if session is not None:
        units = session["units"]
        print(
            f"  in LSB: acc {units['acc'].split(' (')[0]}, mag {units['mag']}, gyr {units['gyr']}"
        )


def run_ports(args: argparse.Namespace) -> int:
    found = sorted(list_ports.comports(), key=lambda port: port.device)
    if not found:
        print("no serial ports found (a pyserial URL such as socket://host:port works too)")
    for port in found:
        usb = (
            f"  USB {port.vid:04x}:{port.pid:04x}"
            if port.vid is not None and port.pid is not None
            else ""
        )
        serial_number = f" serial {port.serial_number}" if usb and port.serial_number else ""
        print(f"{port.device:<24}{port.description}{usb}{serial_number}")
    bridges = hid_devices()
    if bridges:
        print("USB-HID, for --driver hid (--hid VID:PID, or --hid PATH for one interface):")
    for bridge in bridges:
        ids = f"USB {bridge.vendor_id:04x}:{bridge.product_id:04x}"
        print(f"{bridge.path:<24}{bridge.description or 'n/a'}  {ids}")
    if not bridges and not any(port.vid is not None for port in found):
        # no USB adapter, a board's own UART at most (ttyS0, ttyAMA0): its BNO055 may be on I2C
        print("a BNO055 on I2C has no port: pipe the lines its script prints,")
        print("  python3 -u read_imu.py | tumblecal capture tumble --port - --into LABEL")
    return 0
