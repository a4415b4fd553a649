"""MotionCal's round trip as a user runs it: a board running its calibration sketch (emulated on
a pty), captured through pyserial, calibrated, and the calibration sent back with `send`."""

import json
import re
import signal
import subprocess
import sys

import numpy as np
import pytest

from tests.conftest import fields_only_session, run_cli
from tumblecal.algorithms.ellipsoid import fibonacci_sphere
from tumblecal.algorithms.motioncal import BoardCalibration
from tumblecal.algorithms.session.directory import Session
from tumblecal.algorithms.simulate import simulate_session
from tumblecal.algorithms.tables import MOTIONCAL_COUNTS
from tumblecal.drivers.motioncal_sketch import (
    CalibrationSketch,
    PtyCalibrationSketch,
    sketch_readings,
)
from tumblecal.drivers.source import NINE_AXES


def board_distortion_pct(held: BoardCalibration, mag_truth: dict) -> float:
    """RMS % of `|softiron @ (m - hardiron)| / field - 1` over noise-free readings m (uT) of
    the Earth's field in every direction: the board's own correction of its simulated
    magnetometer, against the field strength it holds (a tumble alone sizes the field by
    the sensor's nominal counts; `--location` would size it to the World Magnetic Model's)."""
    D, B, F = np.array(mag_truth["D"]), np.array(mag_truth["B"]), mag_truth["reference_magnitude"]
    readings_ut = (F * fibonacci_sphere(2000)) @ D.T + B * F
    corrected = (readings_ut - held.mag_hardiron_ut) @ held.mag_softiron.T
    norms = np.linalg.norm(corrected, axis=1) / held.mag_field_ut
    return float(100 * np.sqrt(np.mean((norms - 1) ** 2)))


@pytest.fixture
def simulated_board():
    steps, truth, _ = simulate_session(0, every_axis=True)
    tumble = steps["tumble"]
    counts = tumble.data[:, [tumble.columns.index(name) for name in NINE_AXES]]
    with PtyCalibrationSketch(CalibrationSketch(sketch_readings(counts))) as board:
        yield board, truth


def test_a_tumble_captured_from_the_board_calibrates_it_once_sent(simulated_board, tmp_path):
    board, truth = simulated_board
    where = ("--sessions-dir", str(tmp_path / "s"))
    captured = run_cli("capture", "tumble", "--into", "board", "--driver", "lines",
                       "--port", board.path, "--seconds", "20", *where)  # fmt: skip
    assert captured.returncode == 0, captured.stderr
    assert "malformed" not in captured.stdout + captured.stderr  # the Uni:, Cal1:, Cal2: lines
    (folder,) = (tmp_path / "s").iterdir()
    assert Session.open(folder).device["counts_per_unit"] == MOTIONCAL_COUNTS
    assert run_cli("replay", "board", *where).returncode == 0
    blank = board.sketch.stored
    before = board_distortion_pct(blank, truth["sensors"]["mag"])
    sent = run_cli("send", "board", "--port", board.path, *where)
    assert sent.returncode == 0, sent.stderr
    assert "the board prints it back, and saved it" in sent.stdout
    saved = board.sketch.saved
    assert saved is not None
    after = board_distortion_pct(saved, truth["sensors"]["mag"])
    assert after < 1.0 < 10 < before, (before, after)
    # the holds' gyroscope bias, in rad/s as Adafruit's library subtracts it
    bias_rps = np.radians(truth["sensors"]["gyro"]["bias_dps"])
    np.testing.assert_allclose(saved.gyro_zerorate, bias_rps, atol=0.002)
    # what the board now holds, on the session's validation samples: the magnetometer as the
    # session corrects it; the accelerometer by its offsets alone, so no better
    compared = run_cli("profile", "--device", "motioncal", "--port", board.path,
                       "--compare", "board", *where)  # fmt: skip
    assert compared.returncode == 0, compared.stderr
    spread = {line.split()[0]: [float(v) for v in re.findall(r"(\d+\.\d+) \(", line)]
              for line in compared.stdout.splitlines() if line.endswith(" samples")}  # fmt: skip
    assert spread["mag"][0] == pytest.approx(spread["mag"][1], abs=0.01)
    assert spread["mag"][1] < 1.5
    assert spread["accel"][0] >= spread["accel"][1]


def test_the_packet_exported_is_the_one_sent_and_says_what_it_lacks(tmp_path) -> None:
    where = fields_only_session(tmp_path / "s")
    out = tmp_path / "motioncal.json"
    result = run_cli("export", "fields-only", "--format", "motioncal", "--library", "pjrc",
                     "-o", str(out), *where)  # fmt: skip
    assert result.returncode == 0, result.stderr
    document = json.loads(out.read_text())
    assert document["library"] == "NXPMotionSense"
    assert document["values"]["accel_zerog"]["unit"] == "g"
    assert document["zero_for"] == ["gyro"]  # the session has no gyroscope
    packet = BoardCalibration.of_packet(bytes(document["bytes"]))
    np.testing.assert_allclose(packet.mag_hardiron_ut, document["values"]["mag_hardiron"]["value"],
                               rtol=1e-6)  # fmt: skip
    (folder,) = (tmp_path / "s").glob("*-fields-only")
    calibration = json.loads((folder / "calibration.json").read_text())
    A, b = (np.array(calibration["sensors"]["mag"][key]) for key in ("A", "b"))
    centre = -np.linalg.solve(A, b) / calibration["device"]["counts_per_unit"]["mag"]
    np.testing.assert_allclose(packet.mag_hardiron_ut, centre, rtol=1e-5)


def test_send_refuses_what_it_cannot_do_in_one_line(tmp_path) -> None:
    where = fields_only_session(tmp_path / "s")
    piped = run_cli("send", "fields-only", "--port", "-", *where)
    assert piped.returncode == 1
    assert piped.stderr.count("\n") == 1
    assert "is a pipe" in piped.stderr
    missing = run_cli("send", "fields-only", "--port", str(tmp_path / "ttyNONE"), *where)
    assert missing.returncode == 1
    assert "cannot open" in missing.stderr


def test_a_calibration_file_sent_keeps_the_boards_own_for_what_it_lacks(tmp_path) -> None:
    where = fields_only_session(tmp_path / "s")  # accel and mag: no gyroscope
    exported = tmp_path / "calibration.json"
    assert run_cli("export", "fields-only", "-o", str(exported), *where).returncode == 0
    lying = np.tile([0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 20.0, 0.0, -40.0], (50, 1))
    sketch = CalibrationSketch(lying)
    board_own = np.array([0.011, -0.022, 0.033])  # rad/s, what the board already holds
    sketch.stored = BoardCalibration(np.zeros(3), board_own, np.zeros(3), 50.0, np.eye(3))
    with PtyCalibrationSketch(sketch) as board:
        refused = run_cli("send", str(exported), "--revision", "0001", "--port", board.path)
        assert refused.returncode == 1
        assert "--revision picks a session's revision" in refused.stderr
        sent = run_cli("send", str(exported), "--port", board.path)
    assert sent.returncode == 0, sent.stderr
    assert "kept the board's own gyro offsets" in sent.stdout
    saved = sketch.saved
    assert saved is not None
    np.testing.assert_allclose(saved.gyro_zerorate, board_own, atol=1e-6)
    calibration = json.loads(exported.read_text())
    A, b = (np.array(calibration["sensors"]["mag"][key]) for key in ("A", "b"))
    per_ut = calibration["device"]["counts_per_unit"]["mag"]
    np.testing.assert_allclose(saved.mag_hardiron_ut, -np.linalg.solve(A, b) / per_ut, rtol=1e-5)


def test_emulate_serves_a_motioncal_board_that_capture_reads_and_send_reaches(tmp_path) -> None:
    emulate = subprocess.Popen(
        [sys.executable, "-m", "tumblecal.tui.cli", "emulate", "--device", "motioncal",
         "--seconds", "60"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    where = ("--sessions-dir", str(tmp_path))
    try:
        assert emulate.stdout is not None
        said = emulate.stdout.readline()
        port = said.split()[4]
        assert said.startswith(f"MotionCal calibration sketch on {port}")
        captured = run_cli("capture", "tumble", "--into", "emu", "--driver", "lines",
                           "--port", port, "--seconds", "12", *where)  # fmt: skip
        assert captured.returncode == 0, captured.stderr
        assert run_cli("replay", "emu", *where).returncode == 0
        sent = run_cli("send", "emu", "--port", port, *where)
    finally:
        emulate.send_signal(signal.SIGINT)
        emulate.wait(timeout=10)
    assert emulate.returncode == 0
    assert sent.returncode == 0, sent.stderr
    assert "the board prints it back, and saved it" in sent.stdout


def test_profile_reads_what_the_board_holds_beside_what_a_session_would_send(tmp_path) -> None:
    where = fields_only_session(tmp_path / "s")
    lying = np.tile([0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 20.0, 0.0, -40.0], (50, 1))
    sketch = CalibrationSketch(lying)
    sketch.stored = BoardCalibration(
        np.array([0.25, 0, 0]), np.zeros(3), np.array([1.5, -2.5, 3.25]), 47.0, np.eye(3)
    )
    with PtyCalibrationSketch(sketch) as board:
        held = run_cli("profile", "--device", "motioncal", "--port", board.path)
        compared = run_cli("profile", "--device", "motioncal", "--port", board.path,
                           "--compare", "fields-only", "--library", "pjrc", *where)  # fmt: skip
        written = run_cli("profile", "--device", "motioncal", "--port", board.path,
                          "--write", "fields-only", *where)  # fmt: skip
    assert held.returncode == 0, held.stderr
    assert "  mag hard iron     1.5000  -2.5000   3.2500  uT" in held.stdout
    assert "  accel zero-g      0.2500   0.0000   0.0000  m/s^2" in held.stdout
    assert compared.returncode == 0, compared.stderr
    lines = compared.stdout.splitlines()
    assert max(len(line) for line in lines if not line.startswith("  note:")) <= 80
    (hard,) = [line for line in lines if line.startswith("  mag hard iron")]
    calibration = json.loads(next((tmp_path / "s").glob("*/calibration.json")).read_text())
    A, b = (np.array(calibration["sensors"]["mag"][key]) for key in ("A", "b"))
    centre = -np.linalg.solve(A, b) / calibration["device"]["counts_per_unit"]["mag"]
    assert [float(v) for v in hard.split()[3:9]] == pytest.approx(
        [1.5, -2.5, 3.25, *centre], abs=1e-4
    )
    assert written.returncode == 1
    assert "tumblecal send fields-only --port" in written.stderr
    assert sketch.saved is None  # neither wrote to it
    for flags, said in (
        (("--library", "pjrc"), "--library is for --device motioncal: leave it out"),
        (("--baud", "9600"), "--baud is for --device motioncal or mavlink; the BNO055's UART"),
    ):
        refused = run_cli("profile", "--port", "/dev/null", *flags)
        assert refused.returncode == 1
        assert said in refused.stderr
