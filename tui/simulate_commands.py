"""`tumblecal simulate ...`: recordings with known ground truth."""

import argparse
import json
from pathlib import Path

import numpy as np

from tumblecal.algorithms.metrics import POOR_NORM_RMS_PCT
from tumblecal.algorithms.simulate import SCENARIOS, simulate_tumble
from tumblecal.algorithms.tables import format_rows
from tumblecal.algorithms.tumble import TumbleOptions, fit_simulated_tumble
from tumblecal.tui import session_commands
from tumblecal.tui.arguments import positive_float, positive_int, random_seed
from tumblecal.tui.output import OutputError, say, write_output
from tumblecal.tui.report import summary

SCENARIO_HELP = (
    "full: the whole sphere; partial: part of it; outliers: magnetic disturbances; motion: the "
    "accelerometer moved"
)
TUMBLE_COLUMNS = ("t_s", "ax", "ay", "az", "mx", "my", "mz")


def register(commands: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    simulate = commands.add_parser("simulate", help="write simulated recordings with ground truth")
    kinds = simulate.add_subparsers(dest="kind", metavar="KIND", required=True)
    tumble = kinds.add_parser("tumble", help="a tumble of both sensors, as the course simulates it")
    tumble.add_argument(
        "--samples", type=positive_int, default=1000, help="number of samples (1000)"
    )
    tumble.add_argument("--seed", type=random_seed, default=0, help="random seed (0)")
    tumble.add_argument("--scenario", choices=SCENARIOS, default="full", help=SCENARIO_HELP)
    tumble.add_argument("--rate", type=positive_float, default=100.0, help="sample rate, Hz (100)")
    tumble.add_argument(
        "--out", type=Path, required=True, help="CSV to write; truth goes beside it"
    )
    tumble.set_defaults(run=run_tumble)
    session_commands.register_simulate(kinds)


def run_tumble(args: argparse.Namespace) -> int:
    if str(args.out) == "-" or (args.out.exists() and not args.out.is_file()):
        raise OutputError(
            f"--out {args.out}: give a file name; the ground truth is written beside it "
            "(F.truth.json), which stdout or a device cannot hold"
        )
    tumble = simulate_tumble(args.samples, args.seed, args.scenario, rate_hz=args.rate)
    data = np.column_stack([tumble.t_s, tumble.accel, tumble.mag])
    truth_path = args.out.with_suffix(".truth.json")
    write_output(args.out, ",".join(TUMBLE_COLUMNS) + "\n" + format_rows(data))
    write_output(truth_path, json.dumps(tumble.truth_dict(), indent=2) + "\n")
    print(f"wrote {args.samples} samples to {args.out} and the ground truth to {truth_path}")
    return 0


def register_demo(commands: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    demo = commands.add_parser(
        "demo", help="simulate a tumble and calibrate it (no hardware needed)"
    )
    demo.add_argument("--samples", type=positive_int, default=2000, help="number of samples (2000)")
    demo.add_argument("--seed", type=random_seed, default=0, help="random seed (0)")
    demo.add_argument("--scenario", choices=SCENARIOS, default="full", help=SCENARIO_HELP)
    demo.set_defaults(run=run_demo)


def run_demo(args: argparse.Namespace) -> int:
    """Fit both sensors of a simulated tumble and hold each fit against the known truth."""
    tumble = simulate_tumble(args.samples, args.seed, args.scenario)
    print(
        f"simulated {args.scenario} tumble: {args.samples} samples, seed {args.seed}, "
        f"{100 * tumble.noise_fraction:.0f}% noise\n(the course's CreateTumbleData)\n"
        "error / bound: the RMS of the 9 parameters' errors against the truth, each in\n"
        "units of its Cramer-Rao bound: about 1 is as close as any unbiased fit of the\n"
        "samples gets (the bound is of Gaussian noise alone: outliers and motion add to\n"
        "the error)\n"
    )
    if 100 * tumble.noise_fraction > POOR_NORM_RMS_PCT:
        print(
            f"the course's noise scatters every fit's norms past the {POOR_NORM_RMS_PCT}% that "
            "marks a\npoor real tumble, so the warnings below say what they would of a real one\n"
            "(a BNO055's is under 1%)\n"
        )
    for sensor in ("accel", "mag"):
        raw, truth = tumble.sensor(sensor)
        print(
            f"{'method':<14}{'validation norm RMS %':>24}{'distortion left %':>20}"
            f"{'error / bound':>15}"
        )
        fits = {}
        for method in ("default", "ils", "li-griffiths", "minmax"):
            fit = fits[method] = fit_simulated_tumble(tumble, sensor, TumbleOptions(method=method))
            rms = fit.metrics["validation"]["norm_rms_pct"]
            close = truth.held_against(fit.A, fit.b, raw[fit.rows["train"]], tumble.noise_fraction)
            bound = close["error_in_bounds_rms"]
            print(
                f"{method:<14}{rms:>24.3f}{close['distortion_left_pct']:>20.3f}"
                + (f"{bound:>15.2f}" if bound is not None else f"{'-':>15}")
            )
        print()
        say(summary(fits["default"]))
        print()
    return 0
