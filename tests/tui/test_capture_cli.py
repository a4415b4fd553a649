"""`tumblecal capture` as a user runs it: from the emulated chip on a pty, through pyserial."""

import argparse
import json
import os
import re
import shutil
import signal
import struct
import subprocess
import sys
import threading
import time
import tty
import types

import numpy as np
import pytest
from serial.tools.list_ports_common import ListPortInfo

from tests.conftest import fields_only_session, on_a_terminal, run_cli
from tests.real_data import ROOT
from tests.sources import SignalledMidRead, circuitpython_loop
from tumblecal.algorithms.export import profile_fields
from tumblecal.algorithms.live_quality import live_holds
from tumblecal.algorithms.local_field import local_field
from tumblecal.algorithms.session.directory import Session
from tumblecal.algorithms.session.errors import SessionError
from tumblecal.algorithms.session.names import column_unit
from tumblecal.algorithms.simulate import NINE_AXES, simulate_session, simulate_tumble
from tumblecal.algorithms.tumble import TumbleOptions, fit_tumble
from tumblecal.algorithms.tumble_rows import SETTLED_HOLDS
from tumblecal.drivers.bno055_emulator import BNO055Chip, PtyBNO055
from tumblecal.drivers.capture import capture
from tumblecal.tui import capture_summary, emulate_commands, profile_commands
from tumblecal.tui.capture_commands import check_source_flags, source_name
from tumblecal.tui.cli import build_parser
from tumblecal.tui.interrupts import HeldStop, Stopped, exit_code

COUNTS = np.arange(40 * 9).reshape(40, 9) - 100


@pytest.fixture
def emulator():
    with PtyBNO055(BNO055Chip(COUNTS)) as served:
        yield served


def wait_for_rows(folder, step: str, rows: int = 1, timeout_s: float = 60.0) -> None:
    """Until a capture into `folder` has written `rows` rows of `step` (0: its header), as a
    loaded machine may start late."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for raw in folder.glob(f"*/raw/{step}.csv"):
            if raw.read_text().count("\n") > rows:
                return
        time.sleep(0.1)
    raise AssertionError(f"no {step} rows in {folder} after {timeout_s} s")


def only_session(folder):
    (path,) = folder.iterdir()
    return Session.open(path)


def start_capture(tmp_path, step: str, label: str, *flags: str) -> subprocess.Popen[str]:
    """`tumblecal capture STEP --into LABEL FLAGS` into `tmp_path`, in a process of its own."""
    return subprocess.Popen(
        [sys.executable, "-m", "tumblecal.tui.cli", "capture", step, "--into", label, *flags,
         "--sessions-dir", str(tmp_path)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def capture_on_a_terminal(tmp_path, step: str, seconds: str) -> str:
    """What `tumblecal capture` shows on a terminal's stderr (a pty) while it records."""
    return on_a_terminal(
        "capture", step, "--into", "live", "--driver", "simulator", "--speed", "60",
        "--seconds", seconds, "--sessions-dir", str(tmp_path), stream="stderr",
    )  # fmt: skip


def test_the_progress_line_shows_coverage_live(tmp_path) -> None:
    shown = capture_on_a_terminal(tmp_path / "tumble", "tumble", "180")
    shares = [
        (int(accel), int(mag))
        for accel, mag in re.findall(r"accel (\d+)% mag (\d+)% of the sphere", shown)
    ]
    assert len(shares) >= 2, shown
    assert shares[-1][0] > shares[0][0]  # it fills in as the sensor turns
    assert shares[-1][1] > 50
    # a rest turns nothing: its line counts samples only
    rest = capture_on_a_terminal(tmp_path / "rest", "gyro-bias", "90")
    assert "gyro-bias:" in rest
    assert "sphere" not in rest


def test_a_tumble_capture_of_a_sensor_lying_still_claims_no_coverage(tmp_path) -> None:
    """About the middle of a rest's noise the directions point everywhere: a sphere fit there
    fixes no centre, so the capture says it covered nothing rather than most of the sphere."""
    rng = np.random.default_rng(4)
    lying = np.array([20, -300, 950, 100, 200, -300, 0, 0, 0]) + rng.integers(-2, 3, (500, 9))
    with PtyBNO055(BNO055Chip(lying)) as chip:
        result = run_cli(
            "capture", "tumble", "--into", "bench", "--port", chip.path, "--seconds", "1",
            "--sessions-dir", str(tmp_path),
        )  # fmt: skip
    assert result.returncode == 0, result.stderr
    for sensor in ("accel", "mag"):
        assert f"{sensor} coverage: none yet, the samples fix no centre (turn it)" in result.stdout


def test_capture_from_the_chip_into_a_session(emulator, tmp_path) -> None:
    result = run_cli(
        "capture", "tumble", "--into", "bench", "--port", emulator.path, "--seconds", "0.5",
        "--sessions-dir", str(tmp_path),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "captured" in result.stdout
    assert "step tumble" in result.stdout
    assert "accel coverage:" in result.stdout
    assert "mag coverage:" in result.stdout
    session = only_session(tmp_path)
    assert session.device["driver"] == "bno055-uart"
    assert session.device["chip_ids"]["chip"] == "0xA0"
    assert session.steps["tumble"]["status"] == "complete"
    table = session.read_raw("tumble")
    assert 3 <= len(table.data) <= 55  # 0.5 s at 100 Hz, never faster
    for row in table.data[:, 1:10]:  # every row is a sample the chip measured
        assert np.any(np.all(row == COUNTS, axis=1))
    assert run_cli("check", str(session.path)).returncode == 0


def test_an_unplugged_cable_mid_capture_keeps_the_rows(emulator, tmp_path) -> None:
    capture = start_capture(tmp_path, "tumble", "cable", "--port", emulator.path, "--seconds", "20")
    wait_for_rows(tmp_path, "tumble")
    emulator.unplug()
    _out, err = capture.communicate(timeout=30)
    assert capture.returncode == 1, err
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert "Traceback" not in err
    assert "went away" in lines[0]
    assert "reconnect" in lines[0]
    assert "(incomplete)" in lines[0]
    session = only_session(tmp_path)
    record = session.steps["tumble"]
    assert record["status"] == "incomplete"
    kept = len(session.read_raw("tumble").data)
    assert kept > 0
    assert f"{kept} samples kept" in lines[0]
    assert "add --resume to continue it" in lines[0]
    told = run_cli("check", str(session.path)).stdout
    assert told.startswith(f"{session.id}: 1 step, hashes match, 0 revisions, incomplete: tumble")
    assert f"capture tumble --into {session.id} --resume` continues tumble" in told
    # plugged in again, the step goes on where it stopped
    with PtyBNO055(BNO055Chip(COUNTS)) as again:
        flags = ("capture", "tumble", "--into", "cable", "--port", again.path, "--seconds", "0.5",
                 "--sessions-dir", str(tmp_path))  # fmt: skip
        refused = run_cli(*flags)
        assert refused.returncode == 1
        assert "holds an interrupted tumble capture: add --resume" in refused.stderr
        resumed = run_cli(*flags, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert re.search(r"captured \d+ samples more, \d+ in all, into", resumed.stdout)
    record = only_session(tmp_path).steps["tumble"]
    assert record["status"] == "complete"
    assert record["options"]["resumed_at_rows"] == [kept]
    assert record["samples"] > kept
    assert run_cli("check", str(session.path)).returncode == 0


@pytest.mark.parametrize(
    ("number", "said"),
    [(signal.SIGINT, "interrupted"), (signal.SIGTERM, "stopped by SIGTERM"),
     (signal.SIGHUP, "stopped by SIGHUP")],
)  # fmt: skip
def test_ctrl_c_or_a_stop_signal_keeps_the_rows_and_says_so(
    tmp_path, number: int, said: str
) -> None:
    capture = start_capture(
        tmp_path, "gyro-bias", "rest", "--driver", "simulator", "--seconds", "30"
    )
    wait_for_rows(tmp_path, "gyro-bias")
    capture.send_signal(number)
    _out, err = capture.communicate(timeout=30)
    assert capture.returncode == 128 + number, err
    session = only_session(tmp_path)
    kept = len(session.read_raw("gyro-bias").data)
    assert session.steps["gyro-bias"]["status"] == "incomplete"
    assert f"{said}; {kept} samples kept" in err
    assert err.strip().endswith("add --resume to continue it")
    assert kept > 0


@pytest.mark.parametrize("number", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_a_signal_mid_block_keeps_that_block_and_counts_it(tmp_path, number: int) -> None:
    source = SignalledMidRead(seed=3, step="gyro-bias", speed=20.0, number=number, on_read=3)
    session = Session.create(tmp_path, "held", source.device())
    shown: list[np.ndarray] = []
    with pytest.raises(KeyboardInterrupt) as stopped, HeldStop() as held:
        capture(source, session, "gyro-bias", 30.0, shown.append, held.check)
    assert exit_code(stopped.value) == 128 + number
    assert len(shown) == source.reads == 3  # the block read when the signal came is kept
    table = Session.open(session.path).read_raw("gyro-bias")
    np.testing.assert_array_equal(table.data, np.vstack(shown))
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # handed back


def test_a_flag_only_one_driver_reads_names_it_and_the_app_never_ignores_a_port(
    tmp_path,
) -> None:
    """The app's default is the simulator: beside it, a --port once recorded simulated rows.
    A pipe as --port is a program's printed lines."""
    parser = build_parser()

    def source(*argv: str) -> str:
        args = parser.parse_args(argv)
        check_source_flags(args)
        return source_name(args)

    assert source("app") == "simulated BNO055 (seed 0, 1x speed)"
    assert source("app", "--port", "/dev/ttyUSB0") == (
        "BNO055 over UART on /dev/ttyUSB0, 100 samples/s"
    )
    assert source("app", "--driver", "lines", "--port", "/dev/ttyUSB0").startswith("text lines")
    assert source("capture", "tumble", "--into", "x", "--hid", "2341:8036") == "USB-HID 2341:8036"
    assert source("app", "--hid", "2341:8036", "--hid-report", "0x03:float32be:_,gx,gy,gz") == (
        "USB-HID 2341:8036, report 3:float32be:_,gx,gy,gz"
    )
    assert source("capture", "tumble", "--into", "x", "--port", "-") == "text lines piped in"
    os.mkfifo(tmp_path / "imu")
    assert source("app", "--port", str(tmp_path / "imu")) == (
        f"text lines a program writes to {tmp_path / 'imu'}"
    )
    said = "the simulator driver takes none: leave it out, or give --driver bno055"
    with pytest.raises(SessionError, match=said):
        source("app", "--driver", "simulator", "--port", "/dev/ttyUSB0")


def test_a_second_signal_does_not_wait_for_the_block() -> None:
    with HeldStop() as held:
        os.kill(os.getpid(), signal.SIGTERM)
        assert isinstance(held.pending, Stopped)  # held, not raised
        with pytest.raises(Stopped):
            os.kill(os.getpid(), signal.SIGTERM)  # as in a hung source's read: raised at once


# hidapi's `hid` module as the HID driver uses it, put first on the path: this machine has no
# USB. Each read returns the next report of the file FAKE_HID_REPORTS names (hex, one a line),
# then none, as a bridge gone quiet.
FAKE_HIDAPI = """
import os, time

class device:
    def open(self, vendor_id, product_id):
        with open(os.environ["FAKE_HID_REPORTS"]) as listed:
            self.reports = [bytes.fromhex(line) for line in listed.read().split()]

    def open_path(self, path):
        self.open(0, 0)

    def read(self, max_length, timeout_ms=0):
        if self.reports:
            time.sleep(0.002)
            return list(self.reports.pop(0))[:max_length]
        time.sleep(timeout_ms / 1000)
        return []

    def close(self):
        pass
"""


def test_a_bridges_own_report_layout_is_captured_as_declared(tmp_path) -> None:
    """A bridge sending report id 3: its clock in ms as a uint32, then the gyroscope in dps as
    float32, with a report of another id now and then: its rows are the rates, timed by its
    clock, 10 ms apart, however the host read them."""
    (tmp_path / "fake").mkdir()
    (tmp_path / "fake" / "hid.py").write_text(FAKE_HIDAPI)
    rng = np.random.default_rng(0)
    rates = np.float32([0.5, -0.25, 1.0] + 0.05 * rng.normal(size=(300, 3)))
    reports = [
        bytes([3]) + struct.pack("<I3f", 5000 + 10 * k, *rate) for k, rate in enumerate(rates)
    ]
    reports[100:100] = [bytes([4]) + bytes(8)]
    (tmp_path / "reports.hex").write_text("\n".join(r.hex() for r in reports))
    env = {"PYTHONPATH": str(tmp_path / "fake"), "FAKE_HID_REPORTS": str(tmp_path / "reports.hex")}
    result = run_cli(
        "capture", "gyro-bias", "--into", "bridge", "--hid", "2341:8036",
        "--hid-report", "3:float32:t_ms=uint32,gx,gy,gz", "--units", "gyro=1", "--seconds", "3",
        "--sessions-dir", str(tmp_path / "s"), env=env,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "skipped 1 malformed line(s) or report(s), the last 'report id 4, where the " in (
        result.stderr
    )
    (folder,) = (tmp_path / "s").iterdir()
    session = Session.open(folder)
    assert session.device["report"] == {
        "id": 3, "offset": 1, "fields": ["t_ms", "gx", "gy", "gz"], "field_format": "<f",
        "layout": "3:float32:t_ms=uint32,gx,gy,gz",
    }  # fmt: skip
    table = session.read_raw("gyro-bias")
    assert table.columns == ("t_s", "gx", "gy", "gz")
    np.testing.assert_allclose(table.get("gx", "gy", "gz"), rates, rtol=1e-7)
    np.testing.assert_allclose(table.get("t_s")[:, 0], np.arange(len(rates)) * 0.01, atol=1e-9)
    said = re.search(r"bias \(dps\): x (\S+) .* y (\S+) .* z (\S+) ", result.stdout)
    assert said is not None, result.stdout
    np.testing.assert_allclose([float(v) for v in said.groups()], rates.mean(axis=0), atol=6e-4)


def test_a_report_layout_that_cannot_be_read_is_a_usage_error(tmp_path) -> None:
    result = run_cli("capture", "tumble", "--hid", "2341:8036", "--hid-report", "1:int8:ax,ay,az")
    assert result.returncode == 2
    assert "argument --hid-report: field type 'int8': give one of int16" in result.stderr


def test_capture_refusals_are_one_line(tmp_path) -> None:
    for args, words in (
        (["--port", "/dev/tumblecal-absent"], "cannot open /dev/tumblecal-absent"),
        ([], "needs --port"),
        (["--driver", "replay"], "needs --from"),
        (["--driver", "lines"], "needs --port"),
        (["--port", "/dev/null", "--rate", "500"], "1 to 200 samples/s"),
        (["--driver", "hid", "--hid", "2341:8036"], "cannot open the HID device 2341:8036"),
        (["--driver", "hid", "--hid", "zz"], "VID:PID in hex"),
        (["--driver", "simulator", "--resume"], "no session x to resume"),
        (["--driver", "simulator", "--port", "/dev/ttyUSB0"], "--port is for --driver bno055 or"),
        (["--port", "/dev/ttyUSB0", "--hid", "2341:8036"], "--hid is for --driver hid, and the"),
        (["--driver", "lines", "--port", "/dev/x", "--from", "y"], "--from is for --driver replay"),
        (["--driver", "simulator", "--rate", "50"], "--rate is for --driver bno055, lines or hid"),
        (["--port", "/dev/x", "--speed", "10"], "--speed is for --driver simulator or replay"),
        (["--port", "/dev/x", "--columns", "ax,ay,az"], "--columns is for --driver lines, and"),
        (["--port", "/dev/x", "--hid-report", "0:int16:ax,ay,az"], "--hid-report is for --driver"),
        (["--driver", "simulator", "--resume", "--location", "52,0"], "replay SESSION --location"),
    ):
        result = run_cli("capture", "tumble", "--into", "x", "--sessions-dir", str(tmp_path), *args)
        assert result.returncode == 1, result.stderr
        assert words in result.stderr
        assert len(result.stderr.strip().splitlines()) == 1
    example = str(ROOT / "sessions" / "20261214T004925Z-example-interrupted")
    result = run_cli(
        "capture", "ellipse2d", "--into", "x", "--driver", "replay", "--from", example,
        "--sessions-dir", str(tmp_path),
    )  # fmt: skip
    assert result.returncode == 1, result.stderr
    assert "has no ellipse2d step to replay" in result.stderr
    result = run_cli("capture", "wobble", "--into", "x", "--driver", "simulator")
    assert result.returncode == 1
    assert "wobble" in result.stderr
    assert not any(tmp_path.iterdir())


def test_a_location_is_recorded_with_a_captured_magnetometer_step(tmp_path) -> None:
    flags = ("--driver", "simulator", "--speed", "20", "--seconds", "2", "--location", "52.2,0.12")
    flags += ("--sessions-dir", str(tmp_path))
    result = run_cli("capture", "minmax", "--into", "placed", *flags)
    assert result.returncode == 0, result.stderr
    (made,) = tmp_path.iterdir()
    recorded = Session.open(made).steps["minmax"]["options"]["local_field"]
    assert recorded == local_field(52.2, 0.12, 0, recorded["year"]).to_dict()
    rest = run_cli("capture", "gyro-bias", "--into", "placed", *flags)
    assert rest.returncode == 1
    assert "this source reads t_s, gx, gy, gz: leave it out" in rest.stderr
    assert set(Session.open(made).steps) == {"minmax"}


def test_the_app_refuses_flags_that_name_no_source_before_it_starts(tmp_path) -> None:
    # said at once, in one line, not at the first capture inside the app
    for args, words in (
        (["--driver", "bno055"], "--driver bno055 needs --port"),
        (["--driver", "lines"], "--driver lines needs --port"),
        (["--driver", "hid", "--hid", "zz"], "VID:PID in hex"),
        (["--driver", "replay"], "--driver replay needs --from SESSION"),
        (["--driver", "replay", "--from", "nowhere"], "no session nowhere"),
        (["--library", "pjrc"], "--library is for a board running MotionCal's sketch"),
    ):
        result = run_cli("app", "--sessions-dir", str(tmp_path), *args)
        assert result.returncode == 1, result.stderr
        assert words in result.stderr
        assert len(result.stderr.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())


def test_the_app_without_a_terminal_says_so_and_names_the_headless_capture(tmp_path) -> None:
    # from a script's pipe or cron it drew escape codes into the file and waited for keys
    result = run_cli("app", "--sessions-dir", str(tmp_path))
    assert result.returncode == 1
    assert result.stdout == ""
    (line,) = result.stderr.strip().splitlines()
    assert "the app needs a terminal" in line
    assert "tumblecal capture STEP --into LABEL" in line
    assert not any(tmp_path.iterdir())


def test_captures_in_two_terminals_into_one_session_keep_every_step(tmp_path) -> None:
    flags = ("--into", "bench", "--driver", "simulator", "--sessions-dir", str(tmp_path))
    assert run_cli("capture", "minmax", *flags, "--seconds", "0.5").returncode == 0
    (folder,) = tmp_path.iterdir()
    long = subprocess.Popen(
        [sys.executable, "-m", "tumblecal.tui.cli", "capture", "gyro-drift", *flags,
         "--seconds", "20"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 30
        while "gyro-drift" not in Session.open(folder).steps:
            assert time.monotonic() < deadline, long.stderr
            time.sleep(0.1)
        # the same step from a second terminal is refused, and said why, in one line
        for extra in ((), ("--resume",)):
            same = run_cli("capture", "gyro-drift", *flags, "--seconds", "0.5", *extra)
            assert same.returncode == 1
            assert same.stderr.strip().splitlines() == [
                f"tumblecal: error: gyro-drift in {folder.name} is being recorded by another "
                "tumblecal right now: let that capture end (or stop it), or record into another "
                "session"
            ]
        other = run_cli("capture", "gyro-bias", *flags, "--seconds", "0.5")
        assert other.returncode == 0, other.stderr
        listing = run_cli("sessions", "--json", "--sessions-dir", str(tmp_path))
        assert [entry["status"] for entry in json.loads(listing.stdout)] == ["recording"]
        assert long.poll() is None  # the other step began and ended inside the long one
    finally:
        _out, err = long.communicate(timeout=60)
    assert long.returncode == 0, err
    steps = Session.open(folder).steps
    assert sorted(steps) == ["gyro-bias", "gyro-drift", "minmax"]
    assert {record["status"] for record in steps.values()} == {"complete"}
    check = run_cli("check", str(folder))
    assert check.stdout.startswith(f"{folder.name}: 3 steps, hashes match")


def test_emulate_serves_a_port_that_capture_reads(tmp_path) -> None:
    emulate = subprocess.Popen(
        [sys.executable, "-m", "tumblecal.tui.cli", "emulate", "--seconds", "20"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert emulate.stdout is not None
        port = emulate.stdout.readline().split()[3]
        result = run_cli(
            "capture", "tumble", "--into", "emu", "--port", port, "--seconds", "0.3",
            "--sessions-dir", str(tmp_path),
        )  # fmt: skip
        assert result.returncode == 0, result.stderr
        data = only_session(tmp_path).read_raw("tumble").data
        assert len(data) > 10
        assert np.ptp(data[:, 1:4], axis=0).max() > 0
    finally:
        emulate.send_signal(signal.SIGINT)
        emulate.wait(timeout=10)
    assert emulate.returncode == 0


def test_a_rest_served_longer_than_its_simulation_is_simulated_that_long() -> None:
    """Looped, a 10 min drift capture from the emulator was its first minute ten times over."""
    rate = 100
    served = emulate_commands.emulated_chip("gyro-drift", 0, 150.0)
    assert len(served.counts) == 150 * rate
    minutes = served.counts[: 60 * rate, 6:], served.counts[60 * rate : 120 * rate, 6:]
    assert not np.array_equal(*minutes)
    assert len(emulate_commands.emulated_chip("gyro-drift", 0, 0.0).counts) == 60 * rate
    tumble = emulate_commands.emulated_chip("tumble", 0, 150.0)  # the tumble loops, as before
    assert len(tumble.counts) == 40 * rate
    assert tumble.resting_rows is None


def test_the_emulated_chip_reads_gravity_and_the_field_through_the_gyro_steps() -> None:
    """It read zeros there, |a| 0.000 g, as no BNO055 does: lying flat at rest, its gravity
    points up; each 180 deg turn, about x, then y, then z, turns it over and back."""
    steps, truth, _ = simulate_session(0, every_axis=True)
    accel, mag = (truth["sensors"][s] for s in ("accel", "mag"))

    def corrected(rows: np.ndarray, sensor: dict) -> np.ndarray:  # by the true calibration
        return rows @ np.array(sensor["A"]).T + np.array(sensor["b"])

    rest = emulate_commands.emulated_chip("gyro-bias", 0, 0.0).counts
    np.testing.assert_allclose(corrected(rest[:, :3], accel).mean(axis=0), [0, 0, 1], atol=0.003)
    field = np.linalg.norm(corrected(rest[:, 3:6], mag), axis=1).mean()
    assert field == pytest.approx(mag["reference_magnitude"], rel=0.003)
    served = emulate_commands.emulated_chip("gyro-scale", 0, 0.0).counts
    turn = steps["gyro-scale"].data[:, -1]
    ends = [np.flatnonzero(turn == k)[-10:] for k in (1, 2, 3)]  # each turn's closing rest
    up = [corrected(served[rows, :3], accel).mean(axis=0) for rows in ends]
    np.testing.assert_allclose(up, [[0, 0, -1], [0, 0, 1], [0, 0, 1]], atol=0.02)


def test_the_2d_points_are_no_step_to_emulate() -> None:
    """Served, the chip read zeros on every axis: a capture of nothing."""
    result = run_cli("emulate", "--step", "ellipse2d")
    assert result.returncode == 1
    assert result.stderr.startswith(
        "tumblecal: error: ellipse2d is the lab's simulated points, which no sensor reads"
    )
    played = "six-position, minmax, gyro-bias, gyro-drift, gyro-scale, tumble, tumble-validation"
    assert result.stderr.strip().endswith(f"emulate one of {played}")


def test_turns_captured_headless_from_the_chip_give_every_axis_its_scale(tmp_path) -> None:
    """The emulator plays the simulated turns about x, y and z once, then rests, as a person
    turns the sensor and sets it down; the capture has no `turn` marks, and each turn is found."""
    emulate = subprocess.Popen(
        [sys.executable, "-m", "tumblecal.tui.cli", "emulate", "--step", "gyro-scale",
         "--seconds", "60"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert emulate.stdout is not None
        announced = emulate.stdout.readline()
        assert announced.endswith("playing gyro-scale once (12 s), then resting\n")
        result = run_cli(
            "capture", "gyro-scale", "--into", "turns", "--port", announced.split()[3],
            "--seconds", "14", "--sessions-dir", str(tmp_path),
        )  # fmt: skip
        assert result.returncode == 0, result.stderr
    finally:
        emulate.send_signal(signal.SIGINT)
        emulate.wait(timeout=10)
    # the capture ends with each turn it holds, as the app shows a turn marked with t
    turns = result.stdout.splitlines()[1:]
    assert [line.split(":")[0] for line in turns] == ["  turn 1", "  turn 2", "  turn 3"]
    for axis, line in zip("xyz", turns, strict=True):
        angles = {a: float(v) for a, v in re.findall(r"([xyz]) +([+-]\d+\.\d)", line)}
        assert abs(angles[axis]) == pytest.approx(180.0, rel=0.03)
        assert all(abs(v) < 1.0 for other, v in angles.items() if other != axis)
    replayed = run_cli("replay", "turns", "--sessions-dir", str(tmp_path))
    assert replayed.returncode == 0, replayed.stderr
    session = only_session(tmp_path)
    gyro = json.loads((session.path / "calibration.json").read_text())["sensors"]["gyro"]
    assert list(gyro["details"]["measured_angle_deg"]) == ["x", "y", "z"]
    truth = simulate_session(0)[1]["sensors"]["gyro"]
    np.testing.assert_allclose(np.diag(gyro["A"]), np.diag(truth["A"]), rtol=0.005)


def capture_lines(
    tmp_path, lines: list[bytes], step: str = "minmax", columns: str = "t_ms,mx,my,mz", *flags: str
) -> subprocess.CompletedProcess[str]:
    """`capture STEP --driver lines` of a port that sends `lines`, into the session "sketch"."""
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    capture = start_capture(
        tmp_path, step, "sketch", "--driver", "lines", "--port", os.ttyname(slave),
        "--columns", columns, "--seconds", "3", *flags,
    )  # fmt: skip
    sent = b"".join(lines)

    def board() -> None:  # more than the capture reads would block a write of them all
        os.set_blocking(master, False)
        left = memoryview(sent)
        while left and capture.poll() is None:
            try:
                left = left[os.write(master, left[:1024]) :]
            except BlockingIOError:  # the capture reads it as it goes
                time.sleep(0.01)

    try:
        wait_for_rows(tmp_path, step, rows=0)  # the port is open and the step begun
        writer = threading.Thread(target=board, daemon=True)
        writer.start()
        out, err = capture.communicate(timeout=30)
        writer.join()
    finally:
        os.close(master)
        os.close(slave)
    return subprocess.CompletedProcess(capture.args, capture.returncode, out, err)


def test_capture_of_text_lines_from_a_port(tmp_path) -> None:
    lines = [b"%d,%d,%d,%d\r\n" % (10 * k, k, -k, 2 * k) for k in range(50)]
    lines.insert(20, b"1,2,oops\r\n")  # a malformed line: skipped, said, nothing lost
    capture = capture_lines(tmp_path, lines)
    assert capture.returncode == 0, capture.stderr
    assert "skipped 1 malformed line(s) or report(s), the last '1,2,oops'" in capture.stderr
    table = only_session(tmp_path).read_raw("minmax")
    assert table.columns == ("t_s", "mx", "my", "mz")
    np.testing.assert_array_equal(table.data[:, 0], np.arange(50) / 100)
    np.testing.assert_array_equal(table.data[:, 3], 2 * np.arange(50))


def test_a_sketch_printing_m_s2_and_ut_is_captured_in_the_units_it_gives(tmp_path) -> None:
    tumble = simulate_tumble(1200, seed=5, noise_fraction=0.01, counts_per_g=1000, counts_per_ut=16)
    values = np.column_stack([tumble.accel * 9.80665 / 1000, tumble.mag / 16])  # m/s^2, uT
    lines = [  # at 500 Hz, every row within the capture's 3 s
        f"{2 * k},{','.join(f'{v:.4f}' for v in row)}\r\n".encode() for k, row in enumerate(values)
    ]
    where = ("--sessions-dir", str(tmp_path / "told"))
    told = capture_lines(
        tmp_path / "told", lines, "tumble", "t_ms,ax,ay,az,mx,my,mz",
        "--units", "accel=9.80665", "--units", "mag=1",
    )  # fmt: skip
    assert told.returncode == 0, told.stderr
    assert only_session(tmp_path / "told").device["counts_per_unit"] == {"accel": 9.80665, "mag": 1}
    fitted = run_cli("replay", "sketch", "--json", *where)
    assert fitted.returncode == 0, fitted.stderr
    sensors = json.loads(fitted.stdout)["sensors"]
    for sensor in ("accel", "mag"):
        assert not [w for w in sensors[sensor]["warnings"] if "another sensitivity" in w]
    # read as the chip's counts, the fit names the units; stated afterwards, it fits as told
    where = ("--sessions-dir", str(tmp_path / "untold"))
    untold = capture_lines(tmp_path / "untold", lines, "tumble", "t_ms,ax,ay,az,mx,my,mz")
    assert untold.returncode == 0, untold.stderr
    # said as the capture ends, before any fit, from the fields' sizes about their centres
    assert re.search(r"^warning: gravity reads 0\.0\d+ g at 1000 counts per g", untold.stdout, re.M)
    assert "as a log in m/s^2 reads" in untold.stdout
    assert "at 1 per uT, as a log in uT reads" in untold.stdout
    assert "warning" not in told.stdout
    warned = run_cli("replay", "sketch", *where).stdout
    assert re.search(r"about \S+ per g, as a log in m/s\^2 reads", warned), warned
    assert "--units accel=9.80665 (capture, import, replay)" in warned
    assert "--units mag=1 (capture, import, replay)" in warned
    restated = run_cli(
        "replay", "sketch", "--units", "accel=9.80665", "--units", "mag=1", "--json", *where
    )
    assert restated.returncode == 0, restated.stderr
    assert restated.stderr.endswith(  # beside the JSON, which stdout holds alone
        "step tumble: accel at 9.80665 counts per g (was 1000), mag at 1 counts per uT (was 16)\n"
    )
    for sensor, fit in json.loads(restated.stdout)["sensors"].items():
        assert not [w for w in fit["warnings"] if "another sensitivity" in w]
        np.testing.assert_allclose(fit["A"], sensors[sensor]["A"], rtol=1e-9)
        np.testing.assert_allclose(fit["b"], sensors[sensor]["b"], rtol=1e-9, atol=1e-12)
    step = only_session(tmp_path / "untold").steps["tumble"]["options"]
    assert step["counts_per_unit"] == {"accel": 9.80665, "mag": 1}
    assert step["restated"][0]["counts_per_unit"] is None  # the device's, before
    # a capture added to it in other units would join two calibrations' rows: refused, named
    again = capture_lines(
        tmp_path / "told", lines[:200], "tumble", "t_ms,ax,ay,az,mx,my,mz", "--resume"
    )
    assert again.returncode == 1
    assert "was recorded from serial-lines on " in again.stderr
    assert " with --units accel=9.80665 mag=1, this source is serial-lines on " in again.stderr
    # what cannot be said: the chip's own counts, a sensor the source or session lacks
    flags = ("--into", "x", "--sessions-dir", str(tmp_path / "told"))
    chip = run_cli("capture", "tumble", "--driver", "simulator", "--units", "accel=9.8", *flags)
    assert chip.returncode == 1
    assert "the simulator driver's counts are the chip's (1 mg, 1/16 uT, 1/16 dps)" in chip.stderr
    gyro = run_cli("replay", "sketch", "--units", "gyro=1", *where)
    assert gyro.returncode == 1
    assert "--units gyro=...: no step of " in gyro.stderr


def test_a_capture_that_gets_no_rows_says_why_and_leaves_the_step_free(tmp_path) -> None:
    garbage = capture_lines(tmp_path, [b"\xff\xfe at the wrong baud \x00\r\n"] * 30)
    assert garbage.returncode == 1
    (line,) = garbage.stderr.splitlines()
    assert line.startswith("tumblecal: error: no samples arrived in 3 s (skipped 30 malformed")
    assert "check the port, the driver and its flags, then" in line  # bytes came: no chip
    assert list(tmp_path.iterdir()) == []  # the session made for it held nothing: it is gone
    silent = capture_lines(tmp_path, [])  # as a BNO055 on its UART is, until asked
    assert silent.stderr.splitlines() == [
        "tumblecal: error: no samples arrived in 3 s; check the port, the driver and its flags "
        "(a BNO055 on its own UART sends nothing until asked: use --driver bno055), then "
        "capture minmax again"
    ]
    again = capture_lines(tmp_path, [b"%d,%d,%d,%d\r\n" % (10 * k, k, -k, 2 * k) for k in range(9)])
    assert again.returncode == 0, again.stderr
    assert len(only_session(tmp_path).read_raw("minmax").data) == 9


def test_lines_of_other_columns_are_said_at_once_and_leave_no_session(tmp_path) -> None:
    """Lines of six values where --columns names four: said after 20, not after the capture."""
    lines = [b"%d,%d,%d,%d,%d,%d\r\n" % (k, k, k, k, k, k) for k in range(40)]
    result = capture_lines(tmp_path, lines)
    one_line = result.stderr.strip().splitlines()
    assert result.returncode == 1
    assert len(one_line) == 1, result.stderr
    assert "sends lines of 6 values, and 4 columns are asked for (t_ms,mx,my,mz)" in one_line[0]
    assert one_line[0].endswith("; nothing was recorded")
    assert list(tmp_path.iterdir()) == []


def test_with_no_columns_given_the_header_a_sketch_prints_names_them(tmp_path) -> None:
    """A sketch printing accel and mag under a header records a tumble of both, no flag needed."""
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    capture = start_capture(
        tmp_path, "tumble", "sketch", "--driver", "lines", "--port", os.ttyname(slave),
        "--seconds", "1",
    )  # fmt: skip
    try:
        k = 0
        while capture.poll() is None and k < 1000:  # a header now and then, as some sketches do
            block = b"".join(b"%d,%d,%d,%d,%d,%d,%d\r\n" % (10 * i, i, -i, 9, 2 * i, 3, -i)
                             for i in range(k, k + 10))  # fmt: skip
            os.write(master, b"t_ms,ax,ay,az,mx,my,mz\r\n" + block)
            k += 10
            time.sleep(0.1)
        err = capture.communicate(timeout=30)[1]
    finally:
        os.close(master)
        os.close(slave)
    assert capture.returncode == 0, err
    table = only_session(tmp_path).read_raw("tumble")
    assert table.columns == ("t_s", "ax", "ay", "az", "mx", "my", "mz")
    np.testing.assert_array_equal(table.data[:, 4], 2 * table.data[:, 1])  # mx: each row's own
    np.testing.assert_allclose(table.data[:, 0], table.data[:, 1] / 100)  # t_ms, as seconds


@pytest.mark.parametrize(
    ("step", "columns", "said"),
    [
        ("gyro-bias", "ax,ay,az,mx,my,mz", "gyro-bias needs the gyroscope's gx, gy, gz, and"),
        ("six-position", "t_ms,mx,my,mz", "six-position needs the accelerometer's ax, ay, az,"),
        ("tumble", "gx,gy,gz", "the accelerometer's ax, ay, az or the magnetometer's mx, my,"),
    ],
)
def test_a_step_its_source_cannot_record_is_refused_before_anything_is_made(
    tmp_path, step, columns, said
) -> None:
    """A gyroscope's rest from a sketch that prints accel and mag would record for its whole
    length, then fit nothing: said before the first row, with the flag that fixes it."""
    master, slave = os.openpty()
    try:
        result = run_cli(
            "capture", step, "--into", "sketch", "--driver", "lines", "--port",
            os.ttyname(slave), "--columns", columns, "--seconds", "30",
            "--sessions-dir", str(tmp_path),
        )  # fmt: skip
    finally:
        os.close(master)
        os.close(slave)
    assert result.returncode == 1
    (line,) = result.stderr.splitlines()
    assert said in line
    assert f"reads {', '.join(columns.replace('t_ms,', '').split(','))}: name its values" in line
    assert line.endswith("with --columns, or have the sketch print them; nothing was recorded")
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_ends_the_capture_with_every_row_it_took(tmp_path) -> None:
    """The operating system refuses the raw file past 150 kB (RLIMIT_FSIZE: what a full disk
    does to a write, without needing one): one line, the rows on disk kept, then resumed."""

    folder = ["--sessions-dir", str(tmp_path)]
    simulated = ["--driver", "simulator", "--speed", "50"]
    full = run_cli(
        "capture", "tumble", "--into", "disk", *simulated, "--seconds", "3000", *folder,
        file_limit=150_000,
    )  # fmt: skip
    assert full.returncode == 1
    (line,) = full.stderr.splitlines()
    assert "tumble.csv: cannot be written (File too large): free space on its disk" in line
    kept = int(re.search(r"; (\d+) samples kept in \S+ step tumble \(incomplete\)", line)[1])
    assert line.endswith("add --resume to continue it")
    session = only_session(tmp_path)
    assert len(session.read_raw("tumble").data) == kept  # every whole row on disk, and said
    resumed = run_cli("capture", "tumble", "--into", "disk", *simulated, "--seconds", "50",
                      "--resume", *folder)  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    table = Session.open(session.path).read_raw("tumble")
    assert len(table.data) > kept
    assert np.all(np.diff(table.data[:, 0]) > 0)  # one recording, its time going on
    assert run_cli("check", "disk", *folder).returncode == 0


def test_a_chip_that_resets_mid_capture_is_set_up_again_and_said(emulator, tmp_path) -> None:
    capture = start_capture(tmp_path, "tumble", "glitch", "--port", emulator.path, "--seconds", "3")
    wait_for_rows(tmp_path, "tumble", rows=5)
    emulator.power_glitch()
    _out, err = capture.communicate(timeout=60)
    assert capture.returncode == 0, err
    assert "the chip reset 1 time(s) during the capture and was set up again" in err
    table = only_session(tmp_path).read_raw("tumble")
    axes = table.get("ax", "ay", "az", "mx", "my", "mz", "gx", "gy", "gz")
    assert all(any(np.all(row == COUNTS, axis=1)) for row in axes)  # every row a real sample


def test_a_sessions_profile_goes_into_the_chips_registers(emulator, tmp_path) -> None:
    example = ROOT / "sessions" / "20261214T004922Z-example-bench"
    exported = tmp_path / "profile.json"
    assert (
        run_cli(
            "export", str(example), "--format", "bno055-profile", "-o", str(exported)
        ).returncode
        == 0
    )
    wanted = bytes(json.loads(exported.read_text())["bytes"])
    result = run_cli("profile", "--port", emulator.path, "--write", str(example))
    assert result.returncode == 0, result.stderr
    assert bytes(emulator.chip.page0[0x55:0x6B]) == wanted
    result = run_cli("profile", "--port", emulator.path)
    assert result.returncode == 0, result.stderr
    assert wanted.hex(" ").upper() in result.stdout
    assert "mag radius" in result.stdout
    # beside the session's: what differs, field by field, after the chip's offsets moved
    fields = json.loads(exported.read_text())["fields"]
    moved = fields["acc_offset"][0] - 7
    emulator.chip.page0[0x55:0x57] = moved.to_bytes(2, "little", signed=True)
    result = run_cli("profile", "--port", emulator.path, "--compare", str(example))
    assert result.returncode == 0, result.stderr
    lines = {line.split("  ")[1]: line for line in result.stdout.splitlines()[3:8]}
    assert lines["acc offset"].endswith("(+7 +0 +0)"), lines
    assert lines["mag radius"].endswith("(+0)")
    assert f"{moved:>7d}" in lines["acc offset"]
    # a calibration changed by hand after its replay never reaches the chip
    edited = tmp_path / example.name
    shutil.copytree(example, edited)
    calibration = json.loads((edited / "calibration.json").read_text())
    calibration["sensors"]["accel"]["b"][0] += 0.1
    (edited / "calibration.json").write_text(json.dumps(calibration))
    emulator.chip.page0[0x55:0x6B] = bytes(22)
    refused = run_cli("profile", "--port", emulator.path, "--write", str(edited))
    assert refused.returncode == 1
    assert "calibration.json's accel is not revision 0003's tumble fit" in refused.stderr
    assert bytes(emulator.chip.page0[0x55:0x6B]) == bytes(22)


def test_a_profile_without_a_gyro_fit_keeps_the_chips_own_gyro_offsets(emulator, tmp_path) -> None:
    where = fields_only_session(tmp_path / "sessions")
    gyro = (-3, 12, 250)  # the chip's own fusion calibration, written earlier
    emulator.chip.page0[0x61:0x67] = b"".join(v.to_bytes(2, "little", signed=True) for v in gyro)
    before = bytes(emulator.chip.page0[0x55:0x6B])
    result = run_cli("profile", "--port", emulator.path, "--compare", "fields-only", *where)
    assert result.returncode == 0, result.stderr
    lines = {line.split("  ")[1]: line for line in result.stdout.splitlines()[3:8]}
    assert lines["gyr offset"].endswith("-   (no fit in the session)"), lines
    assert re.search(r"\((?:[+-]\d+ ){2}[+-]\d+\)$", lines["acc offset"]), lines  # differences
    assert bytes(emulator.chip.page0[0x55:0x6B]) == before  # compared, not written
    result = run_cli("profile", "--port", emulator.path, "--write", "fields-only", *where)
    assert result.returncode == 0, result.stderr
    assert "kept the chip's own gyr offset: the session has no fit for them" in result.stdout
    written = profile_fields(bytes(emulator.chip.page0[0x55:0x6B]))
    assert written["gyr_offset"] == list(gyro)
    assert 900 < written["acc_radius"][0] < 1100  # 1 g in mg: the session's fit went in
    assert written["mag_offset"] != profile_fields(before)["mag_offset"]


def test_a_tumble_capture_ends_saying_where_the_accelerometer_was_held_still(tmp_path) -> None:
    result = run_cli(
        "capture", "tumble", "--into", "bench", "--driver", "simulator", "--speed", "20",
        "--seconds", "10", "--sessions-dir", str(tmp_path),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    settle = rf"\({SETTLED_HOLDS} settle the full model\)"
    held = re.search(rf"accel coverage: .*, held still in (\d+) places {settle}", result.stdout)
    assert held is not None, result.stdout
    # the count the default fit then reports, and rests on
    table = only_session(tmp_path).read_raw("tumble")
    fitted = fit_tumble(table.get("ax", "ay", "az"), "accel", 1.0, "g", t_s=table.get("t_s")[:, 0])
    assert int(held.group(1)) == fitted.split["stillness"]["orientations"] >= 4
    # a validation tumble's still samples check the fit, wherever they are: all of it counts
    session = only_session(tmp_path)
    result = run_cli(
        "capture", "tumble-validation", "--into", str(session.path), "--driver", "simulator",
        "--speed", "20", "--seconds", "10", "--sessions-dir", str(tmp_path),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    held = re.search(r"accel coverage: .*, held still in (\d+) places$", result.stdout, re.M)
    assert held is not None, result.stdout
    table = only_session(tmp_path).read_raw("tumble-validation")
    every = live_holds(table.get("ax", "ay", "az"), 100.0, TumbleOptions(holdout=0))
    assert int(held.group(1)) == every


def test_a_tumble_captured_beside_a_validation_one_counts_the_holds_of_every_row(tmp_path) -> None:
    # recorded second, the tumble trains on every row, its validation being the other tumble
    capture = ("--driver", "simulator", "--speed", "20", "--sessions-dir", str(tmp_path))
    first = run_cli("capture", "tumble-validation", "--into", "bench", "--seconds", "6", *capture)
    assert first.returncode == 0, first.stderr
    into = str(only_session(tmp_path).path)
    result = run_cli("capture", "tumble", "--into", into, "--seconds", "10", *capture)
    assert result.returncode == 0, result.stderr
    held = re.search(r"accel coverage: .*, held still in (\d+) places \(18 settle", result.stdout)
    assert held is not None, result.stdout
    replay = run_cli("replay", into, "--json", "--sessions-dir", str(tmp_path))
    fitted = json.loads(replay.stdout)["sensors"]["accel"]
    assert fitted["split"]["mode"] == "separate"
    assert int(held.group(1)) == fitted["split"]["stillness"]["orientations"]


def test_a_capture_whose_field_changed_says_so_at_its_end(tmp_path) -> None:
    # a recorded tumble whose magnetometer reads 12% weaker from halfway (iron moved), played
    # back through the replay driver as a headless capture over SSH would record it
    tumble = simulate_tumble(3000, seed=2, noise_fraction=0.01)
    raw, truth = tumble.sensor("mag")
    mag = raw.copy()
    mag[1500:] = truth.changed(raw[1500:], 0.88)
    source = Session.create(tmp_path / "recorded", "iron")
    columns = ("t_s", "ax", "ay", "az", "mx", "my", "mz")
    units = {name: column_unit(name) for name in columns}
    with source.begin_step("tumble", columns, 100.0, units) as writer:
        writer.append_block(np.column_stack([tumble.t_s, tumble.accel, mag]))
    result = run_cli(
        "capture", "tumble", "--into", "again", "--driver", "replay", "--from", str(source.path),
        "--speed", "100", "--sessions-dir", str(tmp_path / "captured"),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    drift = re.search(
        r"mag coverage: .*, drift ([+-]\d+\.\d)% \(second half vs first\)", result.stdout
    )
    assert drift is not None, result.stdout
    assert -14 < float(drift.group(1)) < -10
    assert "warning: the mag field read" in result.stdout


def test_a_still_or_turning_step_ends_with_what_the_app_shows_of_it(tmp_path) -> None:
    example = ROOT / "sessions" / "20261214T004922Z-example-bench"
    ends = {}
    for step, source in (
        ("six-position", ("--driver", "simulator", "--speed", "20", "--seconds", "24")),
        ("gyro-bias", ("--driver", "simulator", "--speed", "20", "--seconds", "24")),
        # the example's turns, played once through: one line a turn
        ("gyro-scale", ("--driver", "replay", "--from", str(example), "--speed", "50")),
    ):
        result = run_cli(
            "capture", step, "--into", "steps", *source, "--sessions-dir", str(tmp_path)
        )
        assert result.returncode == 0, result.stderr
        ends[step] = result.stdout.splitlines()[1:]
    session = only_session(tmp_path)
    assert ends["six-position"] == ["  sides held: +x ✓  -x ✓  +y ✓  -y ✓  +z ✓  -z ✓   (6 of 6)"]
    rest = session.read_raw("gyro-bias").get("gx", "gy", "gz") / 16  # the BNO055's LSB per dps
    (bias,) = ends["gyro-bias"]
    assert bias.startswith("  bias (dps): x ")
    shown = [float(v) for v in re.findall(r"[xyz] ([+-]\d+\.\d+) ±", bias)]
    np.testing.assert_allclose(shown, rest.mean(axis=0), atol=6e-4)
    turns = ends["gyro-scale"]
    assert [line.split(":")[0] for line in turns] == ["  turn 1", "  turn 2", "  turn 3"]
    fitted = json.loads((example / "fits" / "0003" / "gyro-scale.json").read_text())
    measured = fitted["sensors"]["gyro"]["details"]["measured_angle_deg"]
    for axis, line in zip("xyz", turns, strict=True):
        angles = dict(re.findall(r"([xyz]) +([+-]\d+\.\d)", line))
        assert float(angles[axis]) == pytest.approx(measured[axis], abs=0.5)
        assert all(abs(float(a)) < 0.5 for other, a in angles.items() if other != axis)


def test_a_capture_as_json_says_in_numbers_what_its_lines_say(tmp_path) -> None:
    """For scripts: the session and rows it went to, the coverage, a rest's bias, each turn's
    angle and the session's calibration on a validation tumble, as one JSON object."""
    where = ("--sessions-dir", str(tmp_path))
    flags = ("--into", "scripted", "--driver", "simulator", "--speed", "20", *where)

    def captured(step: str, *more: str) -> dict:
        result = run_cli("capture", step, "--json", *more)
        assert result.returncode == 0, result.stderr
        return json.loads(result.stdout)

    tumble = captured("tumble", "--seconds", "40", *flags)
    session = only_session(tmp_path)
    assert (tumble["id"], tumble["path"]) == (session.id, str(session.path))
    assert tumble["samples"] == tumble["added"] == len(session.read_raw("tumble").data)
    assert tumble["status"] == "complete"
    assert tumble["calibration_check"] is None  # nothing fitted yet
    accel, mag = tumble["coverage"]["accel"], tumble["coverage"]["mag"]
    assert accel["holds_target"] == SETTLED_HOLDS <= accel["holds"]
    assert 0.9 <= accel["sections_share"] <= 1
    assert 0.9 <= mag["sections_share"] <= 1
    assert 0.5 < mag["fit_error_pct"] < 2
    assert not mag["drifting"]
    assert run_cli("replay", "scripted", *where).returncode == 0
    checked = captured("tumble-validation", "--seconds", "20", *flags)["calibration_check"]
    assert checked["revision"] == "0001"
    fit = Session.open(session.path).read_calibration()["sensors"]["mag"]
    raw = Session.open(session.path).read_raw("tumble-validation").get("mx", "my", "mz")
    norms = np.linalg.norm(raw @ np.array(fit["A"]).T + fit["b"], axis=1)
    rms = 100 * np.sqrt(np.mean((norms / fit["reference_magnitude"] - 1) ** 2))
    assert checked["norm_error_rms_pct"]["mag"] == pytest.approx(rms, rel=1e-9)
    assert 0.5 < checked["norm_error_rms_pct"]["accel"] < 2
    rest = captured("gyro-bias", "--seconds", "24", *flags)["quality"]
    rates = Session.open(session.path).read_raw("gyro-bias").get("gx", "gy", "gz") / 16
    means = [rest["bias_dps"][axis]["mean"] for axis in "xyz"]
    np.testing.assert_allclose(means, rates.mean(axis=0), atol=1e-3)
    assert rest["moving"] is False
    example = ROOT / "sessions" / "20261214T004922Z-example-bench"
    replayed = ("--driver", "replay", "--from", str(example), "--speed", "50")
    turns = captured("gyro-scale", "--into", "scripted", *replayed, *where)["quality"]["turns"]
    fitted = json.loads((example / "fits" / "0003" / "gyro-scale.json").read_text())
    measured = fitted["sensors"]["gyro"]["details"]["measured_angle_deg"]
    assert [axis for axis in measured] == ["x", "y", "z"]
    for turn, axis in zip(turns, measured, strict=True):
        assert turn["turned_deg"][axis] == pytest.approx(measured[axis], abs=0.5)
    assert [turn["rows"][0] for turn in turns] == sorted(turn["rows"][0] for turn in turns)


def test_a_resume_from_a_replay_played_to_its_end_says_so(tmp_path) -> None:
    example = ROOT / "sessions" / "20261214T004922Z-example-bench"
    flags = ("tumble", "--into", "copy", "--driver", "replay", "--from", str(example))
    where = ("--speed", "1000", "--seconds", "1000", "--sessions-dir", str(tmp_path))
    assert run_cli("capture", *flags, *where).returncode == 0
    again = run_cli("capture", *flags, *where, "--resume")
    assert again.returncode == 1
    session = only_session(tmp_path)
    held = session.steps["tumble"]["samples"]
    assert again.stderr.strip() == (
        f"tumblecal: error: the replay of {example} (1000x speed) has no rows after the {held} "
        f"that tumble in {session.id} holds: nothing was added, and the step is as it was"
    )
    assert session.steps["tumble"]["status"] == "complete"


def test_sides_missed_are_added_with_resume_to_the_recorded_six_position(tmp_path) -> None:
    flags = ("--into", "sides", "--driver", "simulator", "--speed", "20")
    where = ("--sessions-dir", str(tmp_path))
    assert run_cli("capture", "six-position", "--seconds", "12", *flags, *where).returncode == 0
    failed = run_cli("replay", "sides", *where)
    assert failed.returncode == 1
    assert "missing" in failed.stderr
    session = only_session(tmp_path)
    advice = f"(`tumblecal capture six-position --into {session.id} --resume`, or space in the app,"
    assert advice in failed.stderr
    again = run_cli("capture", "six-position", "--seconds", "30", *flags, *where)
    assert again.returncode == 1
    assert "add --resume to record more into it" in again.stderr
    added = run_cli("capture", "six-position", "--seconds", "30", "--resume", *flags, *where)
    assert added.returncode == 0, added.stderr
    assert " more, " in added.stdout
    assert "(6 of 6)" in added.stdout
    fitted = run_cli("replay", "sides", *where)
    assert fitted.returncode == 0, fitted.stderr
    session = only_session(tmp_path)
    assert session.verify() == ([], [])
    assert session.steps["six-position"]["options"]["added_at_rows"] != []


def test_turns_added_to_a_recorded_gyro_scale_are_numbered_after_those_kept(tmp_path) -> None:
    """Stopped in the y turn: the fit leaves it out and says so; --resume adds turns, and a
    source that numbers its own (the simulator) has them numbered on from those recorded."""
    flags = ("--into", "turns", "--driver", "simulator", "--speed", "20")
    where = ("--sessions-dir", str(tmp_path))
    assert run_cli("capture", "gyro-scale", "--seconds", "6", *flags, *where).returncode == 0
    fitted = run_cli("replay", "turns", *where)
    assert fitted.returncode == 0, fitted.stderr
    assert "the turn about y (at +" in fitted.stdout
    assert "was still turning when its recording ended: it is left out" in fitted.stdout
    first = only_session(tmp_path).read_raw("gyro-scale").get("turn")[:, 0]
    added = run_cli("capture", "gyro-scale", "--seconds", "20", "--resume", *flags, *where)
    assert added.returncode == 0, added.stderr
    session = only_session(tmp_path)
    turns = session.read_raw("gyro-scale").get("turn")[:, 0]
    np.testing.assert_array_equal(turns[: len(first)], first)
    assert turns[len(first)] == first.max() + 1
    assert np.all(np.diff(turns) >= 0)
    assert session.steps["gyro-scale"]["options"]["added_at_rows"] == [len(first)]
    # the simulator turned x and y again: the turns added give their scales, and z's
    refitted = run_cli("replay", "turns", *where)
    assert refitted.returncode == 0, refitted.stderr
    gyro = json.loads((session.path / "calibration.json").read_text())["sensors"]["gyro"]
    assert list(gyro["details"]["measured_angle_deg"]) == ["x", "y", "z"]
    assert "more than one turn is about the x axis" in refitted.stdout


def test_a_marked_turn_holding_two_turns_ends_with_a_line_for_each(tmp_path) -> None:
    """Marked `t` once for turns about x and y, then again for z: the capture's end lines are
    the three turns the fit takes, each with its own axis's angle; the rest before the first
    mark (turn 0) is no turn, as it is none to the fit."""
    session = Session.create(tmp_path, "turns", {})
    parts = [(0, np.zeros((100, 3)))]
    for mark, axis in ((1, 0), (1, 1), (2, 2)):
        rates = np.zeros((400, 3))
        rates[100:300, axis] = 90.0 * 16  # 180 deg at the BNO055's 16 counts/dps
        parts.append((mark, rates))
    rows = np.vstack([rates for _, rates in parts])
    marks = np.concatenate([np.full(len(rates), mark) for mark, rates in parts])
    columns = ["t_s", "gx", "gy", "gz", "turn"]
    with session.begin_step("gyro-scale", columns, 100.0, {}) as writer:
        writer.append_block(np.column_stack([np.arange(len(rows)) / 100, rows, marks]))
    table = session.read_raw("gyro-scale")
    lines = capture_summary.quality_lines("gyro-scale", table, session)
    assert [line.split(":")[0] for line in lines] == ["  turn 1", "  turn 2", "  turn 3"]
    for axis, line in zip("xyz", lines, strict=True):
        angles = dict(re.findall(r"([xyz]) +([+-]\d+\.\d)", line))
        assert float(angles[axis]) == pytest.approx(180.0, abs=0.5)
        assert all(float(a) == 0.0 for other, a in angles.items() if other != axis)


def test_ports_name_a_usb_adapters_ids_to_tell_the_sensor_by(monkeypatch, capsys) -> None:
    adapter = ListPortInfo("/dev/ttyUSB0")
    adapter.description, adapter.vid, adapter.pid = "CP2102 USB to UART", 0x10C4, 0xEA60
    adapter.serial_number = "0001"
    builtin = ListPortInfo("/dev/ttyS0")  # no USB ids: its description alone
    monkeypatch.setattr(profile_commands.list_ports, "comports", lambda: [builtin, adapter])
    monkeypatch.setitem(sys.modules, "hid", types.SimpleNamespace(enumerate=list))  # no bridge
    assert profile_commands.run_ports(argparse.Namespace()) == 0
    assert capsys.readouterr().out.splitlines() == [
        "/dev/ttyS0              n/a",
        "/dev/ttyUSB0            CP2102 USB to UART  USB 10c4:ea60 serial 0001",
    ]
    # a Raspberry Pi's own UART alone: its BNO055 may be on I2C, whose script's lines are piped
    monkeypatch.setattr(profile_commands.list_ports, "comports", lambda: [builtin])
    assert profile_commands.run_ports(argparse.Namespace()) == 0
    assert capsys.readouterr().out.splitlines() == [
        "/dev/ttyS0              n/a",
        "a BNO055 on I2C has no port: pipe the lines its script prints,",
        "  python3 -u read_imu.py | tumblecal capture tumble --port - --into LABEL",
    ]


def test_ports_name_a_usb_hid_bridges_ids_and_paths(monkeypatch, capsys) -> None:
    """hidapi lists a bridge once for each interface, its path as bytes."""
    listed = [
        {"vendor_id": 0x2341, "product_id": 0x8036, "path": b"/dev/hidraw4",
         "manufacturer_string": "Arduino LLC", "product_string": "Arduino Leonardo"},
        {"vendor_id": 0x2341, "product_id": 0x8036, "path": b"/dev/hidraw3",
         "manufacturer_string": "Arduino LLC", "product_string": "Arduino Leonardo"},
        {"vendor_id": 0x16C0, "product_id": 0x0486, "path": b"/dev/hidraw5",
         "manufacturer_string": "", "product_string": None},
    ]  # fmt: skip
    monkeypatch.setitem(sys.modules, "hid", types.SimpleNamespace(enumerate=lambda: listed))
    monkeypatch.setattr(profile_commands.list_ports, "comports", list)
    assert profile_commands.run_ports(argparse.Namespace()) == 0
    assert capsys.readouterr().out.splitlines() == [
        "no serial ports found (a pyserial URL such as socket://host:port works too)",
        "USB-HID, for --driver hid (--hid VID:PID, or --hid PATH for one interface):",
        "/dev/hidraw3            Arduino LLC Arduino Leonardo  USB 2341:8036",
        "/dev/hidraw4            Arduino LLC Arduino Leonardo  USB 2341:8036",
        "/dev/hidraw5            n/a  USB 16c0:0486",
    ]


def test_ports_without_hidapis_library_lists_the_serial_ports_alone(monkeypatch, capsys) -> None:
    def unloadable() -> list[dict[str, object]]:
        raise OSError("libhidapi-hidraw.so.0: cannot open shared object file")

    monkeypatch.setitem(sys.modules, "hid", types.SimpleNamespace(enumerate=unloadable))
    adapter = ListPortInfo("/dev/ttyUSB0")
    adapter.description, adapter.vid, adapter.pid = "CP2102 USB to UART", 0x10C4, 0xEA60
    monkeypatch.setattr(profile_commands.list_ports, "comports", lambda: [adapter])
    assert profile_commands.run_ports(argparse.Namespace()) == 0
    assert capsys.readouterr().out.splitlines() == [
        "/dev/ttyUSB0            CP2102 USB to UART  USB 10c4:ea60",
    ]


def test_a_terminal_without_the_marks_shows_question_marks_and_the_capture_stands(
    tmp_path,
) -> None:
    # an ASCII or Latin-1 terminal (an old robot image's locale) cannot show `✓` or `│`
    ascii_only = {"PYTHONIOENCODING": "ascii"}
    flags = ("--into", "plain", "--driver", "simulator", "--speed", "50", "--seconds", "24")
    result = run_cli(
        "capture", "six-position", *flags, "--sessions-dir", str(tmp_path), env=ascii_only
    )
    assert result.returncode == 0, result.stderr
    assert "  sides held: +x ?  -x ?  +y ?  -y ?  +z ?  -z ?   (6 of 6)" in result.stdout
    session = only_session(tmp_path)
    assert session.steps["six-position"]["status"] == "complete"
    rest = tmp_path / "rest.csv"
    rates = np.random.default_rng(1).normal(0, 2, (600, 3)).round()
    np.savetxt(rest, np.column_stack([np.arange(600) / 100, rates]), delimiter=",",
               header="t_s,gx,gy,gz", comments="")  # fmt: skip
    plot = run_cli("fit", "gyro-drift", str(rest), "--plot", env=ascii_only)
    assert plot.returncode == 0, plot.stderr
    assert " ? " in plot.stdout  # the plot's frame
    assert "error" not in plot.stderr


def test_lines_a_program_pipes_in_are_captured_to_their_end(tmp_path) -> None:
    """`producer | tumblecal capture STEP --port -`: a sensor on I2C has no serial port, so the
    script reading it prints its lines; --port - is the lines driver, and the pipe's end ends
    the capture with every row, a last line without its line break too."""
    lines = "t_ms,mx,my,mz\n" + "".join(f"{10 * k},{k},{-k},{2 * k}\n" for k in range(50))
    where = ("--sessions-dir", str(tmp_path))
    piped = run_cli("capture", "minmax", "--into", "pipe", "--port", "-", "--seconds", "60",
                    *where, stdin=lines + "500,50,-50,100")  # fmt: skip
    assert piped.returncode == 0, piped.stderr
    assert "captured 51 samples" in piped.stdout
    assert "the input on - ended (the program writing it closed it)" in piped.stderr
    table = only_session(tmp_path).read_raw("minmax")
    np.testing.assert_array_equal(table.data[:, 0], np.arange(51) / 100)
    np.testing.assert_array_equal(table.data[:, 3], 2 * np.arange(51))
    # a program that prints no row: said, and nothing is made
    noise = run_cli("capture", "minmax", "--into", "noise", "--port", "-", *where,
                    stdin="Traceback (most recent call last):\nOSError: [Errno 121]\n")  # fmt: skip
    assert noise.returncode == 1
    assert noise.stderr == (
        "tumblecal: error: the input on - ended before a row came (skipped 2 line(s), the last "
        "'OSError: [Errno 121]'): check what the program writing it prints; nothing was "
        "recorded\n"
    )
    assert not list(tmp_path.glob("*-noise"))
    binary = run_cli("capture", "minmax", "--into", "binary", "--port", "-", *where,
                     stdin="\x7f" * 5000)  # fmt: skip
    assert binary.returncode == 1
    assert "sends no line breaks (4096 bytes without one): does the program writing it print " in (
        binary.stderr
    )


def test_rows_that_come_a_second_apart_are_said_to_be_too_slow(tmp_path) -> None:
    """The CircuitPython simpletest sleeps a second a loop: a tumble of it holds a row a
    second, too few to find a hold in."""
    lines = "t_ms,mx,my,mz\n" + "".join(f"{1000 * k},{k},{-k},{2 * k}\n" for k in range(10))
    where = ("--sessions-dir", str(tmp_path))
    slow = run_cli("capture", "minmax", "--into", "slow", "--port", "-", *where, stdin=lines)
    assert slow.returncode == 0, slow.stderr
    assert "the rows came 1.0 a second (10 over 9.0 s), where a capture wants 10 or more" in (
        slow.stderr
    )
    fast = "t_ms,mx,my,mz\n" + "".join(f"{100 * k},{k},{-k},{2 * k}\n" for k in range(100))
    quick = run_cli("capture", "minmax", "--into", "quick", "--port", "-", *where, stdin=fast)
    assert quick.returncode == 0, quick.stderr
    assert "a second (" not in quick.stderr  # 10 a second


def test_a_terminal_is_no_pipe_and_the_chip_is_never_read_through_one(tmp_path) -> None:
    master, slave = os.openpty()
    tty.setraw(master)
    where = ("--sessions-dir", str(tmp_path))
    try:
        typed = subprocess.run(
            [sys.executable, "-m", "tumblecal.tui.cli", "capture", "minmax", "--into", "t",
             "--port", "-", *where],
            stdin=slave, capture_output=True, text=True, timeout=60,
        )  # fmt: skip
    finally:
        os.close(master)
        os.close(slave)
    assert typed.returncode == 1
    assert "--port - reads the lines a program pipes in" in typed.stderr
    assert "stdin here is the terminal" in typed.stderr
    fifo = tmp_path / "imu"
    os.mkfifo(fifo)
    chip = run_cli("capture", "tumble", "--into", "t", "--driver", "bno055", "--port", str(fifo),
                   *where)  # fmt: skip
    assert chip.returncode == 1
    assert f"{fifo} is a pipe, and the BNO055's protocol asks the chip" in chip.stderr
    app = run_cli("app", "--port", "-", *where)
    assert app.returncode == 1
    assert "the app reads its keys from the terminal, so --port - cannot" in app.stderr


def test_a_raspberry_pis_circuitpython_readings_piped_in_are_captured_in_their_units(
    tmp_path,
) -> None:
    """`python3 bno055_simpletest.py | tumblecal capture tumble --port -`: the library's lines
    name their sensors, and its m/s^2, uT and rad/s are recorded as the device's."""
    tumble = simulate_tumble(40, seed=6, counts_per_g=1000, counts_per_ut=16)
    lines = "".join(
        circuitpython_loop(np.round(a * 9.80665e-3, 4), m / 16, (0.001, 0.0, 0.0))
        for a, m in zip(tumble.accel, tumble.mag, strict=True)
    )
    piped = run_cli("capture", "tumble", "--into", "pi", "--port", "-", "--sessions-dir",
                    str(tmp_path), stdin=lines)  # fmt: skip
    assert piped.returncode == 0, piped.stderr
    assert "captured 40 samples" in piped.stdout
    session = only_session(tmp_path)
    assert session.device["line_format"] == "adafruit_bno055 readings"
    assert session.device["counts_per_unit"] == {"accel": 9.80665, "mag": 1.0, "gyro": np.pi / 180}
    table = session.read_raw("tumble")
    np.testing.assert_allclose(table.get("mx", "my", "mz"), tumble.mag / 16)
    np.testing.assert_allclose(table.get("ax", "ay", "az"), tumble.accel * 9.80665e-3, atol=1e-4)


def test_a_tumble_read_from_the_chip_at_200_hz_calibrates_its_gyroscope(tmp_path) -> None:
    """Through pyserial and the chip's UART protocol, in real time: the gyroscope's scale from
    the turns between the tumble's holds lands near the simulated chip's."""
    steps, truth, _ = simulate_session(0)
    tumble = steps["tumble"]
    counts = tumble.data[:, [tumble.columns.index(c) for c in NINE_AXES[1:]]]
    where = ("--sessions-dir", str(tmp_path))
    with PtyBNO055(BNO055Chip(counts)) as chip:
        result = run_cli("capture", "tumble", "--into", "gyro", "--port", chip.path,
                         "--rate", "200", "--seconds", "24", *where)  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert run_cli("replay", "gyro", *where).returncode == 0
    gyro = only_session(tmp_path).read_calibration()["sensors"]["gyro"]
    assert gyro["source"]["step"] == "tumble"
    expected = 1 / np.array(truth["sensors"]["gyro"]["scale"])
    # read in real time, the host's reads wander with its load: five runs of this 24 s tumble
    # landed 0.09% to 0.35% off, where the nominal scale is 1.45% off
    assert np.abs(np.array(gyro["details"]["scale"]) / expected - 1).max() < 0.006
    # and the calibrated turns carry gravity nearer the next hold's than the nominal scale does:
    # 0.24 to 0.78 of it over nine runs, two of which wandered past the slip warning's 0.8 deg
    # (the simulated slips' test holds the warning to its threshold, deterministically)
    validation = gyro["metrics"]["validation"]
    assert validation["gravity_error_deg_rms"] < 0.9 * validation["nominal_error_deg_rms"]
