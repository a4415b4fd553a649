"""A session's calibration set on an autopilot over MAVLink as a user runs it: `send --device
mavlink` through pyserial to an emulated ArduPilot or PX4 on a pty, the vehicle's values saved
before, and the values it holds after applied as its own code applies them."""

import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink.mavparm import MAVParmDict

from tests.autopilots import ardupilot_compass, px4_magnetometer, qgc_rows
from tests.conftest import run_cli
from tumblecal.algorithms.autopilot import (
    ARDUPILOT,
    AUTOPILOTS,
    PX4,
    autopilot_parameters,
    parameter_value,
    uncalibrated_parameters,
)
from tumblecal.algorithms.ellipsoid import fibonacci_sphere
from tumblecal.algorithms.simulate import device_counts
from tumblecal.drivers.mavlink_emulator import EmulatedAutopilot, PtyAutopilot


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """A simulated session, its truth and its calibration file."""
    sessions = tmp_path_factory.mktemp("s")
    where = ("--sessions-dir", str(sessions))
    made = run_cli("simulate", "session", "--seed", "5", "--label", "sim", *where)
    assert made.returncode == 0, made.stderr
    (folder,) = sessions.iterdir()
    truth = json.loads((folder / "truth.json").read_text())["sensors"]
    return where, truth, json.loads((folder / "calibration.json").read_text())


def send_to(
    port: str, backup: Path, where: tuple[str, ...], *flags: str
) -> subprocess.CompletedProcess[str]:
    """`tumblecal send sim --device mavlink` to the vehicle on `port`, its values saved first
    to `backup`."""
    return run_cli(
        "send", "sim", "--device", "mavlink", "--port", port, "--backup", str(backup), *flags,
        *where,
    )  # fmt: skip


def distortion_pct(corrected: np.ndarray, magnitude: float) -> float:
    return float(100 * np.sqrt(np.mean((np.linalg.norm(corrected, axis=1) / magnitude - 1) ** 2)))


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_the_vehicle_holds_the_exported_parameters_and_keeps_its_old_ones(
    simulated, autopilot, tmp_path
):
    where, truth, calibration = simulated
    first = 1 if autopilot == "ardupilot" else 0
    blank = uncalibrated_parameters(AUTOPILOTS[autopilot], first)
    exported = tmp_path / "exported"
    assert run_cli("export", "sim", "--format", autopilot, "-o", str(exported),
                   *where).returncode == 0  # fmt: skip
    backup = tmp_path / "before"
    with PtyAutopilot(EmulatedAutopilot(autopilot, blank, system=3)) as vehicle:
        sent = send_to(vehicle.path, backup, where)
    assert sent.returncode == 0, sent.stderr
    held = vehicle.autopilot.values
    said = "19 parameters on ArduPilot" if autopilot == "ardupilot" else "18 parameters on PX4"
    assert f"set {said} (system 3)" in sent.stdout
    assert f"its values before are in {backup}" in sent.stdout
    if autopilot == "ardupilot":
        wanted, kept = MAVParmDict(), MAVParmDict()
        assert wanted.load(str(exported))
        assert kept.load(str(backup))
        magnetometer = ardupilot_compass(held, reading_ut(truth) * 10) / 10
    else:
        wanted = {row[2]: float(row[3]) for row in qgc_rows(exported.read_text())}
        kept = {row[2]: float(row[3]) for row in qgc_rows(backup.read_text())}
        assert {row[0] for row in qgc_rows(backup.read_text())} == {"3"}  # its system id
        magnetometer = px4_magnetometer(held, reading_ut(truth) / 100) * 100
    # the float32 the export's file reads as, and the vehicle's values before, to load back
    assert {n: float(np.float32(v)) for n, v in wanted.items()} == held
    assert dict(kept) == blank
    fit = calibration["sensors"]["mag"]
    counts = device_counts(calibration["device"])["mag"]
    own = reading_ut(truth) * counts @ np.array(fit["A"]).T + fit["b"]
    reference = fit["reference_magnitude"]
    assert distortion_pct(magnetometer, reference) == pytest.approx(
        distortion_pct(own, reference), abs=1e-3
    )
    assert distortion_pct(own, reference) < 1.0


def reading_ut(truth: dict) -> np.ndarray:
    """Noise-free readings of the simulated magnetometer in every direction, uT."""
    mag = truth["mag"]
    F = mag["reference_magnitude"]
    return (F * fibonacci_sphere(2000)) @ np.array(mag["D"]).T + np.array(mag["B"]) * F


def test_a_sensor_the_vehicle_lacks_sets_nothing(simulated, tmp_path) -> None:
    where, _, _ = simulated
    backup = tmp_path / "before.param"
    with PtyAutopilot(EmulatedAutopilot("ardupilot", uncalibrated_parameters(ARDUPILOT, 1))) as v:
        refused = send_to(v.path, backup, where, "--instance", "2")
    assert refused.returncode == 1
    assert refused.stderr.strip().splitlines() == [
        "tumblecal: error: ArduPilot (system 1) has no COMPASS_OFS2_X, COMPASS_OFS2_Y, "
        "COMPASS_OFS2_Z, ...: it has no sensor numbered 2 (or its firmware predates these "
        "parameters); give --instance in its numbering (1 to 3); nothing was set"
    ]
    assert v.autopilot.sets == 0
    assert not backup.exists()


def test_a_parameter_that_never_comes_back_is_named_and_the_old_values_kept(
    simulated, tmp_path
) -> None:
    where, _, _ = simulated
    backup = tmp_path / "before.params"
    blank = uncalibrated_parameters(PX4, 0)
    deaf = EmulatedAutopilot("px4", blank, deaf_to=["CAL_ACC0_YOFF"])
    with PtyAutopilot(deaf) as vehicle:
        sent = send_to(vehicle.path, backup, where)
    assert sent.returncode == 1
    assert sent.stderr.strip().splitlines() == [
        "tumblecal: error: 1 of 18 parameters did not come back from the vehicle at the value "
        f"set (CAL_ACC0_YOFF): send again; its values before are in {backup}"
    ]
    assert {row[2]: float(row[3]) for row in qgc_rows(backup.read_text())} == blank
    assert vehicle.autopilot.sets == 17


class PulledOnSet(PtyAutopilot):
    """A vehicle whose cable is pulled as the first parameter is set."""

    def exchange(self, received: bytes, now: float) -> bytes:
        answer = super().exchange(received, now)
        if self.autopilot.sets:
            self._stop.set()  # serve no more, and the host's next read fails
            os.close(self._master)
            return b""
        return answer


def test_an_unplugged_cable_while_setting_says_where_the_old_values_are(
    simulated, tmp_path
) -> None:
    where, _, _ = simulated
    backup = tmp_path / "before.param"
    blank = uncalibrated_parameters(ARDUPILOT, 1)
    with PulledOnSet(EmulatedAutopilot("ardupilot", blank)) as vehicle:
        sent = send_to(vehicle.path, backup, where)
    assert sent.returncode == 1
    (line,) = sent.stderr.strip().splitlines()
    assert line.endswith(f"; its values before are in {backup}"), line
    kept = MAVParmDict()
    assert kept.load(str(backup))
    assert dict(kept) == blank


def test_the_flags_of_the_other_device_are_refused(simulated) -> None:
    where, _, _ = simulated
    for flags, said in (
        (("--instance", "1"), "--instance is for --device mavlink"),
        (("--device", "mavlink", "--library", "pjrc"), "--library is for --device motioncal"),
        (("--device", "mavlink", "--library", "adafruit"), "--library is for --device motioncal"),
        (("--backup", "x.param"), "--backup is for --device mavlink"),
    ):
        refused = run_cli("send", "sim", "--port", "/dev/null", *flags, *where)
        assert refused.returncode == 1
        assert said in refused.stderr


def test_emulate_serves_an_autopilot_that_send_sets(simulated, tmp_path) -> None:
    where, _, _ = simulated
    emulate = subprocess.Popen(
        [sys.executable, "-m", "tumblecal.tui.cli", "emulate", "--device", "px4"],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert emulate.stdout is not None
        said = emulate.stdout.readline()
        assert said.startswith("PX4 over MAVLink on /dev/pts/")
        port = said.split()[4]
        sent = send_to(port, tmp_path / "b.params", where)
        assert sent.returncode == 0, sent.stderr
        assert "set 18 parameters on PX4 (system 1)" in sent.stdout
    finally:
        emulate.send_signal(signal.SIGINT)
        emulate.wait(timeout=10)
    assert emulate.returncode == 0


def test_profile_shows_what_the_vehicle_holds_beside_what_send_would_set(simulated) -> None:
    where, _, calibration = simulated
    held = uncalibrated_parameters(PX4, 0)
    held["CAL_MAG0_XOFF"] = 0.25  # calibrated once, by PX4's own
    with PtyAutopilot(EmulatedAutopilot("px4", held, system=2)) as vehicle:
        alone = run_cli("profile", "--device", "mavlink", "--port", vehicle.path)
        beside = run_cli("profile", "--device", "mavlink", "--port", vehicle.path,
                         "--compare", "sim", *where)  # fmt: skip
        write = run_cli("profile", "--device", "mavlink", "--port", vehicle.path,
                        "--write", "sim", *where)  # fmt: skip
    assert alone.returncode == 0, alone.stderr
    lines = alone.stdout.splitlines()
    assert lines[0] == f"PX4 (system 2) on {vehicle.path} holds:"
    assert lines[1].split() == ["CAL_MAG0_XOFF", "0.25"]
    assert len(lines) == 1 + 18
    assert vehicle.autopilot.sets == 0
    assert beside.returncode == 0, beside.stderr
    wanted = autopilot_parameters(calibration, PX4).values()
    rows = {line.split()[0]: line.split()[1:] for line in beside.stdout.splitlines()[2:20]}
    assert rows["CAL_MAG0_XOFF"] == ["0.25", parameter_value(wanted["CAL_MAG0_XOFF"])]
    assert set(rows) == set(wanted)
    assert write.returncode == 1
    assert "send sim --device mavlink" in write.stderr
    refused = run_cli("profile", "--port", "/dev/null", "--instance", "1")
    assert refused.returncode == 1
    assert "--instance is for --device mavlink" in refused.stderr


def validation_lines(stdout: str) -> dict[str, list[str]]:
    """profile's validation lines: sensor -> its numbers (the vehicle's, the session's)."""
    lines = stdout.split("norm RMS % about each one's mean field:\n", 1)[1].splitlines()[:2]
    return {line.split()[0]: re.findall(r"(\d+\.\d+) \(", line) for line in lines}


def test_profile_holds_the_vehicles_calibration_to_the_sessions_validation_samples(
    simulated,
) -> None:
    where, _, calibration = simulated
    shown = {}
    for name, held in (
        ("uncalibrated", uncalibrated_parameters(ARDUPILOT, 1)),
        ("sent", autopilot_parameters(calibration, ARDUPILOT).values()),
    ):
        with PtyAutopilot(EmulatedAutopilot("ardupilot", held)) as vehicle:
            beside = run_cli("profile", "--device", "mavlink", "--port", vehicle.path,
                             "--compare", "sim", *where)  # fmt: skip
        assert beside.returncode == 0, beside.stderr
        shown[name] = validation_lines(beside.stdout)
        assert max(len(line) for line in beside.stdout.splitlines() if "samples" in line) <= 80
    # the session's own parameters, read back from the vehicle: the same spread as its file's
    vehicle, session = (float(v) for v in shown["sent"]["mag"])
    assert vehicle == pytest.approx(session, abs=0.002)
    assert session < 1.5
    # a vehicle never calibrated leaves the tumble's ellipsoid as it is
    assert float(shown["uncalibrated"]["mag"][0]) > 10 * session
    assert float(shown["uncalibrated"]["accel"][0]) > 10 * float(shown["sent"]["accel"][1])
    assert shown["uncalibrated"]["mag"][1] == shown["sent"]["mag"][1]


def test_a_changed_residual_table_is_refused_not_compared(tmp_path) -> None:
    where = ("--sessions-dir", str(tmp_path / "s"))
    assert run_cli("simulate", "session", "--label", "own", *where).returncode == 0
    (folder,) = (tmp_path / "s").iterdir()
    table = folder / "fits" / "0001" / "residuals" / "tumble-validation.csv"
    table.write_text(table.read_text().replace("mag,", "accel,", 1))
    with PtyAutopilot(EmulatedAutopilot("px4", uncalibrated_parameters(PX4, 0))) as vehicle:
        refused = run_cli("profile", "--device", "mavlink", "--port", vehicle.path,
                          "--compare", "own", *where)  # fmt: skip
    assert refused.returncode == 1
    (line,) = refused.stderr.strip().splitlines()
    assert "tumble-validation.csv" in line, line


def test_a_vehicle_served_on_tcp_as_ardupilots_sitl_is_reached_by_its_url(
    simulated, tmp_path
) -> None:
    """ArduPilot's SITL serves MAVLink on a TCP port (5760): `--port socket://HOST:PORT` reaches
    it, and a simulated vehicle takes a calibration with no hardware at all."""
    where, _, _ = simulated
    first = uncalibrated_parameters(ARDUPILOT, 1)
    autopilot = EmulatedAutopilot("ardupilot", first, system=7)
    server = socket.create_server(("127.0.0.1", 0))
    finished = threading.Event()

    def serve() -> None:  # one ground station at a time, as SITL's first serial port
        connection, _ = server.accept()
        connection.settimeout(0.02)
        with connection:
            while not finished.is_set():
                try:
                    received = connection.recv(4096)
                except TimeoutError:
                    received = b""
                else:
                    if not received:  # it hung up
                        return
                answer = autopilot.exchange(received, time.monotonic())
                if answer:
                    connection.sendall(answer)

    vehicle = threading.Thread(target=serve, daemon=True)
    vehicle.start()
    url = f"socket://127.0.0.1:{server.getsockname()[1]}"
    try:
        sent = send_to(url, tmp_path / "before.param", where)
    finally:
        finished.set()
        vehicle.join(timeout=5)
        server.close()
    assert sent.returncode == 0, sent.stderr
    assert f"set 19 parameters on ArduPilot (system 7) on {url}: each came back" in sent.stdout
    exported = tmp_path / "exported.param"
    assert run_cli("export", "sim", "--format", "ardupilot", "-o", str(exported),
                   *where).returncode == 0  # fmt: skip
    wanted = MAVParmDict()
    assert wanted.load(str(exported))
    assert autopilot.values == {n: float(np.float32(v)) for n, v in wanted.items()}
