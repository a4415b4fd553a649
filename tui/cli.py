"""The `tumblecal` command: headless simulate, fit and session commands, and the app.

Expected failures (a bad file, a degenerate tumble) print one line and exit with status 1; usage
errors exit with status 2 (argparse); nothing prints a traceback.
"""

import argparse
import io
import os
import re
import sys
from collections.abc import Sequence

from tumblecal.algorithms.errors import CalibrationError
from tumblecal.drivers.source import SourceError
from tumblecal.tui import (
    calibration_commands,
    capture_commands,
    emulate_commands,
    field_commands,
    fit_commands,
    motioncal_commands,
    profile_commands,
    session_commands,
    simulate_commands,
)
from tumblecal.tui.faults import fault_text
from tumblecal.tui.interrupts import exit_code, interrupted_by, raise_on_stop_signals
from tumblecal.tui.output import OutputError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tumblecal",
        description="Capture and calibrate a BNO055 IMU: accelerometer, magnetometer, gyroscope. "
        "Every calibration is 'corrected = A @ raw + b'.",
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    simulate_commands.register(commands)
    simulate_commands.register_demo(commands)
    fit_commands.register(commands)
    session_commands.register(commands)
    calibration_commands.register(commands)
    capture_commands.register(commands)
    emulate_commands.register(commands)
    profile_commands.register(commands)
    field_commands.register(commands)
    motioncal_commands.register(commands)
    return parser


# a place south of the equator, `-33.9,18.4`, which argparse would take for a flag
SIGNED_PLACE = re.compile(r"-(\d+(\.\d*)?|\.\d+),.*")


def signed_places(argv: Sequence[str]) -> list[str]:
    """`argv` with a southern latitude given to --location or `field` as `33.9S`: a place is
    typed as a GPS gives it, and argparse reads a leading `-` as a flag's."""
    places = []
    for number, word in enumerate(argv):
        given = number > 0 and (argv[number - 1] == "--location" or argv[0] == "field")
        if given and SIGNED_PLACE.fullmatch(word):
            latitude, rest = word[1:].split(",", 1)
            word = f"{latitude}S,{rest}"
        places.append(word)
    return places


def main(argv: Sequence[str] | None = None) -> int:
    # a terminal whose encoding lacks a mark (`✓`, a plot's `│`) shows `?` there: the output,
    # and the capture it reports, go on
    for stream in (sys.stdout, sys.stderr):
        if isinstance(stream, io.TextIOWrapper):
            stream.reconfigure(errors="replace")
    parser = build_parser()
    args = parser.parse_args(signed_places(sys.argv[1:] if argv is None else argv))
    raise_on_stop_signals()
    try:
        return int(args.run(args) or 0)
    except BrokenPipeError:
        # the reader went away (`| head`): stop quietly, as Unix tools do, and keep Python from
        # complaining again as it flushes stdout on the way out
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, the status a shell shows for such a tool
    except (CalibrationError, SourceError, OutputError, OSError) as error:
        message = str(error)
        if isinstance(error, OSError) and error.strerror:  # the OS's words, and where
            message = error.strerror + (f": {error.filename}" if error.filename else "")
        print(f"tumblecal: error: {message}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as interrupt:
        print(f"tumblecal: {interrupted_by(interrupt)}", file=sys.stderr)
        return exit_code(interrupt)
    except Exception as error:  # a bug: one line, not a traceback; set TUMBLECAL_DEBUG for one
        print(f"tumblecal: {fault_text(error)}", file=sys.stderr)
        return 70


if __name__ == "__main__":
    sys.exit(main())
