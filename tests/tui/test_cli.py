"""The headless commands, run as a user runs them: contract, errors, exit statuses."""

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import run_cli
from tumblecal.algorithms.gyro import gyro_bias, integrated_angle_deg
from tumblecal.algorithms.local_field import local_field
from tumblecal.algorithms.simulate import gyro_counts, simulated_gyro, turn_rates
from tumblecal.tui import profile_commands
from tumblecal.tui.cli import build_parser, main
from tumblecal.tui.fit_commands import CIRCLE_ROWS
from tumblecal.tui.plots import LABEL_WIDTH, PLOT_ROWS, allan_plot, circle_plot, plot_cells
from tumblecal.tui.report import gyro_lines

CONTRACT_KEYS = {
    "sensor",
    "model",
    "A",
    "b",
    "raw_unit",
    "unit",
    "reference_magnitude",
    "algorithm",
    "metrics",
    "coverage",
    "warnings",
}


@pytest.fixture(scope="module")
def simulated(tmp_path_factory) -> "object":
    folder = tmp_path_factory.mktemp("sim")
    out = folder / "tumble.csv"
    result = run_cli("simulate", "tumble", "--samples", "1500", "--seed", "7", "--out", str(out))
    assert result.returncode == 0, result.stderr
    return out


def test_simulate_writes_counts_and_truth(simulated) -> None:
    lines = simulated.read_text().splitlines()
    assert lines[0] == "t_s,ax,ay,az,mx,my,mz"
    assert len(lines) == 1501
    truth = json.loads(simulated.with_suffix(".truth.json").read_text())
    assert truth["seed"] == 7
    assert set(truth["sensors"]) == {"accel", "mag"}


def test_simulate_needs_a_file_to_write_the_truth_beside(tmp_path) -> None:
    for out in ("-", str(tmp_path)):
        result = run_cli("simulate", "tumble", "--samples", "10", "--seed", "1", "--out", out,
                         cwd=tmp_path)  # fmt: skip
        assert result.returncode == 1, result.stderr
        (line,) = result.stderr.strip().splitlines()
        assert line.startswith(f"tumblecal: error: --out {out}: give a file name"), line
        assert result.stdout == ""
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("sensor", ["accel", "mag"])
def test_fit_tumble_json_follows_the_contract_and_matches_truth(simulated, sensor) -> None:
    truth = json.loads(simulated.with_suffix(".truth.json").read_text())["sensors"][sensor]
    result = run_cli(
        "fit",
        "tumble",
        str(simulated),
        "--sensor",
        sensor,
        "--reference",
        str(truth["reference_magnitude"]),
        "--json",
    )
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert set(data) >= CONTRACT_KEYS
    assert data["model"] == "corrected = A @ raw + b"
    assert set(data["metrics"]) >= {"train", "validation", "fit"}
    A, A_true = np.array(data["A"]), np.array(truth["A"])
    metric = A_true.T @ A_true  # compare up to a rotation
    np.testing.assert_allclose(A.T @ A, metric, atol=0.03 * np.max(np.diag(metric)))


def test_fit_tumble_says_how_close_it_lands_to_the_truth(simulated, tmp_path) -> None:
    truth_file = str(simulated.with_suffix(".truth.json"))
    close = {}
    for method in ("default", "minmax"):
        result = run_cli(
            "fit", "tumble", str(simulated), "--sensor", "mag", "--method", method,
            "--truth", truth_file, "--json",
        )  # fmt: skip
        assert result.returncode == 0, result.stderr
        data = json.loads(result.stdout)
        # the truth's field is the reference, where none is given
        truth = json.loads(Path(truth_file).read_text())["sensors"]["mag"]
        assert data["reference_magnitude"] == truth["reference_magnitude"]
        close[method] = data["details"]["truth"]
    # one fit of 9 parameters at the course's 5% noise: near its bound, and far nearer than the
    # min/max, whose diagonal model leaves the cross-axis distortion
    assert close["default"]["distortion_left_pct"] < 1.0
    assert 0.3 < close["default"]["error_in_bounds_rms"] < 2.5
    assert close["minmax"]["error_in_bounds_rms"] > 4 * close["default"]["error_in_bounds_rms"]
    text = run_cli("fit", "tumble", str(simulated), "--sensor", "mag", "--truth", truth_file)
    assert "truth       distortion left" in text.stdout
    assert "Cramer-Rao bounds off" in text.stdout
    # a file that is not a truth: one line, status 1
    not_truth = tmp_path / "not_truth.json"
    not_truth.write_text('{"sensors": {"accel": {"D": [1, 2]}}, "noise_fraction": 0.05}')
    for sensor, says in (("mag", "no truth for the mag"), ("accel", "has no 'sensor'")):
        one_line_error(
            run_cli("fit", "tumble", str(simulated), "--sensor", sensor, "--truth", str(not_truth)),
            says,
        )
    one_line_error(
        run_cli("fit", "tumble", str(simulated), "--sensor", "mag", "--truth", str(simulated)),
        "not valid JSON",
    )


def test_text_summary_and_every_step(simulated, real_data) -> None:
    text = run_cli("fit", "tumble", str(simulated), "--sensor", "mag", "--method", "ils")
    assert text.returncode == 0
    assert "validation" in text.stdout
    assert "A (uT per count)" in text.stdout
    motion = simulated.with_name("motion.csv")
    made = run_cli("simulate", "tumble", "--scenario", "motion", "--out", str(motion))
    assert made.returncode == 0, made.stderr
    text = run_cli("fit", "tumble", str(motion), "--sensor", "accel")
    assert text.returncode == 0, text.stderr
    (still,) = [line for line in text.stdout.splitlines() if line.startswith("still ")]
    assert re.fullmatch(
        r"still +\d+ of \d+ samples; training holds in \d+ sections, \d+ moving samples "
        r"weighted in",
        still,
    )
    folder = real_data / "ece167-bno055"
    for args in (
        ["ellipse2d", str(folder / "ellipse_xy.csv")],
        ["six-position", *(str(folder / f"Accel{a}.csv") for a in "XYZ")],
        ["minmax", *(str(folder / f"Mag{a}.csv") for a in "XYZ")],
        ["gyro-bias", *(str(folder / f"Gyro{a}.csv") for a in "XYZ")],
        ["gyro-drift", str(folder / "Gyro_Bias2.csv")],
        ["gyro-scale", str(folder / "Gyro_180_X.csv"), "--counts-per-dps", "1"],
    ):
        result = run_cli("fit", *args, "--json")
        assert result.returncode == 0, (args, result.stderr)
        assert json.loads(result.stdout)["model"] == "corrected = A @ raw + b"


def test_the_courses_rest_in_counts_beside_its_turns_in_dps_is_said_so(real_data) -> None:
    """The course's rests are in the chip's counts, its turn logs in dps: given as one, the
    turns fail, and the unit they read in alone, not the one the rest's bias skews, is said."""
    folder = real_data / "ece167-bno055"
    turns = [str(folder / f"Gyro_180_{a}.csv") for a in "XYZ"]
    rest = ["--bias-from", str(folder / "Gyro_Bias1.csv")]
    skewed = run_cli("fit", "gyro-scale", *turns, *rest)
    assert skewed.returncode == 1
    assert skewed.stderr.strip().endswith(
        "; without --bias-from's bias the turns read as 1 counts/dps: give --counts-per-dps 1 "
        "and leave --bias-from out, or give a rest logged as they are"
    )
    in_dps = run_cli("fit", "gyro-scale", *turns, *rest, "--counts-per-dps", "1")
    assert in_dps.returncode == 1
    assert re.search(
        r"\(with --bias-from's bias of -10\.\d+, .* dps; each turn's own rest before it gives a "
        r"fit: are the rest and the turns in one unit\? If not, leave --bias-from out",
        in_dps.stderr,
    )
    followed = run_cli("fit", "gyro-scale", *turns, "--counts-per-dps", "1", "--json")
    assert followed.returncode == 0, followed.stderr
    scale = json.loads(followed.stdout)["details"]["scale"]
    assert all(0.95 < value < 1.05 for value in scale)


def test_a_split_beside_a_validation_file_is_refused(simulated) -> None:
    """With a second recording for validation there is no split to make: never ignored."""
    result = run_cli("fit", "tumble", str(simulated), "--sensor", "mag",
                     "--validation", str(simulated), "--split", "random")  # fmt: skip
    one_line_error(result, "--split random is how --holdout splits one recording, and "
                   "--validation gives the validation samples: leave --split out")  # fmt: skip


def test_a_rate_beside_a_files_own_times_is_refused(tmp_path) -> None:
    """One of the two would be ignored: the rows' own times are what a drift integrates."""
    rest = tmp_path / "rest.csv"
    rest.write_text("t_ms,gx,gy,gz\n" + "".join(f"{10 * k},1,2,3\n" for k in range(40)))
    result = run_cli("fit", "gyro-drift", str(rest), "--rate", "50")
    one_line_error(
        result, f"--rate 50: {rest} gives its own times (its time column), which the fit goes by"
    )
    assert run_cli("fit", "gyro-drift", str(rest)).returncode == 0


def test_one_axis_rest_files_are_named_by_their_axis(tmp_path) -> None:
    rates = np.array([[3.0, 0], [5.0, 0], [4.0, 0], [8.0, 0]] * 5)  # the course's `rate, 0`
    np.savetxt(tmp_path / "GyroY.csv", rates, delimiter=",", fmt="%g")
    bias = run_cli("fit", "gyro-bias", str(tmp_path / "GyroY.csv"), "--json")
    assert bias.returncode == 0, bias.stderr
    result = json.loads(bias.stdout)
    assert result["details"]["axes"] == ["gy"]
    assert result["details"]["bias_counts"] == [5.0]
    shown = gyro_lines(gyro_bias(rates[:, :1], 16, axes=["gy"]))  # as the app shows it
    assert shown[0].startswith("bias y +0.312 dps")
    # a three-axis rest's bias corrects this one axis by its own (y) component
    np.savetxt(tmp_path / "rest.csv", [[1, 2, 3, 0], [1, 2, 3, 10]] * 6, delimiter=",", fmt="%g")
    drift = run_cli(
        "fit", "gyro-drift", str(tmp_path / "GyroY.csv"), "--rate", "10",
        "--bias-from", str(tmp_path / "rest.csv"), "--json",
    )  # fmt: skip
    assert drift.returncode == 0, drift.stderr
    details = json.loads(drift.stdout)["details"]
    assert details["axes"] == ["gy"]
    assert details["bias_counts"] == [2.0]
    # the trapezoid rule over 0.1 s steps of 1, 3, 2, 6 (x 5) counts, at 16 counts/dps
    assert details["final_angle_deg"] == pytest.approx([(5 * 12 - (1 + 6) / 2) * 0.1 / 16])
    # a one-axis rest gives that axis's bias (it was passed over), and no other axis's
    np.savetxt(tmp_path / "RestY.csv", [[4.0, 0]] * 20, delimiter=",", fmt="%g")
    drift = run_cli(
        "fit", "gyro-drift", str(tmp_path / "GyroY.csv"), "--rate", "10",
        "--bias-from", str(tmp_path / "RestY.csv"), "--json",
    )  # fmt: skip
    assert drift.returncode == 0, drift.stderr
    assert json.loads(drift.stdout)["details"]["bias_counts"] == [4.0]
    np.savetxt(tmp_path / "turns.csv", [[1, 2, 3, 0], [1, 2, 3, 10]] * 6, delimiter=",", fmt="%g")
    result = run_cli(
        "fit", "gyro-drift", str(tmp_path / "turns.csv"), "--time-column", "3", "--time-unit",
        "ms", "--bias-from", str(tmp_path / "RestY.csv"),
    )  # fmt: skip
    one_line_error(result, "--bias-from gives no gx, gz rates, which the gyro-drift has")


def test_validation_file_and_npy_input(simulated, tmp_path) -> None:
    rows = np.loadtxt(simulated, delimiter=",", skiprows=1)
    array = tmp_path / "mag.npy"
    np.save(array, rows[:1000, 4:7])
    validation = tmp_path / "validation.csv"
    np.savetxt(validation, rows[1000:, 4:7], delimiter=",", header="mx,my,mz", comments="")
    result = run_cli(
        "fit",
        "tumble",
        str(array),
        "--sensor",
        "mag",
        "--validation",
        str(validation),
        "--reference",
        "47.64",
        "--json",
    )
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["split"]["mode"] == "separate"
    assert data["metrics"]["train"]["samples"] == 1000
    assert data["metrics"]["validation"]["samples"] == 500


def test_a_recording_on_standard_input_fits_as_its_file_does(simulated, tmp_path) -> None:
    asked = ("fit", "tumble", "--sensor", "mag", "--reference", "47.64", "--json")
    from_file = run_cli(*asked[:2], str(simulated), *asked[2:])
    piped = run_cli(*asked[:2], "-", *asked[2:], stdin=simulated.read_text())
    assert from_file.returncode == 0, from_file.stderr
    assert piped.returncode == 0, piped.stderr
    file_fit, piped_fit = json.loads(from_file.stdout), json.loads(piped.stdout)
    assert piped_fit["metrics"]["train"]["samples"] == 1050  # 70% of the 1500 rows
    for key in ("A", "b", "metrics"):
        assert piped_fit[key] == file_fit[key]
    # a .npy array is told from text by its first bytes, as a pipe has no file name
    rows = np.loadtxt(simulated, delimiter=",", skiprows=1)
    array = tmp_path / "mag.npy"
    np.save(array, rows[:, 4:7])
    npy = subprocess.run(
        [sys.executable, "-m", "tumblecal.tui.cli", *asked[:2], "-", *asked[2:]],
        input=array.read_bytes(),
        capture_output=True,
        timeout=120,
    )
    assert npy.returncode == 0, npy.stderr
    assert json.loads(npy.stdout)["A"] == file_fit["A"]


def test_standard_input_holds_one_recording(simulated) -> None:
    twice = run_cli(
        "fit", "tumble", "-", "--sensor", "mag", "--validation", "-", stdin=simulated.read_text()
    )
    one_line_error(twice, "- (standard input) is given twice", "save the others to files")
    nothing = run_cli("fit", "tumble", "-", "--sensor", "mag", stdin="")
    one_line_error(nothing, "stdin: nothing came on standard input", "pipe the recording in")
    words = run_cli("fit", "minmax", "-", stdin="hello\nworld\n")
    one_line_error(words, "stdin: no rows of numbers found")


def test_a_location_sizes_the_magnetometer_to_the_world_magnetic_models_field(
    simulated,
) -> None:
    result = run_cli(
        "fit", "tumble", str(simulated), "--sensor", "mag", "--location", "33.9S,18.4E,30",
        "--json",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    fit = json.loads(result.stdout)
    recorded = fit["details"]["local_field"]
    assert recorded["latitude_deg"] == -33.9
    assert recorded["longitude_deg"] == 18.4
    assert recorded["altitude_m"] == 30.0
    expected = local_field(-33.9, 18.4, 30.0, recorded["year"])  # the year of the fit
    assert fit["reference_magnitude"] == expected.total_ut
    assert recorded == expected.to_dict()
    # a southern latitude typed as a GPS gives it, which argparse would take for a flag
    text = run_cli(
        "fit", "tumble", str(simulated), "--sensor", "mag", "--location", "-33.9,18.4,30"
    )
    assert text.returncode == 0, text.stderr
    assert f"field       {expected.total_ut:.2f} uT, inclination " in text.stdout
    assert "(WMMHR-2025 at 33.9 S, 18.4 E, 30 m, 20" in text.stdout
    # what cannot go with it is said, and a place that is none is a usage error
    both = run_cli(
        "fit", "tumble", str(simulated), "--sensor", "mag", "--location", "52,0",
        "--reference", "48",
    )  # fmt: skip
    one_line_error(both, "--location and --reference both give the field's strength")
    accel = run_cli("fit", "tumble", str(simulated), "--sensor", "accel", "--location", "52,0")
    one_line_error(accel, "--location sizes a magnetometer", "the accel's fit")
    for place in ("52", "91,0", "52,0,1,2", "52N,0N"):
        bad = run_cli("fit", "minmax", str(simulated), "--location", place)
        assert bad.returncode == 2, bad.stderr
        assert "argument --location" in bad.stderr


def test_the_field_at_a_place_is_printed_as_the_model_gives_it() -> None:
    """NOAA's WMMHR2025 test point at 13 S, 59 W, sea level, 2027.5 (2 July 2027, noon):
    declination -17.36, inclination -15.19 deg, 23219.401813 nT."""
    result = run_cli("field", "13S,59W", "--date", "2027-07-02", "--json")
    assert result.returncode == 0, result.stderr
    field = json.loads(result.stdout)
    assert field["year"] == pytest.approx(2027.5, abs=0.001)
    assert field["total_ut"] == pytest.approx(23.219401813, abs=2e-4)  # half a day's change
    assert field["inclination_deg"] == pytest.approx(-15.19, abs=0.006)
    assert field["declination_deg"] == pytest.approx(-17.36, abs=0.006)
    assert field["dip_deg"] == pytest.approx(90 - 15.19, abs=0.006)
    text = run_cli("field", "-13,-59", "--date", "2027-07-02")  # the same place, signed
    assert text.returncode == 0, text.stderr
    lines = text.stdout.splitlines()
    assert lines[0] == "WMMHR-2025 at 13 S, 59 W, 0 m, 2027-07-02 (2027.50):"
    assert lines[1].startswith("  strength     23.22 uT")
    assert lines[2].startswith("  inclination  15.19 deg above the horizontal")
    assert lines[3].startswith("  declination  17.36 deg west of true north")
    assert all(len(line) <= 80 for line in lines)
    one_line_error(run_cli("field", "52,0", "--date", "2031-01-01"), "holds from 2025 to 2030")
    assert run_cli("field", "52,0", "--date", "2026-13-01").returncode == 2


def one_line_error(result, *words: str) -> None:
    assert result.returncode == 1, result.stderr
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("tumblecal: error: ")
    assert "Traceback" not in result.stderr
    for word in words:
        assert word in lines[0]


def test_bad_inputs_fail_with_one_line(tmp_path, simulated) -> None:
    words = tmp_path / "words.csv"
    words.write_text("hello\nworld\n")
    one_line_error(run_cli("fit", "tumble", str(words), "--sensor", "mag"), "no rows of numbers")
    for name, text in (("empty.csv", ""), ("blank.csv", "\n  \n\n")):  # a log never written
        empty = tmp_path / name
        empty.write_text(text)
        one_line_error(
            run_cli("fit", "tumble", str(empty), "--sensor", "mag"), f"{empty} is empty", "record"
        )
    nan = tmp_path / "nan.csv"
    nan.write_text("1,2,3\n4,nan,6\n" * 20)
    one_line_error(run_cli("fit", "tumble", str(nan), "--sensor", "mag"), "NaN")
    few = tmp_path / "few.csv"
    few.write_text("1,2,3\n4,5,6\n7,8,9\n")
    one_line_error(run_cli("fit", "tumble", str(few), "--sensor", "mag"), "needs at least")
    rows = simulated.read_text().splitlines()[1:]
    data = np.array([[float(v) for v in r.split(",")] for r in rows])
    flat = tmp_path / "flat.csv"
    np.savetxt(flat, np.column_stack([data[:, 4], data[:, 5], np.zeros(len(data))]), delimiter=",")
    one_line_error(run_cli("fit", "tumble", str(flat), "--sensor", "mag"), "flat")
    one_sided = tmp_path / "one_sided.csv"
    keep = data[:, 6] > np.percentile(data[:, 6], 97)
    np.savetxt(one_sided, data[keep][:, 4:7], delimiter=",")
    result = run_cli("fit", "tumble", str(one_sided), "--sensor", "mag")
    one_line_error(result)
    assert any(word in result.stderr for word in ("one-sided", "plausible", "one side"))
    one_line_error(
        run_cli("fit", "tumble", str(tmp_path / "absent.csv"), "--sensor", "mag"), "no such file"
    )
    one_line_error(run_cli("fit", "tumble", str(tmp_path), "--sensor", "mag"), "is a folder")
    still = tmp_path / "still.csv"
    still.write_text("10,20,30\n" * 50)
    for sensor in ("accel", "mag"):
        one_line_error(
            run_cli("fit", "tumble", str(still), "--sensor", sensor), "the sensor did not move"
        )
    lying = tmp_path / "lying.csv"  # a sensor left on the bench: a blob of noise, no tumble
    noise = np.random.default_rng(1).normal(size=(3000, 3))
    np.savetxt(lying, np.round([20, -300, 950] + 3 * noise), delimiter=",")
    for sensor in ("accel", "mag"):
        one_line_error(
            run_cli("fit", "tumble", str(lying), "--sensor", sensor), "fix no centre", "lay still"
        )
    huge = tmp_path / "huge.npy"  # squares of these overflow: once an internal error
    np.save(huge, np.full((100, 3), 1e308))
    for sensor in ("accel", "mag"):
        one_line_error(run_cli("fit", "tumble", str(huge), "--sensor", sensor), "no sensor reads")
    # a NaN is said as a NaN, not as a still sensor
    one_line_error(run_cli("fit", "tumble", str(nan), "--sensor", "mag"), "NaN")
    # a 180 deg turn logged in dps, fitted at the BNO055's 16 counts/dps: the flag that fixes it
    turn = tmp_path / "turn.csv"
    rates = np.zeros((300, 3))
    rates[60:260, 1] = 90.0
    np.savetxt(turn, np.column_stack([np.arange(300) / 100, rates]), delimiter=",")
    one_line_error(
        run_cli(
            "fit",
            "gyro-scale",
            str(turn),
            "--columns",
            "1,2,3",
            "--time-column",
            "0",
            "--time-unit",
            "s",
        ),
        "reads as 1 counts/dps, as a log in dps would: 1); if so, give --counts-per-dps 1",
    )


def plotted_rows(text: str, title: str) -> list[str]:
    """The rows of the plot under `title` in printed output, labels and frame cut off."""
    lines = text.splitlines()
    start = lines.index(title) + 1
    return [line[LABEL_WIDTH:] for line in lines[start : start + PLOT_ROWS]]


def calibrated_plot(fit: dict, rows: np.ndarray) -> list[str]:
    """The plot of what a fit's calibration makes of rows (t_s, gx, gy, gz), at 80 columns."""
    corrected = rows[:, 1:] @ np.array(fit["A"]).T + np.array(fit["b"])
    angle = integrated_angle_deg(corrected, rows[:, 0])
    cells, _, _ = plot_cells(rows[:, 0], angle, 80 - LABEL_WIDTH, PLOT_ROWS)
    return ["".join(row).rstrip() for row in cells]


def test_a_rest_and_turns_are_plotted_as_their_calibration_integrates_them(tmp_path) -> None:
    rng = np.random.default_rng(9)
    truth = simulated_gyro(rng)
    header = "t_s,gx,gy,gz"
    rest = np.column_stack(
        [np.arange(600) / 100, gyro_counts(truth, np.zeros((600, 3)), 100.0, rng)]
    )
    np.savetxt(tmp_path / "rest.csv", rest, delimiter=",", header=header, comments="")
    plain = run_cli(
        "fit", "gyro-drift", str(tmp_path / "rest.csv"), "--plot", env={"COLUMNS": "80"}
    )
    as_json = run_cli(
        "fit", "gyro-drift", str(tmp_path / "rest.csv"), "--plot", "--json", env={"COLUMNS": "80"}
    )
    assert plain.returncode == as_json.returncode == 0, plain.stderr + as_json.stderr
    fit = json.loads(as_json.stdout)  # the plot went to stderr: the JSON stays whole
    title = "the drift: angle of the calibrated rates (deg) against time"
    assert plotted_rows(plain.stdout, title) == calibrated_plot(fit, rest)
    assert plotted_rows(as_json.stderr, title) == calibrated_plot(fit, rest)
    # then the rest's Allan deviation, as the fit read it
    allan = fit["details"]["allan"]
    drawn = allan_plot(
        np.array(allan["tau_s"]), np.array(allan["adev_dps"]), allan["read_to_tau_s"], 80, PLOT_ROWS
    )
    assert "\n".join(line.rstrip() for line in drawn.plain.splitlines()) in plain.stdout
    assert "¦" in drawn.plain  # 6 s of rest: its taus past 0.67 s are too few to read
    files = []
    for axis in range(2):
        t_s, rates = turn_rates(axis, 180.0, 2.0, 0.5, 100.0)
        turn = np.column_stack([t_s, gyro_counts(truth, rates, 100.0, rng)])
        files.append(tmp_path / f"turn{axis}.csv")
        np.savetxt(files[-1], turn, delimiter=",", header=header, comments="")
    scaled = run_cli(
        "fit", "gyro-scale", *map(str, files), "--plot", "--json", env={"COLUMNS": "80"}
    )
    fit = json.loads(scaled.stdout)
    for number, path in enumerate(files, start=1):
        turn = np.loadtxt(path, delimiter=",", skiprows=1)
        title = f"turn {number} of 2: angle of the calibrated rates (deg)"
        assert plotted_rows(scaled.stderr, title) == calibrated_plot(fit, turn)
    assert run_cli("fit", "gyro-bias", str(tmp_path / "rest.csv"), "--plot").returncode == 2


def test_one_log_of_three_turns_is_plotted_turn_by_turn_as_its_fit_took_them(tmp_path) -> None:
    """A headless capture's turns come in one log with no `turn` column: the fit cuts it at
    the rests between turns, and the plot draws each turn it took, not the log as one."""
    rng = np.random.default_rng(5)
    truth = simulated_gyro(rng)
    times, rates, start = [], [], 0.0
    for axis in range(3):
        t_s, rate = turn_rates(axis, 180.0, 2.0, 1.0, 100.0)
        times.append(t_s + start)
        rates.append(gyro_counts(truth, rate, 100.0, rng))
        start += t_s[-1] + 0.01
    log = np.column_stack([np.concatenate(times), np.vstack(rates)])
    np.savetxt(tmp_path / "turns.csv", log, delimiter=",", header="t_s,gx,gy,gz", comments="")
    scaled = run_cli(
        "fit", "gyro-scale", str(tmp_path / "turns.csv"), "--plot", "--json", env={"COLUMNS": "80"}
    )
    assert scaled.returncode == 0, scaled.stderr
    fit = json.loads(scaled.stdout)
    spans = fit["details"]["turn_span_s"]
    assert list(spans) == ["x", "y", "z"]
    for number, (begin, end) in enumerate(spans.values(), start=1):
        turn = log[(log[:, 0] >= begin) & (log[:, 0] <= end)]
        title = f"turn {number} of 3: angle of the calibrated rates (deg)"
        assert plotted_rows(scaled.stderr, title) == calibrated_plot(fit, turn)


def test_the_2d_ellipse_is_plotted_with_its_correction(tmp_path) -> None:
    turn = np.linspace(0, 2 * np.pi, 150, endpoint=False)
    points = np.column_stack([0.3 + 1.8 * np.cos(turn), -0.2 + 0.7 * np.sin(turn)])
    np.savetxt(tmp_path / "xy.csv", points, delimiter=",", header="x,y", comments="")
    result = run_cli("fit", "ellipse2d", str(tmp_path / "xy.csv"), "--json", "--plot")
    assert result.returncode == 0, result.stderr
    fit = json.loads(result.stdout)
    corrected = points @ np.array(fit["A"]).T + np.array(fit["b"])
    np.testing.assert_allclose(np.linalg.norm(corrected, axis=1), 1.0, atol=1e-9)  # exact data
    expected = circle_plot(points, corrected, 1.0, CIRCLE_ROWS).plain.splitlines()
    assert result.stderr.splitlines()[1:] == [line.rstrip() for line in expected]
    assert "o raw  • corrected  · unit circle" in result.stderr


def test_outputs_go_to_a_file_whole_or_to_stdout(tmp_path) -> None:
    missing = tmp_path / "absent" / "t.csv"
    result = run_cli("simulate", "tumble", "--samples", "50", "--seed", "1", "--out", str(missing))
    one_line_error(result, "does not exist", "create it first")
    assert not missing.parent.exists()


def test_a_fault_in_the_code_is_one_line_unless_its_traceback_is_asked_for(
    monkeypatch, capsys
) -> None:
    def broken(args: argparse.Namespace) -> int:
        raise ValueError("sleep length must be non-negative")

    monkeypatch.setattr(profile_commands, "run_ports", broken)
    monkeypatch.delenv("TUMBLECAL_DEBUG", raising=False)
    assert main(["ports"]) == 70
    assert capsys.readouterr().err == (
        "tumblecal: internal error: ValueError: sleep length must be non-negative (this is a "
        "bug: run again with TUMBLECAL_DEBUG=1 and report the traceback)\n"
    )
    monkeypatch.setenv("TUMBLECAL_DEBUG", "1")
    with pytest.raises(ValueError, match="sleep length"):
        main(["ports"])


def test_usage_errors_exit_2() -> None:
    assert run_cli("fit", "tumble").returncode == 2
    assert run_cli("fit", "tumble", "x.csv", "--sensor", "temp").returncode == 2
    assert run_cli("simulate", "tumble", "--samples", "0", "--out", "x.csv").returncode == 2


@pytest.mark.parametrize(
    "command",
    [("capture", "tumble", "--driver", "simulator", "--into", ""), ("replay", ""), ("check", " "),
     ("import", "x.csv", "--step", "tumble", "--into", ""), ("app", "--into", "")],
)  # fmt: skip
def test_an_empty_session_name_is_a_usage_error(tmp_path, command: tuple[str, ...]) -> None:
    # a script's unset $LABEL: never a session of no name, nor the sessions folder taken for one
    result = run_cli(*command, "--sessions-dir", str(tmp_path))
    assert result.returncode == 2, result.stderr
    assert "is empty: give a session id, path or label" in result.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("flag", "value", "said"),
    [("--reference", "inf", "finite"), ("--reference", "-5", "positive"),
     ("--counts-per-unit", "0", "positive"), ("--rate", "0", "positive"),
     ("--holdout", "1", "up to 1"), ("--seed", "-3", "0 or more"), ("--seed", "x", "integer")],
)  # fmt: skip
def test_a_number_no_fit_can_use_is_a_usage_error_naming_its_flag(
    simulated, flag: str, value: str, said: str
) -> None:
    result = run_cli("fit", "tumble", str(simulated), "--sensor", "mag", flag, value)
    assert result.returncode == 2
    assert f"argument {flag}: " in result.stderr
    assert said in result.stderr
    assert "Traceback" not in result.stderr


def test_a_split_or_columns_no_fit_can_use_is_said_in_one_line(simulated) -> None:
    fit = ("fit", "tumble", str(simulated), "--sensor", "mag")
    one_line_error(run_cli(*fit, "--holdout", "0.99"), "leaving none to train on")
    one_line_error(run_cli(*fit, "--columns", "4,5"), "names 2 column(s)")
    # a tumble's file is no 2D ellipse: its time and accelerometer are not taken as x and y
    one_line_error(run_cli("fit", "ellipse2d", str(simulated)), "with no x, y: pick two")


def test_every_command_says_what_each_argument_is() -> None:
    def unexplained(parser: argparse.ArgumentParser, name: str) -> list[str]:
        found = []
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for command, sub in action.choices.items():
                    found += unexplained(sub, f"{name} {command}")
            elif not action.help:
                found.append(f"{name} {action.option_strings or action.dest}")
        return found

    assert unexplained(build_parser(), "tumblecal") == []


def test_a_reader_that_goes_away_ends_the_output_quietly(simulated) -> None:
    # `tumblecal fit ... | head -1`: the pipe closes before the summary is written
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "tumblecal.tui.cli",
            "fit",
            "tumble",
            str(simulated),
            "--sensor",
            "mag",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert process.stdout is not None
    process.stdout.close()
    _, errors = process.communicate(timeout=120)
    assert process.returncode == 141
    assert errors == ""


def test_demo_holds_every_method_against_the_truth_and_its_bound() -> None:
    result = run_cli("demo", "--scenario", "partial")
    assert result.returncode == 0, result.stderr
    tables = [block for block in result.stdout.split("\n\n") if block.startswith("method")]
    accel_table = tables[0]
    rows = {
        line.split()[0]: [float(value) for value in line.split()[1:]]
        for line in accel_table.splitlines()[1:]
    }
    assert list(rows) == ["default", "ils", "li-griffiths", "minmax"]
    assert len(tables) == 2  # and the magnetometer's
    assert "the warnings below say what they would of a real one" in result.stdout
    # one half rarely visited: the default stays near the bound, the course's ILS does not
    assert rows["default"][2] < 1.5
    assert rows["ils"][2] > 3 * rows["default"][2]
    assert rows["ils"][1] > 3 * rows["default"][1]  # and it leaves more distortion
