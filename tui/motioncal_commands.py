"""`send`: a session's calibration to a board running MotionCal's calibration sketch, as
MotionCal's "Send Cal" does, checked by what the board prints back (or, `--device mavlink`, to
an autopilot: `vehicle_commands`); and `profile --device motioncal`: what such a board holds,
beside what a session would send it."""

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.motioncal import (
    BoardCalibration,
    BoardPacket,
    Library,
    board_maps,
    board_packet,
)
from tumblecal.algorithms.session.files import read_calibration_file
from tumblecal.algorithms.simulate import device_counts
from tumblecal.drivers.motioncal_board import Landed, MotionCalBoard
from tumblecal.drivers.source import DeviceError
from tumblecal.tui.arguments import positive_float, positive_int, session_name
from tumblecal.tui.calibration_commands import (
    instance_flag,
    library_flag,
    library_of,
    refuse_flags,
    session_calibration,
)
from tumblecal.tui.output import say
from tumblecal.tui.session_commands import open_session, sessions_flag
from tumblecal.tui.validation_compare import print_validation
from tumblecal.tui.vehicle_commands import print_set, set_on_vehicle

WAIT_S = 5.0  # for the board's lines, before and after sending: it prints them every second
NOT_SAVED = (
    "the board took the calibration but could not save it (`Couldn't save calibration`): it "
    "holds it until it resets; check the sketch's flash or EEPROM storage, then send again"
)


def register(commands: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    send = commands.add_parser(
        "send",
        help="send a session's calibration to a board running MotionCal's calibration sketch, "
        "or to an autopilot over MAVLink",
        description="Send the calibration to a board as MotionCal's Send Cal does: its "
        "magnetometer's hard and soft iron, and the accelerometer's and gyroscope's offsets "
        "(the fields the session has no fit for keep the board's own). The board's Cal1: and "
        "Cal2: lines must print it back, or the send failed. With --device mavlink, set it on "
        "an ArduPilot or PX4 vehicle as `export --format ardupilot|px4` writes it, each "
        "parameter sent back by the vehicle, its values before saved first (--backup).",
    )
    send.add_argument(
        "calibration",
        type=session_name,
        help="a session id, path or label (its calibration.json), or a calibration file",
    )
    send.add_argument(
        "--device",
        choices=("motioncal", "mavlink"),
        default="motioncal",
        help="a board running MotionCal's sketch (motioncal), or an autopilot, ArduPilot or "
        "PX4 as its heartbeat says (mavlink; needs pymavlink: pip install 'tumblecal[mavlink]')",
    )
    send.add_argument("--port", required=True, help="the serial port or pyserial URL")
    send.add_argument("--baud", type=positive_int, default=115200, help="(115200)")
    library_flag(send, "motioncal")
    instance_flag(send, "mavlink")
    send.add_argument(
        "--backup",
        type=Path,
        help="mavlink: where the vehicle's values go before any is set (default "
        "AUTOPILOT-systemN-before-TIME.param in the current directory)",
    )
    send.add_argument(
        "--revision", help="an earlier revision's calibration (0001, ...), not calibration.json's"
    )
    send.add_argument(
        "--wait",
        type=positive_float,
        default=WAIT_S,
        help=f"seconds to wait for the board's lines, before and after sending, or for the "
        f"vehicle's heartbeat ({WAIT_S:g})",
    )
    sessions_flag(send)
    send.set_defaults(run=run_send)


@dataclass(frozen=True)
class Sent:
    """A calibration sent to a board, and what the board printed back."""

    packet: BoardPacket
    landed: Landed

    @property
    def said(self) -> str:
        saved = ", and saved it" if self.landed.saved else ""
        return f"the board prints it back{saved}"


def send_to_board(
    calibration: dict[str, Any], port: str, baud: int, library: Library, wait_s: float = WAIT_S
) -> Sent:
    """Send `calibration` to the board on `port`, keeping its own values for the sensors the
    calibration lacks; a calibration the board cannot take is refused before the port opens."""
    board_packet(calibration, library)
    board = MotionCalBoard(port, baud)
    try:
        packet = board_packet(calibration, library, board.held(wait_s))
        return Sent(packet, board.send(packet.calibration, wait_s))
    finally:
        board.close()


def run_send(args: argparse.Namespace) -> int:
    calibration = chosen_calibration(args)
    if args.device == "mavlink":
        refuse_flags(args, ["library"], "--device motioncal")
        done = set_on_vehicle(
            calibration, args.port, args.baud, args.instance, args.wait, args.backup
        )
        print_set(done, args.port)
        return 0
    refuse_flags(args, ["instance", "backup"], "--device mavlink")
    sent = send_to_board(calibration, args.port, args.baud, library_of(args), args.wait)
    print(
        f"sent {calibration['session']} revision {calibration['revision']} to {args.port}; "
        f"{sent.said}"
    )
    print_packet(sent.packet)
    if sent.landed.saved is False:
        raise DeviceError(NOT_SAVED)
    return 0


def chosen_calibration(args: argparse.Namespace) -> dict[str, Any]:
    """The calibration file named, else the session's (its --revision's)."""
    name = args.calibration
    if not Path(name).is_file() and not name.endswith(".json"):  # a missing file says so
        return session_calibration(open_session(name, args), args.revision)
    if args.revision is not None:
        raise CalibrationError(
            f"--revision picks a session's revision, and {name} is a calibration file: leave "
            "it out, or name the session"
        )
    return read_calibration_file(Path(name))


def print_packet(sent: BoardPacket) -> None:
    """The values sent, in the board's units, and what the board keeps or cannot take."""
    print_values(sent.calibration, sent.library)
    for sensor in sent.kept:
        print(f"  kept the board's own {sensor} offsets: the session has no fit for them")
    for note in sent.notes:
        say(f"  note: {note}")


def print_values(
    held: BoardCalibration, library: Library, beside: BoardCalibration | None = None
) -> None:
    """A board calibration's values in its library's units, and `beside` them another's, in
    80 columns."""
    if beside is not None:
        print(f"  {'':<15}{'the board':>27}  {'the session':>27}")
    others = _labelled(beside or held, library)
    for (label, values, unit), (_, theirs, _) in zip(_labelled(held, library), others, strict=True):
        line = f"  {label:<15}" + "".join(f"{v:>9.4f}" for v in values)
        if beside is not None:
            line = f"{line:<44}  " + "".join(f"{v:>9.4f}" for v in theirs)
        print(f"{line}  {unit}".rstrip())


LABELS = {
    "accel_zerog": "accel zero-g",
    "gyro_zerorate": "gyro zero-rate",
    "mag_hardiron": "mag hard iron",
    "mag_field": "mag field",
}


def _labelled(
    held: BoardCalibration, library: Library
) -> list[tuple[str, NDArray[np.float64], str]]:
    """The rows `print_values` prints: a label, the values and their unit (`to_dict`'s)."""
    values = held.to_dict(library)
    rows = [(label, np.atleast_1d(values[name]["value"]), values[name]["unit"])
            for name, label in LABELS.items()]  # fmt: skip
    soft = enumerate(np.array(values["mag_softiron"]))
    return rows + [("mag soft iron" if k == 0 else "", row, "") for k, row in soft]


def run_board_profile(args: argparse.Namespace) -> int:
    """`profile --device motioncal`: what a board running MotionCal's sketch holds, and beside
    it what a session would send (`--compare`)."""
    if args.write:
        raise CalibrationError(
            f"a MotionCal board takes a calibration by `tumblecal send {args.write} --port "
            f"{args.port}`, which checks that it landed"
        )
    library = library_of(args)
    calibration = session = None
    if args.compare:
        session = open_session(args.compare, args)
        calibration = session_calibration(session, None)
        board_packet(calibration, library)  # one the board cannot take fails unopened
    board = MotionCalBoard(args.port, args.baud)
    try:
        held = board.held(args.wait)
    finally:
        board.close()
    if calibration is None or session is None:
        print(f"{args.port} holds (its Cal1: and Cal2: lines, {library.name}'s units):")
        print_values(held, library)
        return 0
    sent = board_packet(calibration, library, held)
    print(f"{args.port} holds, beside what the session would send it:")
    print_values(held, library, sent.calibration)
    print(f"  the session: {calibration['session']} revision {calibration['revision']}")
    counts = device_counts(calibration["device"])
    print_validation(session, calibration, board_maps(held, library, counts), "board")
    for note in sent.notes:
        say(f"  note: {note}")
    return 0
