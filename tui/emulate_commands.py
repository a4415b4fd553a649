"""Emulators on a pseudo-terminal: the BNO055 on its UART, a board running MotionCal's
calibration sketch, and an autopilot's MAVLink parameters, for tests and for trying tumblecal
with no hardware."""

import argparse
import time

from tumblecal.algorithms.autopilot import AUTOPILOTS, uncalibrated_parameters
from tumblecal.algorithms.session.errors import SessionError
from tumblecal.algorithms.simulate import simulate_session
from tumblecal.drivers.bno055_emulator import BNO055Chip, PtyBNO055
from tumblecal.drivers.mavlink_emulator import EmulatedAutopilot, PtyAutopilot
from tumblecal.drivers.motioncal_sketch import (
    CalibrationSketch,
    PtyCalibrationSketch,
    sketch_readings,
)
from tumblecal.drivers.source import NINE_AXES
from tumblecal.tui.arguments import non_negative_float, random_seed


def register(commands: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    emulate = commands.add_parser(
        "emulate",
        help="serve a simulated BNO055 (or a MotionCal board, or an autopilot's parameters) on "
        "a pseudo-terminal",
    )
    emulate.add_argument(
        "--device",
        choices=("bno055", "motioncal", "ardupilot", "px4"),
        default="bno055",
        help="the chip on its UART (bno055), a board running MotionCal's calibration sketch, "
        "which prints Raw: lines and takes a calibration back (motioncal), or an autopilot's "
        "MAVLink parameters, never calibrated, for `send --device mavlink` (ardupilot, px4)",
    )
    emulate.add_argument("--seed", type=random_seed, default=0, help="simulator seed (0)")
    emulate.add_argument("--step", default="tumble", help="the simulated step it plays")
    emulate.add_argument("--seconds", type=non_negative_float, default=0.0, help="0: until Ctrl-C")
    emulate.set_defaults(run=run_emulate)


# steps that are one rest: served for a set time, the emulator simulates that long a rest, where
# looped its noise and bias walk would repeat every minute and jump at each repeat
RESTS = ("gyro-bias", "gyro-drift")


def emulated_chip(step: str, seed: int, seconds: float) -> BNO055Chip:
    """A chip playing the simulated `step`, served for `seconds` (0: until stopped)."""
    stretched = {step: seconds} if step in RESTS and seconds > 0 else None
    steps, _, _ = simulate_session(seed, stretched, every_axis=True)  # as the chip reads
    if step not in steps:
        raise SessionError(f"no simulated step {step!r}: use one of {', '.join(steps)}")
    recording = steps[step]
    columns = NINE_AXES
    if not set(columns) <= set(recording.columns):  # the 2D points: no sensor reads them
        played = [name for name, rows in steps.items() if set(columns) <= set(rows.columns)]
        raise SessionError(
            f"{step} is the lab's simulated points, which no sensor reads (the app and "
            f"`capture {step} --driver simulator` make them): emulate one of {', '.join(played)}"
        )
    counts = recording.data[:, [recording.columns.index(c) for c in columns]]
    rate_hz = float(recording.rate_hz or 100.0)
    # turns play once and the sensor then rests, as each simulated turn ends: its last second
    resting = round(rate_hz) if step == "gyro-scale" else None
    return BNO055Chip(counts, rate_hz, resting_rows=resting)


def run_emulate(args: argparse.Namespace) -> int:
    if args.device in ("ardupilot", "px4"):
        return emulate_autopilot(args)
    chip = emulated_chip(args.step, args.seed, args.seconds)
    if args.device == "motioncal":
        return emulate_sketch(chip, args)
    with PtyBNO055(chip) as emulator:
        played = len(chip.counts) / chip.rate_hz
        once = f" once ({played:g} s), then resting" if chip.resting_rows else ""
        print(
            f"BNO055 emulator on {emulator.path} (115200 8N1), playing {args.step}{once}",
            flush=True,
        )
        print(
            f"capture from it: tumblecal capture {args.step} --into LABEL --port {emulator.path}",
            flush=True,
        )
        serve_for(args.seconds)
    return 0


def emulate_sketch(chip: BNO055Chip, args: argparse.Namespace) -> int:
    """The chip's readings as a board running MotionCal's calibration sketch prints them."""
    sketch = CalibrationSketch(sketch_readings(chip.counts), chip.rate_hz)
    with PtyCalibrationSketch(sketch) as board:
        print(
            f"MotionCal calibration sketch on {board.path} (115200 8N1), playing {args.step}: "
            "Raw: lines, and a calibration packet taken back",
            flush=True,
        )
        print(
            f"capture from it: tumblecal capture {args.step} --into LABEL --driver lines "
            f"--port {board.path}; then: tumblecal send LABEL --port {board.path}",
            flush=True,
        )
        serve_for(args.seconds)
    return 0


def emulate_autopilot(args: argparse.Namespace) -> int:
    """An autopilot's MAVLink parameter service, its first sensors never calibrated."""
    first = AUTOPILOTS[args.device].instances[0]
    blank = uncalibrated_parameters(AUTOPILOTS[args.device], first)
    autopilot = EmulatedAutopilot(args.device, blank)
    with PtyAutopilot(autopilot) as vehicle:
        print(
            f"{AUTOPILOTS[args.device].name} over MAVLink on {vehicle.path} (115200 8N1): a "
            "heartbeat a second, and its calibration parameters set and read back",
            flush=True,
        )
        print(
            f"set a session's calibration on it: tumblecal send LABEL --device mavlink "
            f"--port {vehicle.path}",
            flush=True,
        )
        serve_for(args.seconds)
    return 0


def serve_for(seconds: float) -> None:
    """Serve an emulator `seconds` (0: until Ctrl-C)."""
    deadline = time.monotonic() + seconds if seconds > 0 else float("inf")
    try:
        while time.monotonic() < deadline:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
