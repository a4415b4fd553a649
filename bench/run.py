"""`make bench`: the accuracy, real-data, speed and session targets, side by side in one run,
and the app's load while it records.

`python -m bench.run accuracy|short|real|drift|allan|gyro|firmware|speed|session|app` runs a
part.
"""

import fcntl
import json
import os
import pty
import select
import struct
import subprocess
import sys
import tempfile
import termios
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import TypeVar

import numpy as np

from tests.autopilots import ardupilot_compass, per_axis, px4_magnetometer
from tests.real_data import CORRECTED, MAGNETO, TUMBLES, real_data_dir
from tumblecal.algorithms.allan import allan_deviation
from tumblecal.algorithms.autopilot import (
    AUTOPILOTS,
    STANDARD_GRAVITY,
    autopilot_parameters,
    parameter_value,
)
from tumblecal.algorithms.ellipsoid import fibonacci_sphere, li_griffiths
from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.foreign import parse_magneto_output
from tumblecal.algorithms.gyro import gyro_drift, gyro_scale
from tumblecal.algorithms.gyro_tumble import (
    TumbleRates,
    against_truth,
    fit_gyro_tumble,
    rate_error_pct,
)
from tumblecal.algorithms.ils import iterated_least_squares
from tumblecal.algorithms.metrics import norm_errors
from tumblecal.algorithms.motioncal import LIBRARIES, BoardCalibration, board_packet
from tumblecal.algorithms.result import Calibration
from tumblecal.algorithms.session.directory import Session
from tumblecal.algorithms.simulate import (
    NOISE_FRACTION,
    SensorTruth,
    Tumble,
    distortion_left,
    gyro_counts,
    simulate_imu_tumble,
    simulate_session,
    simulate_tumble,
    simulated_gyro,
    turn_rates,
)
from tumblecal.algorithms.split import split_samples
from tumblecal.algorithms.tables import read_table
from tumblecal.algorithms.tumble import TumbleOptions, fit_simulated_tumble, fit_tumble
from tumblecal.algorithms.tumble_rows import find_holds

T = TypeVar("T")
SEEDS = range(20)
SAMPLES = 2000
DATA = real_data_dir()


def norm_rms_pct(corrected: np.ndarray, F: float) -> float:
    return float(100 * np.sqrt(np.mean((np.linalg.norm(corrected, axis=1) / F - 1) ** 2)))


def run_fit(tumble: Tumble, sensor: str, method: str):
    raw, truth = tumble.sensor(sensor)
    return fit_simulated_tumble(tumble, sensor, TumbleOptions(method=method)), truth, raw


def rms_of(values: list[float]) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def accuracy() -> None:
    for noise, label in ((NOISE_FRACTION, "the course's noise"), (LOW_NOISE, "BNO055-like noise")):
        accuracy_at(noise, label)


def accuracy_at(noise: float, label: str) -> None:
    print(
        f"== accuracy at {100 * noise:g}% noise ({label}): {len(SEEDS)} seeds x {SAMPLES} "
        "samples, both sensors"
    )
    left: dict[tuple[str, str, str], list[float]] = {}
    validation: dict[tuple[str, str], list[float]] = {}
    bound: dict[tuple[str, str], list[np.ndarray]] = {}
    for scenario in ("full", "partial", "outliers"):
        for seed in SEEDS:
            tumble = simulate_tumble(SAMPLES, seed, scenario, noise_fraction=noise)
            split = split_samples(SAMPLES)
            for sensor in ("accel", "mag"):
                for method in ("default", "ils", "oracle"):
                    if method == "oracle":
                        raw, truth = tumble.sensor(sensor)
                        A, b = truth.A, truth.b
                    else:
                        fit, truth, raw = run_fit(tumble, sensor, method)
                        A, b = fit.A, fit.b
                        if scenario != "outliers":  # the bound assumes Gaussian noise only
                            train = raw[fit.rows["train"]]
                            z = truth.errors_in_bounds(A, b, train, noise)
                            if z is None:
                                raise RuntimeError(f"seed {seed} fixes no Cramer-Rao bound")
                            bound.setdefault((scenario, method), []).append(z)
                    left.setdefault((scenario, method, sensor), []).append(
                        distortion_left(truth, A, b)
                    )
                    held = raw[split.validation]
                    validation.setdefault((scenario, method), []).append(
                        norm_rms_pct(held @ A.T + b, truth.reference_magnitude)
                    )

    def distortion(scenario: str, method: str, sensor: str | None = None) -> float:
        sensors = ("accel", "mag") if sensor is None else (sensor,)
        return rms_of([d for s in sensors for d in left[scenario, method, s]])

    val = {k: float(np.mean(v)) for k, v in validation.items()}
    print(f"{'scenario':<10}{'method':<9}{'distortion left %':>19}{'validation norm RMS %':>23}")
    for scenario, method in sorted(val):
        print(
            f"{scenario:<10}{method:<9}{100 * distortion(scenario, method):>19.3f}"
            f"{val[scenario, method]:>23.3f}"
        )
    ratios = {key: rms_of(np.concatenate(z).tolist()) for key, z in bound.items()}
    print(
        "  parameter error / Cramer-Rao bound (RMS over each fit's 9 parameters; 1: as close as "
        "any unbiased fit of its samples gets):\n    "
        + "; ".join(
            f"{scenario}: default {ratios[scenario, 'default']:.2f}, "
            f"course ILS {ratios[scenario, 'ils']:.2f}"
            for scenario in ("full", "partial")
        )
    )
    full = distortion("full", "default")
    report(
        "full: default validation / oracle validation",
        val["full", "default"] / val["full", "oracle"],
        1.02,
    )
    report(
        "partial: default distortion / full default distortion",
        distortion("partial", "default") / full,
        3.0,
    )
    report(
        "partial: course ILS distortion / full default distortion",
        distortion("partial", "ils") / full,
        10.0,
        above=True,
    )
    for sensor in ("accel", "mag"):
        own = distortion("full", "default", sensor)
        print(
            f"    {sensor}: default {distortion('partial', 'default', sensor) / own:.2f}x, "
            f"course ILS {distortion('partial', 'ils', sensor) / own:.2f}x its full-coverage fit"
        )
    report(
        "outliers: default distortion / same data without outliers",
        distortion("outliers", "default") / full,
        1.5,
    )
    print(
        f"  outliers: course ILS distortion / same data without outliers = "
        f"{distortion('outliers', 'ils') / distortion('full', 'ils'):.2f}"
    )
    motion: dict[str, list[float]] = {"default": [], "ils": [], "oracle": []}
    for seed in SEEDS:
        tumble = simulate_tumble(SAMPLES, seed, "motion", noise_fraction=noise)
        split = split_samples(SAMPLES)
        held = split.validation[tumble.still[split.validation]]  # truly static validation samples
        for method in motion:
            if method == "oracle":
                A, b = tumble.accel_truth.A, tumble.accel_truth.b
            else:
                fit, _, _ = run_fit(tumble, "accel", method)
                A, b = fit.A, fit.b
            motion[method].append(norm_rms_pct(tumble.accel[held] @ A.T + b, 1.0))
    means = {k: float(np.mean(v)) for k, v in motion.items()}
    print(
        f"  motion (accel, static validation samples): default {means['default']:.3f}%, "
        f"course ILS {means['ils']:.3f}%, oracle {means['oracle']:.3f}%"
    )
    report(
        "motion: default validation / oracle validation", means["default"] / means["oracle"], 1.5
    )


LOW_NOISE = 0.01  # nearer a real sensor: the BNO055 magnetometer is about 0.3 uT in 50 uT


def report(label: str, ratio: float, limit: float, above: bool = False) -> None:
    """One target line; `above` for the expectations that a baseline does worse."""
    if above:
        verdict = f"{'shown' if ratio > limit else 'not shown'}: expected > {limit}"
    else:
        verdict = f"{'meets' if ratio <= limit else 'MISSES'} <= {limit}"
    print(f"  {label} = {ratio:.3f}  ({verdict})")


def bootstrap_ratio(ours: np.ndarray, theirs: np.ndarray, draws: int = 2000) -> tuple[float, float]:
    """The 95% interval of RMS(ours) / RMS(theirs) over resamplings of the validation samples:
    how far one split's ratio can be trusted."""
    rows = np.random.default_rng(0).integers(0, len(ours), size=(draws, len(ours)))
    ratios = np.sqrt(np.mean(ours[rows] ** 2, axis=1) / np.mean(theirs[rows] ** 2, axis=1))
    low, high = np.percentile(ratios, [2.5, 97.5])
    return float(low), float(high)


PLAIN_METHODS = ("ils", "li-griffiths", "minmax")
REPEATED_SPLITS = 20


def validation_errors(raw: np.ndarray, sensor: str, seed: int) -> dict[str, np.ndarray]:
    """Corrected norm errors of every method on the default's validation samples of one split."""
    default = fit_tumble(raw, sensor, 1.0, "normalised", TumbleOptions(seed=seed))
    held = raw[default.rows["validation"]]  # every method on the same (still) samples
    errors = {"default": norm_errors(default, held)}
    for method in PLAIN_METHODS:
        fit = fit_tumble(raw, sensor, 1.0, "normalised", TumbleOptions(method=method, seed=seed))
        errors[method] = norm_errors(fit, held)
    return errors


def rms_pct(errors: np.ndarray) -> float:
    return float(100 * np.sqrt(np.mean(errors**2)))


def split_tables(recordings: list[tuple[str, str]]) -> None:
    """The seed-0 split with its bootstrap interval, then the mean over REPEATED_SPLITS."""
    header = f"{'recording':<42}{'default':>9}{'ils':>9}{'li-gr.':>9}{'minmax':>9}{'ratio':>8}"
    print("the split of seed 0; ratio = default / best plain method")
    print(header + f"{'ratio 95% (bootstrap)':>24}")
    for path, sensor in recordings:
        errors = validation_errors(read_table(DATA / path).data[:, :3], sensor, 0)
        rms = {m: rms_pct(e) for m, e in errors.items()}
        best = min(PLAIN_METHODS, key=rms.__getitem__)
        low, high = bootstrap_ratio(errors["default"], errors[best])
        print(
            f"{path:<42}"
            + "".join(f"{rms[m]:>9.3f}" for m in rms)
            + f"{rms['default'] / rms[best]:>8.3f}{f'{low:.3f} .. {high:.3f}':>24}"
        )
    # one split of a few hundred samples is a coin toss between fits this close: the mean over
    # many time splits says which method validates better
    print(
        f"the mean validation norm RMS % over the splits of seeds 0..{REPEATED_SPLITS - 1}; "
        "won = splits where the default is no worse than every plain method"
    )
    print(header + f"{'won':>7}")
    for path, sensor in recordings:
        raw = read_table(DATA / path).data[:, :3]
        splits = [validation_errors(raw, sensor, seed) for seed in range(REPEATED_SPLITS)]
        table = {m: np.array([rms_pct(s[m]) for s in splits]) for m in splits[0]}
        mean = {m: float(values.mean()) for m, values in table.items()}
        best = min(PLAIN_METHODS, key=mean.__getitem__)
        won = np.sum(table["default"] <= np.min([table[m] for m in PLAIN_METHODS], axis=0))
        print(
            f"{path:<42}"
            + "".join(f"{mean[m]:>9.3f}" for m in mean)
            + f"{mean['default'] / mean[best]:>8.4f}{f'{won}/{REPEATED_SPLITS}':>7}"
        )


def chronological(recordings: list[tuple[str, str]]) -> None:
    """The other reading of a split by time: the first 70% trains, the last 30% validates."""
    print("the first 70% of each recording trains, the last 30% validates")
    print(f"{'recording':<42}{'default':>9}{'ils':>9}{'li-gr.':>9}{'minmax':>9}{'ratio':>8}")
    for path, sensor in recordings:
        raw = read_table(DATA / path).data[:, :3]
        train, later = np.split(raw, [round(0.7 * len(raw))])
        fits = {
            method: fit_tumble(
                train, sensor, 1.0, "normalised", TumbleOptions(method=method), validation=later
            )
            for method in ("default", *PLAIN_METHODS)
        }
        held = later[fits["default"].rows["validation"]]  # accel: its still samples
        rms = {method: rms_pct(norm_errors(fit, held)) for method, fit in fits.items()}
        best = min(rms[method] for method in PLAIN_METHODS)
        print(
            f"{path:<42}"
            + "".join(f"{value:>9.3f}" for value in rms.values())
            + f"{rms['default'] / best:>8.3f}"
        )


CV_FOLDS = 5  # of each training set, as 20 time blocks dealt round them


def training_choices(recordings: list[tuple[str, str]]) -> None:
    """Which of the default and the ILS each split's own training set prefers by cross-validation,
    the validation samples unseen: the choice a user could make without them."""
    print(
        f"the training sets' own {CV_FOLDS}-fold cross-validation, default against ILS; "
        "d = it prefers the default, i = the ILS, by seed 0..19"
    )
    for path, sensor in recordings:
        raw = read_table(DATA / path).data[:, :3]
        picks = ""
        for seed in range(REPEATED_SPLITS):
            train = np.sort(
                fit_tumble(raw, sensor, 1.0, "normalised", TumbleOptions(seed=seed)).rows["train"]
            )
            blocks = np.array_split(train, 4 * CV_FOLDS)
            folds = [np.concatenate(blocks[k::CV_FOLDS]) for k in range(CV_FOLDS)]
            squares = {}
            for method in ("default", "ils"):
                errors = []
                for k, fold in enumerate(folds):
                    rest = np.concatenate([f for j, f in enumerate(folds) if j != k])
                    options = TumbleOptions(method=method, seed=seed)
                    fit = fit_tumble(
                        raw[rest], sensor, 1.0, "normalised", options, validation=raw[fold]
                    )
                    errors.append(norm_errors(fit, raw[fold]))
                squares[method] = float(np.mean(np.concatenate(errors) ** 2))
            picks += "d" if squares["default"] <= squares["ils"] else "i"
        print(f"{path:<42}{picks:>22}   default {picks.count('d')}/{REPEATED_SPLITS}")


def real_data() -> None:
    print("\n== real recordings (validation: 3 of 10 time blocks; accel: its still samples)")
    if not DATA.is_dir():
        print(f"  skipped: {DATA} not found")
        return
    split_tables(TUMBLES)
    training_choices(TUMBLES)
    chronological(TUMBLES)
    print(
        "\nshown, not a target: the course's files after the student's own correction, whose "
        "norms span 35..1013 mg and 130..625 counts (no ellipsoid fits them: every method "
        "validates at 16% or worse, and the default says so)"
    )
    split_tables(CORRECTED)
    # a recording whose field changed as it went leaves a residual that no calibration removes
    print(
        "drift: the default's corrected norm, second half against first, same orientations "
        "(strength; the offset's shift where the pairs point all ways)"
    )
    for path, sensor in TUMBLES:
        result = fit_tumble(read_table(DATA / path).data[:, :3], sensor, 1.0, "normalised")
        drift = result.metrics["drift"]
        if drift["change_pct"] is None:  # an accelerometer's is read at rest, and none was
            seen = "still orientations" if drift["still_only"] else "orientations"
            print(f"  {path:<40} unread: too few {seen} in both halves ({drift['pairs']} pairs)")
            continue
        shift = drift["offset_shift_pct"]
        offset = (
            "offset: too few ways"
            if shift is None
            else f"offset {np.linalg.norm(shift):.2f}% +- {drift['offset_std_error_pct']:.2f}"
        )
        print(
            f"  {path:<40} {drift['change_pct']:+7.2f} % +- {drift['std_error_pct']:.2f}, "
            f"{offset}  ({drift['pairs']} pairs)"
        )
    for sensor, (recording, answer) in MAGNETO.items():
        folder = DATA / "icm20948-magneto"
        raw = read_table(folder / recording).data
        magneto = parse_magneto_output((folder / answer).read_text(), sensor)
        F = magneto.reference_magnitude
        every = TumbleOptions(holdout=0, static_only=False)  # every sample, as Magneto
        ours = fit_tumble(raw, sensor, F, "counts", every).apply(raw)
        ratio = np.linalg.norm(ours, axis=1) / np.linalg.norm(magneto.apply(raw), axis=1) - 1
        print(
            f"  {recording}: corrected norms vs Magneto 1.4, RMS difference "
            f"{100 * np.sqrt(np.mean(ratio**2)):.3f}% (target <= 0.5%)"
        )


def ils_step_3n_by_12(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The direct translation of one ILS step: one 3N x 12 least squares."""
    n = len(x)
    design = np.zeros((3 * n, 12))
    for axis in range(3):
        design[axis::3, 4 * axis : 4 * axis + 3] = x
        design[axis::3, 4 * axis + 3] = 1
    targets = (x / np.linalg.norm(x, axis=1, keepdims=True)).reshape(-1)
    unknowns = np.linalg.lstsq(design, targets, rcond=None)[0].reshape(3, 4)
    return unknowns[:, :3], unknowns[:, 3]


def ils_direct(raw: np.ndarray, iterations: int) -> tuple[np.ndarray, np.ndarray]:
    A, b = np.eye(3), -raw.mean(axis=0)
    for _ in range(iterations):
        M, c = ils_step_3n_by_12(raw @ A.T + b)
        A, b = M @ A, M @ b + c
    return A, b


def timed(run: Callable[[], T], runs: int = 3) -> tuple[list[float], T]:
    """The seconds of each of `runs` runs, and the last run's result."""
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        result = run()
        times.append(time.perf_counter() - start)
    return times, result


def speed() -> None:
    print("\n== speed")
    tumble = simulate_tumble(1_000_000, 11)
    # the accelerometer's default also finds the holds and weighs the moving samples
    held = simulate_tumble(1_000_000, 11, "motion", noise_fraction=LOW_NOISE)
    for what, sensor, source in (
        ("magnetometer tumble", "mag", tumble),
        ("accelerometer tumble with holds", "accel", held),
    ):
        raw, truth = source.sensor(sensor)
        F = truth.reference_magnitude
        fit_tumble(raw[:5000], sensor, F, truth.unit)  # warm caches and imports
        times, fit = timed(partial(fit_tumble, raw, sensor, F, truth.unit, t_s=source.t_s))
        print(
            f"  default fit of 1,000,000 samples, {what}: median {np.median(times):.3f} s of "
            f"{', '.join(f'{t:.3f}' for t in times)} (target < 1 s), "
            f"distortion left {100 * distortion_left(truth, fit.A, fit.b):.3f}%"
        )
    raw = tumble.mag[:100_000]
    ours_times, ours = timed(lambda: iterated_least_squares(raw, max_iterations=20, tolerance=0))
    direct_times, (A, b) = timed(lambda: ils_direct(raw, ours.iterations))
    ours_s, direct_s = float(np.median(ours_times)), float(np.median(direct_times))
    same = np.max(
        np.abs(
            np.linalg.norm(raw @ A.T + b, axis=1) - np.linalg.norm(raw @ ours.A.T + ours.b, axis=1)
        )
    )
    print(
        f"  ILS at N = 100,000, {ours.iterations} steps, median of 3 runs each: shared N x 4 "
        f"design {ours_s:.3f} s, direct 3N x 12 {direct_s:.3f} s, ratio "
        f"{direct_s / ours_s:.1f}x (target >= 20x), "
        f"largest norm difference {same:.1e}"
    )
    start = time.perf_counter()
    li_griffiths(tumble.mag)
    print(f"  Li-Griffiths on 1,000,000 samples: {time.perf_counter() - start:.3f} s")


HOUR_S = {
    "gyro-drift": 1800,
    "tumble": 1080,
    "tumble-validation": 300,
    "six-position": 180,
    "minmax": 60,
    "gyro-bias": 30,
    "gyro-scale": 150,
}  # 3,600 s at 100 Hz: 360,000 rows
LOAD_AND_REPLAY = """
import json, sys, time
from pathlib import Path
from tumblecal.algorithms.replay import replay_session
from tumblecal.algorithms.session.directory import Session

def high_water_mb():  # this process's peak resident memory (ru_maxrss survives exec on Linux)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024

before = high_water_mb()
start = time.perf_counter()
replay = replay_session(Session.open(Path(sys.argv[1])))
elapsed = time.perf_counter() - start
print(json.dumps({"elapsed_s": elapsed, "peak_mb": high_water_mb(), "imports_mb": before,
                  "revision": replay.revision}))
"""


def session_load() -> None:
    print("\n== session: one hour at 100 Hz, nine axes, every lab step")
    with tempfile.TemporaryDirectory() as folder:
        steps, _, device = simulate_session(7, HOUR_S)
        session = Session.create(Path(folder), "hour", device)
        for step, recording in steps.items():
            with session.begin_step(
                step, recording.columns, recording.rate_hz, {}, recording.options
            ) as writer:
                writer.append_block(recording.data)
        rows = sum(len(r.data) for r in steps.values())
        runs, whole = [], []
        for _ in range(3):  # a fresh process each time: cold imports, honest peak memory
            start = time.perf_counter()
            result = subprocess.run(
                [sys.executable, "-c", LOAD_AND_REPLAY, str(session.path)],
                capture_output=True,
                text=True,
                check=True,
            )
            whole.append(time.perf_counter() - start)
            runs.append(json.loads(result.stdout))
        elapsed = [r["elapsed_s"] for r in runs]
        peak = max(r["peak_mb"] for r in runs)
        # the whole process is what `tumblecal replay` costs; scipy's submodules load where a
        # fit first uses them, so the part after the imports holds theirs
        print(
            f"  {rows:,} rows: the whole process, imports included, median {np.median(whole):.3f}"
            f" s of {', '.join(f'{t:.3f}' for t in whole)} (target < 2 s); open + replay "
            f"after the imports {np.median(elapsed):.3f} s"
        )
        print(
            f"  peak memory of the whole process {peak:.0f} MB, of which imports "
            f"{runs[0]['imports_mb']:.0f} MB (target < 300 MB)"
        )


# the app recording the simulated tumble, its screen fed every 0.2 s (or every block)
RECORD_IN_THE_APP = """
import sys
from tumblecal.tui import capture_screen
capture_screen.SHOW_EVERY_S = float(sys.argv.pop(1))
from tumblecal.tui.cli import main
sys.exit(main())
"""


def app_on_a_terminal(show_every_s: float, seconds: float = 20.0) -> tuple[float, float]:
    """The app on an 80x24 pty recording the simulated tumble, as over SSH: its CPU (share of
    one core) and the bytes it writes to the terminal per second, once recording has settled."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 80, 0, 0))
    with tempfile.TemporaryDirectory() as folder:
        app = subprocess.Popen(
            [sys.executable, "-c", RECORD_IN_THE_APP, str(show_every_s), "app", "--driver",
             "simulator", "--sessions-dir", folder],
            stdin=slave, stdout=slave, stderr=slave, start_new_session=True,
            env={**os.environ, "TERM": "xterm-256color"},
        )  # fmt: skip
        os.close(slave)
        written = 0

        def drain(for_s: float) -> None:  # read the screen, as the terminal would
            nonlocal written
            end = time.monotonic() + for_s
            while time.monotonic() < end:
                if select.select([master], [], [], 0.05)[0]:
                    written += len(os.read(master, 65536))

        def cpu_s() -> float:
            fields = Path(f"/proc/{app.pid}/stat").read_text().rsplit(")", 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

        try:
            drain(4)
            for key in [b"\x1b[B"] * 6 + [b"\r", b" "]:  # down to the tumble, open, record
                os.write(master, key)
                drain(0.3)
            drain(10)
            cpu, before = cpu_s(), written
            drain(seconds)
            cpu, rate = (cpu_s() - cpu) / seconds, (written - before) / seconds
        finally:
            app.kill()
            app.wait()
            os.close(master)
    return cpu, rate


def app_load() -> None:
    print("\n== app: recording the simulated tumble at 80x24 on a pty, 20 s once settled")
    shown = {every: app_on_a_terminal(every) for every in (0.0, 0.2)}
    for every, (cpu, rate) in shown.items():
        label = "every block (20/s)" if every == 0 else f"every {every:g} s (the app's)"
        print(f"  screen fed {label:<24} CPU {100 * cpu:3.0f}% of a core, {rate / 1024:6.1f} KiB/s")
    (cpu_all, rate_all), (cpu, rate) = shown[0.0], shown[0.2]
    print(f"  batched / every block: CPU {cpu / cpu_all:.2f}, terminal bytes {rate / rate_all:.2f}")


def changed_halfway(
    tumble: Tumble, sensor: str, factor: float = 1.0, shift_pct: float = 0.0
) -> np.ndarray:
    """A sensor's raw counts with its second half changed (`SensorTruth.changed`): the field
    `factor` times as strong, and the offset moved by `shift_pct` of the field along x."""
    raw, truth = tumble.sensor(sensor)
    half = len(raw) // 2
    changed = raw.copy()
    shift = [shift_pct / 100 * truth.reference_magnitude, 0.0, 0.0]
    changed[half:] = truth.changed(raw[half:], factor, shift)
    return changed


ALLAN_RESTS_S = (60.0, 300.0, 1800.0)


def allan() -> None:
    """Bias instability read off a simulated rest, against its gyroscope's own (the lowest of
    its Allan deviation over 0.664), side by side with reading every tau out to half the rest."""
    print(
        "\n== Allan deviation: bias instability read / the simulated gyroscope's, 20 seeds x "
        "3 axes\n   median (5th..95th percentile)"
    )
    print(f"{'rest':>8}{'taus of 9 clusters or more':>30}{'every tau':>22}{'upper bound said':>18}")
    for seconds in ALLAN_RESTS_S:
        read, every, bounded = [], [], 0
        for seed in SEEDS:
            rng = np.random.default_rng(seed)
            truth = simulated_gyro(rng)
            n = round(seconds * 100)
            rest = gyro_counts(truth, np.zeros((n, 3)), 100.0, rng)
            floor = truth.bias_instability_deg_per_h(100.0)
            details = gyro_drift(rest, np.arange(n) / 100.0, truth.counts_per_dps).details
            read += [v / floor for v in details["allan"]["bias_instability_deg_per_h"]]
            bounded += sum(not r for r in details["allan"]["bias_instability_floor_reached"])
            _, sigma = allan_deviation(rest / truth.counts_per_dps, 100.0)
            every += list(sigma.min(axis=0) / 0.664 * 3600 / floor)

        def spread(ratios: list[float]) -> str:
            low, mid, high = np.percentile(ratios, [5, 50, 95])
            return f"{mid:.3f} ({low:.2f}..{high:.2f})"

        print(
            f"{seconds:>7.0f}s{spread(read):>30}{spread(every):>22}"
            f"{f'{bounded} of {len(read)}':>18}"
        )


def known_angle_turns(truth, seed: int) -> Calibration:
    """The lab's gyro-scale on three 180 deg turns about the true axes, of this gyroscope."""
    rng = np.random.default_rng([seed, 3])
    turns = []
    for axis in range(3):
        t_s, rate = turn_rates(axis, 180.0, 2.0, 1.0, 100.0)
        turns.append((gyro_counts(truth, rate, 100.0, rng), t_s))
    return gyro_scale(turns, 180.0, truth.counts_per_dps)


def gyro_tumble() -> None:
    """The gyroscope from a minute's tumble with holds, side by side with the nominal scale and
    with the lab's known-angle turns (exactly 180 deg, about exactly the sensor's axes) of the
    same gyroscope: with its axes misaligned by 1 deg (RMS), and with none."""
    print(
        "\n== gyroscope from a tumble's turns between holds: 20 seeds, 60 s tumbles"
        "\n   rate error left, % RMS over turn directions: median (95th percentile)"
    )
    print(f"{'misalignment':>14}{'nominal':>18}{'known-angle turns':>20}{'tumble':>18}{'ratio':>8}")
    for misalignment in (1.0, 0.0):
        left: dict[str, list[float]] = {"nominal": [], "known-angle turns": [], "tumble": []}
        gravity, seconds = [], []
        for seed in SEEDS:
            tumble = simulate_imu_tumble(seed, misalignment_deg=misalignment)
            t_s, accel, rates = tumble.data[:, 0], tumble.data[:, 1:4], tumble.data[:, 4:7]
            fitted_accel = fit_tumble(accel, "accel", 1.0, "g", t_s=t_s)
            still = find_holds(accel, t_s).still
            start = time.perf_counter()
            found = fit_gyro_tumble(
                TumbleRates.of(rates, t_s, fitted_accel.apply(accel), still, 16.0), 16.0
            )
            seconds.append(time.perf_counter() - start)
            close = against_truth(found.A, fitted_accel.A, tumble.gyro.A, tumble.accel.A, 16.0)
            left["tumble"].append(close["rate_error_left_pct"])
            left["nominal"].append(close["nominal_rate_error_pct"])
            turns = known_angle_turns(tumble.gyro, seed)
            left["known-angle turns"].append(rate_error_pct(turns.A, tumble.gyro.A))
            held = found.metrics["validation"]
            gravity.append(held["gravity_error_deg_rms"] / held["nominal_error_deg_rms"])
        ratio = np.median(left["tumble"]) / np.median(left["known-angle turns"])
        print(
            f"{misalignment:>10.0f} deg"
            + "".join(f"{np.median(v):>11.3f} ({np.percentile(v, 95):5.3f})" for v in left.values())
            + f"{ratio:>8.3f}"
        )
        print(
            f"{'':>14}validation gravity off after a turn, calibrated / nominal "
            f"{np.median(gravity):.3f}; fit {np.median(seconds):.2f} s ({max(seconds):.2f} most)"
        )
    print(f"{'':>14}ratio: tumble / known-angle turns (medians)")


def drift_warned(result: Calibration) -> bool:
    return any("at the same orientations" in w or "offset moved" in w for w in result.warnings)


def drift() -> None:
    print("\n== drift: steady tumbles, and tumbles that change halfway (20 seeds x 2 sensors)")
    fits = [
        fit_simulated_tumble(simulate_tumble(SAMPLES, seed, scenario, noise_fraction=noise), sensor)
        for noise in (NOISE_FRACTION, LOW_NOISE)
        for scenario in ("full", "partial", "outliers", "motion")
        for seed in SEEDS
        for sensor in ("accel", "mag")
    ]
    warned = sum(drift_warned(result) for result in fits)
    print(
        f"  steady tumbles called drifting: {warned} of {len(fits)} (every scenario, both noises)"
    )
    for label, factor, shift_pct in (("field 10% weaker", 0.9, 0.0), ("offset moved 5%", 1.0, 5.0)):
        measured, said = [], 0
        for seed in SEEDS:
            tumble = simulate_tumble(SAMPLES, seed)
            for sensor in ("accel", "mag"):
                changed = changed_halfway(tumble, sensor, factor, shift_pct)
                options = TumbleOptions(static_only=False)
                result = fit_tumble(changed, sensor, 1.0, "normalised", options)
                found = result.metrics["drift"]
                shift = found["offset_shift_pct"]
                measured.append(found["change_pct"] if shift_pct == 0 else np.linalg.norm(shift))
                said += drift_warned(result)
        print(
            f"  {label}: measured {np.mean(measured):+.2f}% (spread {np.std(measured):.2f}), "
            f"warned in {said} of {len(measured)}"
        )


SHORT_SECONDS = (4, 6, 8, 12)
SHORT_METHODS = ("default", "diag", "sphere", "li-griffiths", "ils")


def short_captures() -> None:
    """Tumbles cut short: the default's choice of model under half the sphere (the
    magnetometer) or under SETTLED_HOLDS distinct holds (the accelerometer), on truth."""
    for sensor, columns, unit in (("mag", slice(4, 7), "uT"), ("accel", slice(1, 4), "g")):
        for noise in (0.01, NOISE_FRACTION):
            print(
                f"\n== short captures: the simulated BNO055's tumble cut to its first seconds, "
                f"{100 * noise:g}% noise, {len(SEEDS)} seeds ({sensor}); median distortion "
                "left % (largest)"
            )
            share = "holds" if sensor == "accel" else "share"
            print(f"{'seconds':>8}{share:>7}" + "".join(f"{m:>16}" for m in SHORT_METHODS))
            for seconds in SHORT_SECONDS:
                short_capture_row(sensor, columns, unit, noise, seconds)


def short_capture_row(sensor: str, columns: slice, unit: str, noise: float, seconds: int) -> None:
    left: dict[str, list[float]] = {m: [] for m in SHORT_METHODS}
    reach = []  # the default's share of the sphere (mag) or its distinct holds (accel)
    for seed in SEEDS:
        steps, truth, _ = simulate_session(seed, {"tumble": seconds}, noise_fraction=noise)
        data = steps["tumble"].data
        sensor_truth = SensorTruth.from_dict(truth["sensors"][sensor])
        for method in SHORT_METHODS:
            options = TumbleOptions(method=method)
            try:
                fit = fit_tumble(data[:, columns], sensor, sensor_truth.reference_magnitude, unit,
                                 options, t_s=data[:, 0])  # fmt: skip
            except CalibrationError:
                continue  # a cut too short to fix a centre is refused, by every method
            left[method].append(100 * distortion_left(sensor_truth, fit.A, fit.b))
            if method == "default":
                stillness = fit.split.get("stillness", {})
                reach.append(
                    stillness.get("orientations", 0)
                    if sensor == "accel"
                    else 100 * fit.coverage["sections_share"]
                )
    print(
        f"{seconds:>8}{np.median(reach):>6.0f}{' ' if sensor == 'accel' else '%'}"
        + "".join(
            f"{np.median(v):>9.2f} ({np.max(v):5.2f})" if v else f"{'refused':>16}"
            for v in left.values()
        )
    )
    ratio = np.median(left["default"]) / min(
        np.median(left[m]) for m in SHORT_METHODS[1:] if left[m]
    )
    print(f"{'':>15}default / best other method (medians) = {ratio:.3f}")


def firmware() -> None:
    """What each firmware keeps of the fit, sent or loaded as it takes it: a board running
    MotionCal's sketch (the magnetometer's soft and hard iron, the accelerometer's offsets
    alone; MotionCal itself sends the accelerometer nothing), and ArduPilot's and PX4's
    parameters as their files hold them (the accelerometer scaled axis by axis), against the
    calibration file's A and b."""
    print(
        "\n== firmware: each one's own correction against the calibration file's, "
        f"{len(SEEDS)} seeds x {SAMPLES} samples, 1% noise; distortion left %, median (largest)"
    )
    columns = ("file", "motioncal", "ardupilot", "px4", "uncorrected")
    g0 = STANDARD_GRAVITY
    left: dict[tuple[str, str], list[float]] = {
        (sensor, c): [] for sensor in ("mag", "accel") for c in columns
    }
    directions = fibonacci_sphere(2000)
    for seed in SEEDS:
        tumble = simulate_tumble(SAMPLES, seed, noise_fraction=LOW_NOISE)
        fits = {sensor: fit_simulated_tumble(tumble, sensor) for sensor in ("accel", "mag")}
        truths = {sensor: tumble.sensor(sensor)[1] for sensor in fits}
        calibration = {
            "device": {"counts_per_unit": {s: t.counts_per_unit for s, t in truths.items()}},
            "sensors": {s: fit.to_dict() for s, fit in fits.items()},
        }
        sent = board_packet(calibration, LIBRARIES["pjrc"]).calibration  # offsets in g
        board = BoardCalibration.of_packet(sent.packet())  # as the board holds it: float32
        loaded = {  # as the parameter files hold them
            name: {
                n: float(parameter_value(v))
                for n, v in autopilot_parameters(calibration, autopilot).values().items()
            }
            for name, autopilot in AUTOPILOTS.items()
        }
        for sensor, truth in truths.items():
            F = truth.reference_magnitude
            left[sensor, "file"].append(
                100 * distortion_left(truth, fits[sensor].A, fits[sensor].b)
            )
            reading = truth.ideal_counts(F * directions) / truth.counts_per_unit  # g, uT
            left[sensor, "uncorrected"].append(norm_rms_pct(reading, F))
            if sensor == "mag":
                corrected = {
                    "motioncal": (reading - board.mag_hardiron_ut) @ board.mag_softiron.T,
                    "ardupilot": ardupilot_compass(loaded["ardupilot"], reading * 10) / 10,
                    "px4": px4_magnetometer(loaded["px4"], reading / 100) * 100,
                }
            else:
                corrected = {
                    "motioncal": reading - board.accel_zerog,
                    "ardupilot": per_axis(loaded["ardupilot"], "INS_ACCOFFS_{}",
                                          "INS_ACCSCAL_{}", reading * g0) / g0,
                    "px4": per_axis(loaded["px4"], "CAL_ACC0_{}OFF", "CAL_ACC0_{}SCALE",
                                    reading * g0) / g0,
                }  # fmt: skip
            for name, values in corrected.items():
                left[sensor, name].append(norm_rms_pct(values, F))
    print(f"  {'':<14}" + "".join(f"{c:>18}" for c in columns))
    for sensor in ("mag", "accel"):
        cells = [left[sensor, c] for c in columns]
        print(
            f"  {sensor:<14}" + "".join(f"{np.median(v):>9.3f} ({np.max(v):>6.3f})" for v in cells)
        )
    for name in ("motioncal", "ardupilot", "px4"):
        ratio = np.median(left["mag", name]) / np.median(left["mag", "file"])
        print(f"  magnetometer, {name} / calibration file (medians) = {ratio:.4f}")


if __name__ == "__main__":
    parts = sys.argv[1:] or [
        "accuracy", "short", "real", "drift", "allan", "gyro", "firmware", "speed", "session",
        "app",
    ]  # fmt: skip
    if "accuracy" in parts:
        accuracy()
    if "short" in parts:
        short_captures()
    if "real" in parts:
        real_data()
    if "drift" in parts:
        drift()
    if "allan" in parts:
        allan()
    if "gyro" in parts:
        gyro_tumble()
    if "firmware" in parts:
        firmware()
    if "speed" in parts:
        speed()
    if "session" in parts:
        session_load()
    if "app" in parts:
        app_load()
