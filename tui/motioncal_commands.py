"""`send`: a session's calibration to a board running MotionCal's calibration sketch, as
MotionCal's "Send Cal" does, checked by what the board prints back."""

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.motioncal import LIBRARIES, BoardPacket, Library, board_packet
from tumblecal.algorithms.session.files import read_calibration_file
from tumblecal.drivers.motioncal_board import Landed, MotionCalBoard
from tumblecal.drivers.source import DeviceError
from tumblecal.tui.arguments import positive_float, positive_int, session_name
from tumblecal.tui.calibration_commands import library_flag, session_calibration
from tumblecal.tui.session_commands import open_session, sessions_flag

WAIT_S = 5.0  # for the board's lines, before and after sending: it prints them every second
NOT_SAVED = (
    "the board took the calibration but could not save it (`Couldn't save calibration`): it "
    "holds it until it resets; check the sketch's flash or EEPROM storage, then send again"
)


def register(commands: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    send = commands.add_parser(
        "send",
        help="send a session's calibration to a board running MotionCal's calibration sketch",
        description="Send the calibration to a board as MotionCal's Send Cal does: its "
        "magnetometer's hard and soft iron, and the accelerometer's and gyroscope's offsets "
        "(the fields the session has no fit for keep the board's own). The board's Cal1: and "
        "Cal2: lines must print it back, or the send failed.",
    )
    send.add_argument(
        "calibration",
        type=session_name,
        help="a session id, path or label (its calibration.json), or a calibration file",
    )
    send.add_argument("--port", required=True, help="the board's serial port or pyserial URL")
    send.add_argument("--baud", type=positive_int, default=115200, help="(115200)")
    library_flag(send)
    send.add_argument(
        "--revision", help="an earlier revision's calibration (0001, ...), not calibration.json's"
    )
    send.add_argument(
        "--wait",
        type=positive_float,
        default=WAIT_S,
        help=f"seconds to wait for the board's lines, before and after sending ({WAIT_S:g})",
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
    sent = send_to_board(calibration, args.port, args.baud, LIBRARIES[args.library], args.wait)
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
    values: dict[str, Any] = sent.calibration.to_dict(sent.library)
    for name, label in (
        ("accel_zerog", "accel zero-g"),
        ("gyro_zerorate", "gyro zero-rate"),
        ("mag_hardiron", "mag hard iron"),
    ):
        numbers = " ".join(f"{v:>10.4f}" for v in values[name]["value"])
        print(f"  {label:<15}{numbers}  {values[name]['unit']}")
    print(f"  {'mag field':<15}{values['mag_field']['value']:>10.4f}  uT")
    for number, row in enumerate(np.array(values["mag_softiron"])):
        label = "mag soft iron" if number == 0 else ""
        print(f"  {label:<15}" + " ".join(f"{v:>10.4f}" for v in row))
    for sensor in sent.kept:
        print(f"  kept the board's own {sensor} offsets: the session has no fit for them")
    for note in sent.notes:
        print(f"  note: {note}")
