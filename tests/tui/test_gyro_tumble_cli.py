"""`tumblecal fit tumble --sensor gyro`: the gyroscope from a tumble's turns, as a user runs it."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import run_cli
from tumblecal.algorithms.simulate import ImuTumble, simulate_imu_tumble


def _write(tumble: ImuTumble, path: Path) -> Path:
    np.savetxt(path, tumble.data, delimiter=",", header=",".join(tumble.columns), comments="",
               fmt=["%.2f"] + ["%d"] * 6)  # fmt: skip
    return path


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> tuple[ImuTumble, Path, Path]:
    folder = tmp_path_factory.mktemp("imu")
    training = simulate_imu_tumble(11)
    validation = simulate_imu_tumble(12, sensor_seed=11)  # one sensor, tumbled twice
    np.testing.assert_array_equal(validation.gyro.M, training.gyro.M)
    return training, _write(training, folder / "a.csv"), _write(validation, folder / "b.csv")


def _frame(found: dict, tumble: ImuTumble) -> np.ndarray:
    """The turn between the true axes and those the fitted accelerometer corrects into."""
    u, _, vt = np.linalg.svd(np.array(found["details"]["accel"]["A"]) @ np.linalg.inv(
        tumble.accel.A))  # fmt: skip
    return u @ vt


def test_the_gyroscope_from_a_tumble_lands_on_the_truth(recorded) -> None:
    tumble, training, validation = recorded
    result = run_cli("fit", "tumble", str(training), "--sensor", "gyro",
                     "--validation", str(validation), "--json")  # fmt: skip
    assert result.returncode == 0, result.stderr
    found = json.loads(result.stdout)
    assert found["sensor"] == "gyro"
    assert found["unit"] == "dps"
    assert found["algorithm"]["name"] == "gyro-tumble"
    assert found["details"]["frame"] == "the accelerometer's corrected axes"
    expected = _frame(found, tumble) @ tumble.gyro.A
    assert np.abs(np.array(found["A"]) @ np.linalg.inv(expected) - np.eye(3)).max() < 0.005
    held = found["metrics"]["validation"]
    assert found["split"]["mode"] == "separate"
    assert held["moves"] >= 40
    assert held["gravity_error_deg_rms"] < held["nominal_error_deg_rms"] / 4


def test_its_summary_says_how_far_the_turns_leave_gravity(recorded) -> None:
    _, training, _ = recorded
    result = run_cli("fit", "tumble", str(training), "--sensor", "gyro")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == "gyro: gyro-tumble   corrected = A @ raw + b"
    assert any(line.startswith("validation  turns ") and "gravity off" in line for line in lines)
    assert any(
        line.startswith("accel       tumble-default fit of the same tumble") for line in lines
    )


def test_what_the_gyroscopes_fit_cannot_take_is_one_line(recorded, tmp_path) -> None:
    _, training, _ = recorded
    fields_only = tmp_path / "course.csv"
    fields_only.write_text("t_s,ax,ay,az,mx,my,mz\n" + "0,1,2,3,4,5,6\n" * 20)
    rates_only = tmp_path / "rates.csv"
    rates_only.write_text("t_s,gx,gy,gz\n" + "0,1,2,3\n" * 20)
    cases = {
        (str(fields_only),): "reads the columns t_s, ax, ay, az, gx, gy, gz by name",
        (str(rates_only),): f"and {rates_only} has t_s, gx, gy, gz: log them with that header",
        (str(training), "--columns", "1,2,3"): "--columns is not for --sensor gyro",
        (str(training), "--method", "ils"): "the gyroscope's fit from the tumble has one method",
        (str(training), "--reference", "1"): "--reference is not for --sensor gyro",
        (str(training), "--location", "52.2,0.12"): "--location is not for --sensor gyro",
    }
    for args, said in cases.items():
        result = run_cli("fit", "tumble", *args, "--sensor", "gyro")
        assert result.returncode == 1, result.stderr
        (line,) = result.stderr.strip().splitlines()
        assert line.startswith("tumblecal: error: "), line
        assert said in line, line


def test_an_untimed_log_takes_its_rate_and_stdin_is_named(recorded, tmp_path) -> None:
    _, training, _ = recorded
    lines = training.read_text().splitlines()
    untimed = tmp_path / "untimed.csv"
    untimed.write_text("\n".join(line.split(",", 1)[1] for line in lines) + "\n")
    result = run_cli("fit", "tumble", str(untimed), "--sensor", "gyro")
    assert result.returncode == 1
    assert result.stderr.rstrip().endswith(
        "log them with that header (or give the rate with --rate)"
    )
    timed = run_cli("fit", "tumble", str(untimed), "--sensor", "gyro", "--rate", "100", "--json")
    assert timed.returncode == 0, timed.stderr
    piped = run_cli("fit", "tumble", "-", "--sensor", "gyro", "--json", stdin=training.read_text())
    assert piped.returncode == 0, piped.stderr
    assert json.loads(piped.stdout)["A"] == json.loads(timed.stdout)["A"]  # one tumble, one fit
    fields = "\n".join(",".join(line.split(",")[:4]) for line in lines)
    refused = run_cli("fit", "tumble", "-", "--sensor", "gyro", stdin=fields)
    assert "and stdin has t_s, ax, ay, az: log them with that header" in refused.stderr


def test_a_simulated_sessions_truth_says_how_close_the_gyroscope_lands(tmp_path) -> None:
    where = ("--sessions-dir", str(tmp_path / "sessions"))
    made = run_cli("simulate", "session", "--seed", "5", *where)
    assert made.returncode == 0, made.stderr
    (session,) = (tmp_path / "sessions").iterdir()
    tumble, truth = session / "raw" / "tumble.csv", session / "truth.json"
    result = run_cli("fit", "tumble", str(tumble), "--sensor", "gyro", "--truth", str(truth),
                     "--json")  # fmt: skip
    assert result.returncode == 0, result.stderr
    close = json.loads(result.stdout)["details"]["truth"]
    assert close["rate_error_left_pct"] < 0.3 < close["nominal_rate_error_pct"] / 2
    readable = run_cli("fit", "tumble", str(tumble), "--sensor", "gyro", "--truth", str(truth))
    assert re.search(r"^truth       rate error left \d\.\d{3} % RMS", readable.stdout, re.M)
    course = tmp_path / "course.csv"
    assert run_cli("simulate", "tumble", "--samples", "300", "--out", str(course)).returncode == 0
    refused = run_cli("fit", "tumble", str(tumble), "--sensor", "gyro",
                      "--truth", str(course.with_suffix(".truth.json")))  # fmt: skip
    assert refused.returncode == 1
    assert "holds no truth of a gyroscope and its accelerometer" in refused.stderr
