"""Session commands as a user runs them: a round trip, and every bad input refused cleanly."""

import csv
import datetime
import hashlib
import io
import json
import os
import re
import select
import shlex
import shutil
import signal
import stat
import subprocess
import sys
import threading
import time
from importlib import resources
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from tests.conftest import fields_only_session, run_cli, tumble_only_session
from tests.sources import adafruit_loop
from tumblecal.algorithms.export import profile_fields
from tumblecal.algorithms.local_field import decimal_year, local_field
from tumblecal.algorithms.replay import MethodComparison
from tumblecal.algorithms.session.directory import Session
from tumblecal.algorithms.session.names import column_unit
from tumblecal.algorithms.simulate import simulate_session
from tumblecal.algorithms.split import split_samples
from tumblecal.algorithms.tables import MOTIONCAL_COUNTS, read_table
from tumblecal.tui.report import methods_text

DURATIONS = [
    "--duration",
    "tumble=24",
    "--duration",
    "tumble-validation=8",
    "--duration",
    "gyro-drift=6",
    "--duration",
    "minmax=8",
]


@pytest.fixture(scope="module")
def simulated(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("sessions")
    result = run_cli(
        "simulate",
        "session",
        "--seed",
        "5",
        "--label",
        "round-trip",
        "--sessions-dir",
        str(folder),
        *DURATIONS,
    )
    assert result.returncode == 0, result.stderr
    (path,) = folder.iterdir()
    return path


def fresh_copy(simulated: Path, tmp_path: Path) -> Path:
    target = tmp_path / "sessions" / simulated.name
    shutil.copytree(simulated, target)
    return target


def snapshot(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def schema() -> dict:
    text = resources.files("tumblecal.algorithms").joinpath("calibration.schema.json").read_text()
    return json.loads(text)


def test_round_trip(simulated, tmp_path) -> None:
    session = fresh_copy(simulated, tmp_path)
    folder = str(session.parent)
    for expected in ("0002", "0003"):
        result = run_cli("replay", session.name, "--sessions-dir", folder, "--json")
        assert result.returncode == 0, result.stderr
        assert json.loads(result.stdout)["revision"] == expected
    assert sorted(p.name for p in (session / "fits").iterdir()) == ["0001", "0002", "0003"]
    text = run_cli("replay", session.name, "--sessions-dir", folder).stdout
    assert re.search(r"\ngyro-bias    gyro  gyro-bias +bias x ", text)  # the numbers, not a name
    # the simulated minute's rest is short of its bias instability's floor, and says so
    assert re.search(r"gyro-drift +gyro +gyro-drift +1 warning\(s\)  drift x [+-]\d+\.\d  y ", text)
    assert "\n    ARW x " in text
    assert re.search(r"gyro-scale +gyro +gyro-scale +scale x \d\.\d{4}  y ", text)
    outputs = {}
    for fmt in ("json", "c-header", "bno055-profile", "ros-yaml"):
        out = tmp_path / f"export.{fmt}"
        result = run_cli("export", str(session), "--format", fmt, "-o", str(out))
        assert result.returncode == 0, result.stderr
        outputs[fmt] = out.read_text()
    calibration = json.loads(outputs["json"])
    jsonschema.validate(calibration, schema())
    assert calibration == json.loads((session / "calibration.json").read_text())
    assert "static const float tumblecal_mag_A[3][3]" in outputs["c-header"]
    assert "corrected = A * raw + b" in outputs["c-header"]
    if shutil.which("gcc"):
        compiled = subprocess.run(
            ["gcc", "-x", "c", "-fsyntax-only", "-"],
            input=outputs["c-header"],
            text=True,
            capture_output=True,
        )
        assert compiled.returncode == 0, compiled.stderr
    profile = json.loads(outputs["bno055-profile"])
    data = bytes(profile["bytes"])
    assert len(data) == 22
    assert bytes.fromhex(profile["hex"]) == data
    values = [int.from_bytes(data[i : i + 2], "little", signed=True) for i in range(0, 22, 2)]
    fields = profile["fields"]
    assert values == [
        *fields["acc_offset"],
        *fields["mag_offset"],
        *fields["gyr_offset"],
        *fields["acc_radius"],
        *fields["mag_radius"],
    ]
    assert profile_fields(data) == fields  # what `tumblecal profile` prints from the chip
    assert 900 < fields["acc_radius"][0] < 1100  # 1 g in mg
    yaml_lines = dict(
        line.split(": ", 1)
        for line in outputs["ros-yaml"].splitlines()
        if not line.startswith("#") and line
    )
    assert len(json.loads(yaml_lines["SM"])) == 9
    assert len(json.loads(yaml_lines["bias"])) == 3


def test_export_to_stdout_and_to_a_missing_folder(simulated, tmp_path) -> None:
    result = run_cli("export", str(simulated), "--format", "ros-yaml", "-o", "-", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("# tumblecal calibration")
    assert "SM:" in result.stdout
    assert "wrote ros-yaml" in result.stderr  # the data alone on stdout
    assert not (tmp_path / "-").exists()
    result = run_cli("export", str(simulated), "-o", str(tmp_path / "absent" / "c.json"))
    one_line_error(result, "does not exist")
    assert list(tmp_path.iterdir()) == []  # no stray temporary file


def ros_sm(text: str) -> np.ndarray:
    """The SM matrix of an imu_calib YAML."""
    (line,) = [line for line in text.splitlines() if line.startswith("SM: ")]
    return np.array(json.loads(line[4:])).reshape(3, 3)


def test_an_export_converts_at_the_counts_the_fit_read_the_log_at(tmp_path) -> None:
    # the course's simulated tumble counts as an ICM-20948 does: 16383.5 per g
    log = tmp_path / "icm.csv"
    assert (
        run_cli(
            "simulate", "tumble", "--samples", "2000", "--seed", "4", "--out", str(log)
        ).returncode
        == 0
    )
    where = ("--sessions-dir", str(tmp_path / "sessions"))
    imported = ("import", str(log), "--step", "tumble", "--sensor", "accel", "--into")
    assert run_cli(*imported, "told", "--units", "accel=16384", *where).returncode == 0
    assert run_cli("replay", "told", *where).returncode == 0
    told = Session.open(next((tmp_path / "sessions").glob("*-told")))
    calibration = told.read_calibration()
    assert calibration["device"]["counts_per_unit"] == {"accel": 16384}
    A = np.array(calibration["sensors"]["accel"]["A"])
    exported = run_cli("export", "told", "--format", "ros-yaml", "-o", "-", *where).stdout
    np.testing.assert_allclose(ros_sm(exported), 16384 * A, rtol=1e-8)  # about the identity
    assert np.allclose(np.diag(ros_sm(exported)), 1, atol=0.1)
    # stated after the fit: each revision's export reads at the counts its own fit read
    assert run_cli(*imported, "later", *where).returncode == 0
    assert run_cli("replay", "later", *where).returncode == 0
    assert run_cli("replay", "later", "--units", "accel=16384", *where).returncode == 0
    later = Session.open(next((tmp_path / "sessions").glob("*-later")))
    assert "counts_per_unit" not in later.device  # the import's: none stated
    first, second = (
        run_cli(
            "export", "later", "--revision", revision, "--format", "ros-yaml", "-o", "-", *where
        )
        for revision in ("0001", "0002")
    )
    assert "SM = 1000 A" in first.stdout
    assert "SM = 16384 A" in second.stdout
    np.testing.assert_allclose(ros_sm(second.stdout), ros_sm(exported), rtol=1e-8)


def test_an_export_the_disk_refuses_says_to_free_space_or_write_elsewhere(
    simulated, tmp_path
) -> None:
    out = tmp_path / "calibration.json"
    result = run_cli("export", str(simulated), "-o", str(out), file_limit=1000)
    one_line_error(result, f"{out}: cannot be written (File too large)")
    assert result.stderr.rstrip().endswith(
        "free space on its disk, or give a file on another disk or folder"
    )
    assert list(tmp_path.iterdir()) == []  # neither the file nor a part of it


def test_an_export_needing_a_sensor_the_session_lacks_names_the_step_to_record(tmp_path) -> None:
    where = fields_only_session(tmp_path / "sessions")
    out = tmp_path / "profile.json"
    result = run_cli("export", "fields-only", "--format", "bno055-profile", "-o", str(out), *where)
    one_line_error(result, "needs a gyro calibration", "record a gyro-bias or nine-axis tumble")
    assert "`tumblecal profile --write`, which keeps the chip's own gyro fields" in result.stderr
    assert not out.exists()
    result = run_cli("export", "fields-only", "--format", "ros-yaml", "-o", str(out), *where)
    assert result.returncode == 0, result.stderr


def test_a_nine_axis_tumble_gives_the_profile_the_gyroscopes_offsets_too(tmp_path) -> None:
    where = tumble_only_session(tmp_path / "sessions")
    out = tmp_path / "profile.json"
    result = run_cli("export", "tumble-only", "--format", "bno055-profile", "-o", str(out), *where)
    assert result.returncode == 0, result.stderr
    profile = json.loads(out.read_text())
    assert profile["kept_from_chip"] == []
    _, truth, _ = simulate_session(0)  # the simulator's seed
    bias = np.array(truth["sensors"]["gyro"]["bias_dps"]) * 16  # LSB of 1/16 dps
    # the holds' bias, rounded to whole LSB: within one of the truth's, as it wanders
    assert np.abs(np.array(profile["fields"]["gyr_offset"]) - bias).max() <= 1.5


def test_a_validation_tumble_captured_headless_is_checked_against_the_calibration(
    tmp_path,
) -> None:
    where = ("--sessions-dir", str(tmp_path))
    flags = ("--into", "check", "--driver", "simulator", "--speed", "20", *where)
    for command in (
        ("capture", "tumble", "--seconds", "40", *flags),
        ("replay", "check", *where),
        ("capture", "tumble-validation", "--seconds", "20", *flags),
    ):
        result = run_cli(*command)
        assert result.returncode == 0, result.stderr
    found = re.search(
        r"calibration 0001 on these samples: norm error RMS accel (\d\.\d\d)% of (\d+) still, "
        r"mag (\d\.\d\d)% of (\d+)\n",
        result.stdout,
    )
    assert found, result.stdout
    (folder,) = tmp_path.iterdir()
    session = Session.open(folder)
    mag = session.read_calibration()["sensors"]["mag"]
    raw = session.read_raw("tumble-validation").get("mx", "my", "mz")
    norms = np.linalg.norm(raw @ np.array(mag["A"]).T + mag["b"], axis=1)
    norms /= mag["reference_magnitude"]
    assert found[3] == f"{100 * np.sqrt(np.mean((norms - 1) ** 2)):.2f}"
    assert int(found[4]) == len(raw)
    assert 0 < int(found[2]) < len(raw)  # the tumble's still samples only
    assert 0.5 < float(found[1]) < 2.0
    # another board's min/max into the same session: that calibration says nothing of it
    other = run_cli("capture", "minmax", "--seconds", "20", "--seed", "9", *flags)
    assert other.returncode == 0, other.stderr
    assert "captured" in other.stdout
    assert "calibration 0001" not in other.stdout


def test_the_methods_are_compared_on_the_same_samples(simulated, tmp_path) -> None:
    session = fresh_copy(simulated, tmp_path)
    before = snapshot(session)
    result = run_cli("compare", str(session), "--json")
    assert result.returncode == 0, result.stderr
    compared = {c["sensor"]: c for c in json.loads(result.stdout)["sensors"]}
    assert snapshot(session) == before  # nothing written
    # the magnetometer's methods share the default's split: each one's own validation figure
    for method in ("default", "ils"):
        replayed = run_cli("replay", str(session), "--method", method, "--json")
        mag = json.loads(replayed.stdout)["sensors"]["mag"]["metrics"]["validation"]
        assert np.isclose(compared["mag"]["validation_pct"][method], mag["norm_rms_pct"])
    # the accelerometer's holds joined by quick turns: the course's ILS fits the motion too,
    # and on the still samples the default validates better
    accel = compared["accel"]
    assert accel["still"]
    assert accel["validation_pct"]["default"] < accel["validation_pct"]["ils"]
    text = run_cli("compare", str(session)).stdout
    assert re.search(r"^accel  default +\d+\.\d{3} +\d+\.\d{3}  best$", text, re.MULTILINE)
    assert f"{accel['samples']} still validation samples" in text
    bare = tmp_path / "bare"
    Session.create(bare, "none", {})
    (empty,) = bare.iterdir()
    one_line_error(run_cli("compare", str(empty)), "has no tumble step")


def test_every_method_the_printed_figure_cannot_tell_from_the_lowest_is_marked_best() -> None:
    """The simulated magnetometer's fits differ past the third decimal: only Li-Griffiths
    was marked best, as if it were worth changing methods for."""
    tied = {"default": 1.0412, "ils": 1.0409, "li-griffiths": 1.0406, "minmax": 1.956}
    apart = {"default": 1.0404, "ils": 1.0416, "li-griffiths": 1.0406, "minmax": 1.956}
    for validation, marked in ((tied, ["default", "ils", "li-griffiths"]), (apart, ["default"])):
        comparison = MethodComparison("mag", 907, False, dict(validation), validation, {})
        lines = methods_text("bench", [comparison]).splitlines()
        assert [line.split()[-4] for line in lines if line.endswith("  best")] == marked


def test_a_comparison_validated_on_moving_samples_says_so(tmp_path) -> None:
    # the simulated tumble's holds, shaken through the blocks the default split holds out: too
    # few still samples there, so every method is validated on all of them, motion included
    steps, _, _ = simulate_session(4, {"tumble": 20.0})
    tumble = steps["tumble"]
    data = tumble.data.copy()
    held_out = split_samples(len(data), 0.3, "time", 0).validation
    shake = 300 * np.sin(2 * np.pi * 3 * data[held_out, 0])  # 0.3 g at 3 Hz, in mg
    data[held_out, 1:4] += shake[:, None]
    session = Session.create(tmp_path, "shaken", {})
    units = {name: column_unit(name) for name in tumble.columns}
    with session.begin_step("tumble", tumble.columns, 100.0, units) as writer:
        writer.append_block(data)
    result = run_cli("compare", str(session.path), "--json")
    assert result.returncode == 0, result.stderr
    accel = {c["sensor"]: c for c in json.loads(result.stdout)["sensors"]}["accel"]
    assert not accel["still"]
    text = run_cli("compare", str(session.path)).stdout
    assert f"{accel['samples']} validation samples, motion included)" in text
    replayed = json.loads(run_cli("replay", str(session.path), "--json").stdout)
    assert any("validated on all of them" in w for w in replayed["sensors"]["accel"]["warnings"])


def test_an_earlier_revision_is_exported_and_compared_by_name(simulated, tmp_path) -> None:
    session = fresh_copy(simulated, tmp_path)
    where = ("--sessions-dir", str(session.parent))
    written = json.loads((session / "calibration.json").read_text())
    first = written["revision"]
    assert run_cli("replay", session.name, "--method", "ils", *where).returncode == 0
    old, new = tmp_path / "old.json", tmp_path / "new.json"
    for revision, out in ((str(int(first)), old), (None, new)):  # "1" names 0001
        picked = () if revision is None else ("--revision", revision)
        result = run_cli("export", session.name, *picked, "-o", str(out), *where)
        assert result.returncode == 0, result.stderr
    # rebuilt from that revision's fits: the file its replay wrote, to the byte's meaning
    assert json.loads(old.read_text()) == written
    by_files = run_cli("diff", str(old), str(new), "--json")
    by_name = run_cli("diff", f"{session.name}@{first}", session.name, "--json", *where)
    assert by_name.returncode == 0, by_name.stderr
    assert json.loads(by_name.stdout) == json.loads(by_files.stdout)
    changes = json.loads(by_name.stdout)["sensors"]
    assert changes["mag"]["norm_difference_rms_pct"] > 0
    assert [name for name, change in changes.items() if change["same"]] == ["gyro"]
    text = run_cli("diff", str(old), str(new)).stdout
    assert "gyro: gyro-bias+scale, the same A and b\n" in text  # the ILS left the rates alone
    assert "mag: tumble-default -> tumble-ils\n" in text

    result = run_cli("export", session.name, "--revision", "9", "-o", str(old), *where)
    one_line_error(result, "has no revision 0009", f"it has {first}, ")
    fit = session / "fits" / first / "tumble.json"
    fit.write_text(fit.read_text().replace('"A"', '"A" ', 1))
    result = run_cli("diff", f"{session.name}@{first}", str(new), *where)
    one_line_error(result, "tumble.json", "changed")
    result = run_cli("diff", str(tmp_path / "gone.json"), session.name, *where)
    one_line_error(result, "gone.json: no such file")


def test_an_export_to_a_pipe_or_through_a_link_leaves_them_what_they_were(
    simulated, tmp_path
) -> None:
    # as `-o /dev/null` or `-o /dev/stdout` would: a file renamed over them would replace them
    pipe = tmp_path / "pipe"
    os.mkfifo(pipe)
    received: list[bytes] = []
    reader = threading.Thread(target=lambda: received.append(pipe.read_bytes()), daemon=True)
    reader.start()
    result = run_cli("export", str(simulated), "--format", "c-header", "-o", str(pipe))
    reader.join(timeout=30)
    assert result.returncode == 0, result.stderr
    assert stat.S_ISFIFO(pipe.stat().st_mode)
    assert received[0].startswith(b"/* tumblecal calibration")
    target, link = tmp_path / "calibration.h", tmp_path / "current.h"
    target.write_text("old")
    link.symlink_to(target)
    result = run_cli("export", str(simulated), "--format", "c-header", "-o", str(link))
    assert result.returncode == 0, result.stderr
    assert link.is_symlink()
    assert target.read_text().startswith("/* tumblecal calibration")


def test_apply_reproduces_the_stored_corrected_data(simulated, tmp_path) -> None:
    session = fresh_copy(simulated, tmp_path)
    out = tmp_path / "corrected.csv"
    result = run_cli(
        "apply",
        str(session / "calibration.json"),
        str(session / "raw/tumble.csv"),
        "--sensor",
        "mag",
        "-o",
        str(out),
    )
    assert result.returncode == 0, result.stderr
    corrected = np.loadtxt(out, delimiter=",", skiprows=1)
    revision = json.loads((session / "calibration.json").read_text())["revision"]
    residuals = (session / "fits" / revision / "residuals" / "tumble-train.csv").read_text()
    stored = [r for r in csv.DictReader(io.StringIO(residuals)) if r["sensor"] == "mag"]
    assert {r["unit"] for r in stored} == {"uT"}  # each line says what its numbers are in
    rows = np.array([int(r["row"]) for r in stored])
    xyz = np.array([[float(r[axis]) for axis in "xyz"] for r in stored])
    np.testing.assert_allclose(corrected[rows, 1:4], xyz, rtol=1e-7, atol=1e-7)
    # and says how far the corrected norms lie from the field the fit was made for
    field = json.loads((session / "calibration.json").read_text())["sensors"]["mag"]
    rms = 100 * np.sqrt(np.mean((corrected[:, 4] / field["reference_magnitude"] - 1) ** 2))
    assert f"norm error RMS mag {rms:.2f}% of {len(corrected)}" in result.stdout + result.stderr
    assert "warning" not in result.stdout + result.stderr
    # the same log in other units (another counts per uT): said, as no calibration error reads
    log = np.loadtxt(session / "raw/tumble.csv", delimiter=",", skiprows=1)
    header = (session / "raw/tumble.csv").read_text().splitlines()[0]
    mag = [header.split(",").index(name) for name in ("mx", "my", "mz")]
    log[:, mag] *= 2.4
    np.savetxt(tmp_path / "other.csv", log, delimiter=",", header=header, comments="")
    other = run_cli(
        "apply", str(session / "calibration.json"), str(tmp_path / "other.csv"), "--sensor", "mag",
        "-o", "-",
    )  # fmt: skip
    assert other.returncode == 0, other.stderr
    (line,) = [line for line in other.stderr.splitlines() if line.startswith("warning: ")]
    assert "mag: the corrected magnitudes average 2." in line
    assert "this log is in other units (counts per unit)" in line
    assert line.endswith("; or give the log's with --units mag=N")
    # given them, the log is taken to the calibration's counts: the same correction
    told = run_cli(
        "apply", str(session / "calibration.json"), str(tmp_path / "other.csv"), "--sensor", "mag",
        "--units", "mag=38.4", "-o", str(tmp_path / "told.csv"),
    )  # fmt: skip
    assert told.returncode == 0, told.stderr
    assert "read the log's mag at 38.4 per uT (--units), and took it to the calibration's 16" in (
        told.stdout
    )
    assert "warning" not in told.stdout + told.stderr
    np.testing.assert_allclose(
        np.loadtxt(tmp_path / "told.csv", delimiter=",", skiprows=1), corrected, rtol=1e-7
    )


def test_apply_and_import_take_a_log_on_standard_input(simulated, tmp_path) -> None:
    session = fresh_copy(simulated, tmp_path)
    log = (session / "raw/tumble.csv").read_text()
    asked = ("apply", str(session / "calibration.json"))
    from_file = run_cli(*asked, str(session / "raw/tumble.csv"), "--sensor", "mag", "-o", "-")
    piped = run_cli(*asked, "-", "--sensor", "mag", "-o", "-", stdin=log)
    assert piped.returncode == 0, piped.stderr
    assert piped.stdout == from_file.stdout
    assert piped.stdout.count("\n") == log.count("\n")  # the header for the header, a row a row
    imported = run_cli(
        "import", "-", "--step", "tumble", "--into", "piped", "--sessions-dir",
        str(tmp_path / "more"), stdin=log,
    )  # fmt: skip
    assert imported.returncode == 0, imported.stderr
    (made,) = (tmp_path / "more").iterdir()
    assert (made / "raw/tumble.csv").read_text() == log
    manifest = json.loads((made / "session.json").read_text())
    assert manifest["steps"]["tumble"]["options"]["source_files"] == ["stdin"]


def test_replay_with_a_location_checks_the_tumbles_dip_against_the_model(
    simulated, tmp_path
) -> None:
    """The simulator's field points 60.6 deg above the horizontal, as in the south: a
    northern place's model dips it 67 deg below, so the dip a tumble reads is far from it."""
    session = fresh_copy(simulated, tmp_path)
    north = run_cli("replay", str(session), "--location", "52.2,0.12")
    assert north.returncode == 0, north.stderr
    manifest = json.loads((session / "session.json").read_text())
    created = datetime.datetime.strptime(manifest["created_utc"], "%Y-%m-%dT%H:%M:%S%z")
    expected = local_field(52.2, 0.12, 0, decimal_year(created))  # on the session's date
    located = [
        step for step, record in manifest["steps"].items() if "local_field" in record["options"]
    ]
    assert sorted(located) == ["minmax", "tumble", "tumble-validation"]  # its magnetometer's
    assert manifest["steps"]["tumble"]["options"]["local_field"] == expected.to_dict()
    assert manifest["steps"]["tumble"]["options"]["restated"][-1]["local_field"] is None
    assert "(was none); its recorded 47.6442 uT still sizes it" in north.stdout
    assert f"dip by the WMMHR-2025: {90 + expected.inclination_deg:.2f} deg" in north.stdout
    (warning,) = [
        line for line in north.stdout.splitlines() if "the field where the sensor" in line
    ]
    assert (
        f"where the WMMHR-2025's inclination of {expected.inclination_deg:.1f} deg at 52.2 N"
        in (warning)
    )
    # in the south, the dip is the model's to a few degrees
    south = run_cli("replay", str(session), "--location", "33.9S,18.4E")
    assert south.returncode == 0, south.stderr
    assert "(was 52.2 N, 0.12 E, 0 m)" in south.stdout
    assert "the field where the sensor" not in south.stdout
    calibration = json.loads((session / "calibration.json").read_text())
    device = manifest["device"]["reference"]["mag"]
    assert calibration["sensors"]["mag"]["reference_magnitude"] == device  # not the model's


def test_import_with_a_location_sizes_the_magnetometer_to_the_model(tmp_path) -> None:
    log = tmp_path / "mag.csv"
    result = run_cli("simulate", "tumble", "--samples", "1500", "--seed", "3", "--out", str(log))
    assert result.returncode == 0, result.stderr
    where = ("--sessions-dir", str(tmp_path / "sessions"))
    imported = run_cli(
        "import", str(log), "--step", "tumble", "--sensor", "mag", "--location", "52.2,0.12",
        "--into", "bench", *where,
    )  # fmt: skip
    assert imported.returncode == 0, imported.stderr
    (session,) = (tmp_path / "sessions").iterdir()
    recorded = json.loads((session / "session.json").read_text())["steps"]["tumble"]["options"]
    field = recorded["local_field"]
    assert field == local_field(52.2, 0.12, 0, field["year"]).to_dict()
    replayed = run_cli("replay", session.name, *where)
    assert replayed.returncode == 0, replayed.stderr
    mag = json.loads((session / "calibration.json").read_text())["sensors"]["mag"]
    assert mag["reference_magnitude"] == field["total_ut"]
    assert mag["details"]["local_field"] == field
    # firmware gets the field, and the declination that makes a heading true
    header = run_cli("export", session.name, "--format", "c-header", "-o", "-", *where).stdout
    declination = f"tumblecal_mag_declination_deg = {field['declination_deg']:.9g}f;"
    assert f"static const float {declination}" in header
    assert f"tumblecal_mag_field_uT = {field['total_ut']:.9g}f;" in header
    if shutil.which("gcc"):
        compiled = subprocess.run(
            ["gcc", "-x", "c", "-fsyntax-only", "-"], input=header, text=True, capture_output=True
        )
        assert compiled.returncode == 0, compiled.stderr
    refused = run_cli(
        "import", str(log), "--step", "tumble", "--sensor", "accel", "--location", "52.2,0.12",
        "--into", "other", *where,
    )  # fmt: skip
    assert refused.returncode == 1
    assert "--location sizes a magnetometer to the Earth's field there" in refused.stderr


def test_apply_corrects_a_log_as_it_is_written_and_ctrl_c_keeps_what_it_corrected(
    simulated, tmp_path
) -> None:
    """`tail -f imu.log | tumblecal apply ... - -o -`: each chunk is written as it arrives."""
    session = fresh_copy(simulated, tmp_path)
    lines = (session / "raw/tumble.csv").read_text().splitlines(keepends=True)
    calibration = str(session / "calibration.json")
    for output in ("-", str(tmp_path / "corrected.csv")):
        apply = subprocess.Popen(
            [sys.executable, "-m", "tumblecal.tui.cli", "apply", calibration, "-", "--sensor",
             "mag", "-o", output],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        )  # fmt: skip
        assert apply.stdin is not None
        assert apply.stdout is not None
        apply.stdin.write("".join(lines[:401]).encode())  # the header and 400 rows, then a pause
        apply.stdin.flush()
        if output == "-":
            written = b""
            deadline = time.monotonic() + 20
            while written.count(b"\n") < 401 and time.monotonic() < deadline:
                if select.select([apply.stdout], [], [], 0.5)[0]:
                    written += os.read(apply.stdout.fileno(), 1 << 16)
            assert written.count(b"\n") == 401  # before the log goes on
        else:  # until the rows are in the file to be renamed into place, however slow the start
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline and not any(
                part.read_bytes().count(b"\n") >= 401 for part in tmp_path.glob(".*.tmp")
            ):
                time.sleep(0.05)
        apply.send_signal(signal.SIGINT)  # as Ctrl-C ends a `tail -f`
        reported, said = apply.communicate(timeout=30)
        assert apply.returncode == 130, said
        summary = said if output == "-" else reported  # beside the data, or on its own
        shown = "stdout" if output == "-" else output
        assert f"corrected 400 mag rows into {shown} ".encode() in summary
        assert said.rstrip().endswith(b"tumblecal: interrupted")
    kept = np.loadtxt(tmp_path / "corrected.csv", delimiter=",", skiprows=1)
    assert kept.shape == (400, 5)  # the file holds what was corrected, renamed into place
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_apply_takes_an_adafruit_examples_log_in_its_units(simulated, tmp_path) -> None:
    """A calibration fitted in the chip's counts, applied to the lines the Adafruit example
    prints of the same readings (m/s^2, uT, two decimals): the same correction."""
    session = fresh_copy(simulated, tmp_path)
    table = read_table(session / "raw/tumble.csv")
    accel, mag = (table.select(None, sensor) for sensor in ("accel", "mag"))
    log = tmp_path / "read_all_data.log"
    log.write_text(
        "".join(
            adafruit_loop(tuple(a * 9.80665 / 1000), tuple(m / 16), (0.0, 0.0, 0.0))
            for a, m in zip(accel, mag, strict=True)
        )
    )
    for sensor, raw in (("accel", accel), ("mag", mag)):
        result = run_cli("apply", str(session / "calibration.json"), str(log), "--sensor",
                         sensor, "-o", str(tmp_path / "out.csv"))  # fmt: skip
        assert result.returncode == 0, result.stderr
        assert "read the values as Adafruit_BNO055 events give them" in result.stdout
        assert "warning" not in result.stdout + result.stderr
        fit = json.loads((session / "calibration.json").read_text())["sensors"][sensor]
        expected = raw @ np.array(fit["A"]).T + fit["b"]
        corrected = np.loadtxt(tmp_path / "out.csv", delimiter=",", skiprows=1)[:, :3]  # no t_s
        scale = np.linalg.norm(expected, axis=1).mean()
        np.testing.assert_allclose(corrected, expected, atol=2e-3 * scale)  # the two decimals


def test_diff_reports_per_parameter_and_norm_changes(simulated, tmp_path) -> None:
    first = simulated / "calibration.json"
    calibration = json.loads(first.read_text())
    calibration["sensors"]["mag"]["A"] = (
        1.01 * np.array(calibration["sensors"]["mag"]["A"])
    ).tolist()
    second = tmp_path / "scaled.json"
    second.write_text(json.dumps(calibration))
    result = run_cli("diff", str(first), str(second), "--json")
    assert result.returncode == 0, result.stderr
    change = json.loads(result.stdout)["sensors"]
    assert change["accel"]["norm_difference_rms_pct"] == pytest.approx(0, abs=1e-9)
    # 1% more A moves the norms by about 1% (b is unchanged, so not exactly)
    assert 0.5 < change["mag"]["norm_difference_rms_pct"] < 2.0
    text = run_cli("diff", str(first), str(second))
    assert "corrected norms differ" in text.stdout


def test_diff_says_when_the_two_are_of_other_sensors_or_counts(simulated, tmp_path) -> None:
    first = simulated / "calibration.json"
    calibration = json.loads(first.read_text())
    # a sketch's m/s^2 of another board, fitted to the same map of its own raw values
    calibration["device"] = {"driver": "serial-lines", "counts_per_unit": {"accel": 9.80665}}
    accel = calibration["sensors"]["accel"]
    accel["A"] = (np.array(accel["A"]) * 1000 / 9.80665).tolist()
    second = tmp_path / "sketch.json"
    second.write_text(json.dumps(calibration))
    result = json.loads(run_cli("diff", str(first), str(second), "--json").stdout)
    assert result["device_changes"] == ["driver", "chip_id", "seed"]
    assert result["sensors"]["accel"]["counts_per_unit"] == [1000, 9.80665]
    assert result["sensors"]["mag"]["counts_per_unit"] == [16, None]
    text = run_cli("diff", str(first), str(second)).stdout.splitlines()
    assert text[1].startswith("devices: driver simulator -> serial-lines, chip_id 0xA0 -> None")
    assert text[1].endswith("two sensors' calibrations, so the changes below are between sensors")
    assert (
        "  raw values read at 1000 -> 9.80665 counts per g: A and b map other units, and the "
        "norms compare the fits on the first one's raw values"
    ) in text
    same = run_cli("diff", str(first), str(first)).stdout
    assert "devices:" not in same
    assert "raw values read at" not in same


@pytest.mark.parametrize(
    ("edit", "said"),
    [
        (lambda c: c["sensors"]["mag"].update(A=[[1, 2]]), "sensors/mag/A: [[1, 2]] is too short"),
        (lambda c: c["sensors"]["mag"].pop("unit"), "sensors/mag: 'unit' is a required property"),
        (lambda c: c["sensors"]["mag"]["b"].__setitem__(0, "x"), "sensors/mag/b/0: 'x' is not"),
    ],
)
def test_a_hand_edited_calibration_is_refused_where_it_is_read(
    simulated, tmp_path, edit, said
) -> None:
    calibration = json.loads((simulated / "calibration.json").read_text())
    edit(calibration)
    edited = tmp_path / "edited.json"
    edited.write_text(json.dumps(calibration))
    data = tmp_path / "data.csv"
    data.write_text("1,2,3\n4,5,6\n")
    for args in (
        ("apply", str(edited), str(data), "--sensor", "mag", "-o", str(tmp_path / "out.csv")),
        ("diff", str(edited), str(simulated / "calibration.json")),
    ):
        result = run_cli(*args)
        assert result.returncode == 1, result.stderr
        assert result.stderr.count("\n") == 1, result.stderr
        assert "not a valid calibration file" in result.stderr
        assert said in result.stderr
    assert not (tmp_path / "out.csv").exists()


def test_json_constants_that_are_not_numbers_are_refused(simulated, tmp_path) -> None:
    text = (simulated / "calibration.json").read_text()
    edited = tmp_path / "nan.json"
    edited.write_text(text.replace('"b": [', '"b": [NaN, ', 1))
    result = run_cli("diff", str(edited), str(simulated / "calibration.json"))
    assert result.returncode == 1
    assert "NaN is not a JSON number" in result.stderr


def test_listing_and_check(simulated, tmp_path) -> None:
    listing = run_cli("sessions", "--sessions-dir", str(simulated.parent))
    assert simulated.name in listing.stdout
    assert "complete" in listing.stdout
    by_variable = run_cli("sessions", env={"TUMBLECAL_SESSIONS": str(simulated.parent)})
    assert simulated.name in by_variable.stdout
    by_default = run_cli("sessions", cwd=tmp_path)  # ./sessions, absent here
    assert "no sessions in sessions" in by_default.stdout
    check = run_cli("check", str(simulated))
    assert check.returncode == 0
    assert "hashes match" in check.stdout


def test_a_session_whose_raw_file_changed_is_listed_as_damaged(simulated, tmp_path) -> None:
    session = fresh_copy(simulated, tmp_path)
    folder = str(session.parent)
    raw = session / "raw" / "tumble.csv"
    kept = raw.read_bytes()
    raw.write_bytes(kept[: len(kept) // 2])  # cut, as a copy stopped halfway leaves it
    listing = run_cli("sessions", "--sessions-dir", folder)
    assert listing.returncode == 0, listing.stderr
    row = next(line for line in listing.stdout.splitlines() if line.startswith(session.name))
    assert row.split()[1] == "damaged"
    assert listing.stdout.splitlines()[-1] == (
        f"{session.name}: the raw file of tumble changed since its capture; `tumblecal check "
        f"{session.name}` says how, and `tumblecal recover {session.name} --step tumble` keeps "
        "its readable rows where no copy is left"
    )
    (entry,) = json.loads(run_cli("sessions", "--json", "--sessions-dir", folder).stdout)
    assert (entry["status"], entry["damaged_steps"]) == ("damaged", ["tumble"])
    raw.unlink()  # gone is damaged too, and said so: there is no row left to recover
    (entry,) = json.loads(run_cli("sessions", "--json", "--sessions-dir", folder).stdout)
    assert entry["damaged_steps"] == entry["missing_steps"] == ["tumble"]
    listing = run_cli("sessions", "--sessions-dir", folder)
    assert listing.stdout.splitlines()[-1] == (
        f"{session.name}: the raw file of tumble is missing: restore it from a copy, or record "
        "it again in a new session"
    )
    replayed = run_cli("replay", session.name, "--sessions-dir", folder)
    assert replayed.returncode == 1
    assert replayed.stderr.strip().endswith(
        "tumble.csv: the raw file is missing; restore it from a copy, or record tumble again in "
        "a new session"
    )
    recovered = run_cli("recover", session.name, "--step", "tumble", "--sessions-dir", folder)
    assert recovered.returncode == 1
    assert recovered.stderr.strip().endswith(
        "tumble.csv is missing: there is no row of tumble to keep; restore the file from a copy, "
        "or record the step again in a new session"
    )
    raw.write_bytes(kept)  # restored from a copy: complete again
    (entry,) = json.loads(run_cli("sessions", "--json", "--sessions-dir", folder).stdout)
    assert (entry["status"], entry["damaged_steps"]) == ("complete", [])


def test_sessions_as_json_for_scripts(simulated, tmp_path) -> None:
    folder = tmp_path / "sessions"
    fresh_copy(simulated, tmp_path)
    broken = folder / "20261213T101500Z-broken"
    broken.mkdir()
    (broken / "session.json").write_text("{")
    listing = run_cli("sessions", "--json", "--sessions-dir", str(folder))
    assert listing.returncode == 0, listing.stderr
    by_id = {entry["id"]: entry for entry in json.loads(listing.stdout)}
    good = by_id[simulated.name]
    assert (good["status"], good["steps"], good["revision"]) == ("complete", 8, "0001")
    calibration = json.loads((simulated / "calibration.json").read_text())
    assert (
        good["validation_norm_rms_pct"]["mag"]
        == (calibration["sensors"]["mag"]["metrics"]["validation"]["norm_rms_pct"])
    )
    assert by_id[broken.name]["status"] == "unreadable"
    assert "not valid JSON" in by_id[broken.name]["error"]
    empty = run_cli("sessions", "--json", "--sessions-dir", str(tmp_path / "none"))
    assert json.loads(empty.stdout) == []


def test_import_of_the_course_files(real_data, tmp_path) -> None:
    folder = real_data / "ece167-bno055"
    sessions = str(tmp_path)
    imports = [
        (["MagUncal.csv"], ["--step", "tumble", "--sensor", "mag"]),
        ([f"Accel{a}.csv" for a in "XYZ"], ["--step", "six-position"]),
        ([f"Gyro{a}.csv" for a in "XYZ"], ["--step", "gyro-bias"]),
        ([f"Gyro_180_{a}.csv" for a in "XY"], ["--step", "gyro-scale", "--units", "gyro=1"]),
    ]
    for files, flags in imports:
        result = run_cli(
            "import",
            *(str(folder / f) for f in files),
            *flags,
            "--into",
            "course",
            "--sessions-dir",
            sessions,
        )
        assert result.returncode == 0, result.stderr
    (session,) = tmp_path.iterdir()
    replay = run_cli("replay", session.name, "--sessions-dir", sessions, "--json")
    assert replay.returncode == 0, replay.stderr
    calibration = json.loads(replay.stdout)
    jsonschema.validate(calibration, schema())
    assert calibration["sensors"]["accel"]["source"]["step"] == "six-position"
    assert calibration["sensors"]["mag"]["source"]["step"] == "tumble"
    # the course's one-axis holds have no norm: the listing gives their RMS error instead
    error = calibration["sensors"]["accel"]["metrics"]["train"]["rms_error"]
    listing = run_cli("replay", session.name, "--sessions-dir", sessions)
    assert f"six-position-per-axis  train RMS error {error:.4g} g\n" in listing.stdout


def test_the_courses_turns_imported_beside_its_rest_are_told_their_unit(
    real_data, tmp_path
) -> None:
    """Its rest is in the chip's counts, its turns in dps: the unit to import the turns with is
    the one they read in without the rest's bias, which a rest in counts skews."""
    folder = real_data / "ece167-bno055"
    where = ("--into", "course", "--sessions-dir", str(tmp_path))
    rest = run_cli("import", str(folder / "Gyro_Bias1.csv"), "--step", "gyro-bias", *where)
    assert rest.returncode == 0, rest.stderr
    turns = [str(folder / f"Gyro_180_{a}.csv") for a in "XYZ"]
    assert run_cli("import", *turns, "--step", "gyro-scale", *where).returncode == 0
    (session,) = tmp_path.iterdir()
    failed = run_cli("replay", session.name, "--sessions-dir", str(tmp_path))
    assert failed.returncode == 1
    command = shlex.join(
        ["tumblecal", "import", *turns, "--step", "gyro-scale", "--into", session.name,
         "--units", "gyro=1"]
    )  # fmt: skip
    assert (
        f"without gyro-bias's bias the turns read as 1 counts/dps; if so, `{command}` records it"
        in failed.stdout
    )
    told = run_cli("import", *turns, "--step", "gyro-scale", "--units", "gyro=1", *where)
    assert told.returncode == 0, told.stderr
    fitted = run_cli("replay", session.name, "--sessions-dir", str(tmp_path), "--json")
    assert fitted.returncode == 0, fitted.stderr
    scale = json.loads(fitted.stdout)["sensors"]["gyro"]["details"]["scale"]
    assert all(0.9 < value < 1.1 for value in scale)


def test_a_tumble_logged_to_a_file_per_sensor_is_imported_side_by_side(tmp_path) -> None:
    from tumblecal.algorithms.metrics import dip_angles_deg
    from tumblecal.algorithms.simulate import simulate_tumble

    tumble = simulate_tumble(600, seed=4)
    accel, mag = tmp_path / "acc.csv", tmp_path / "mag.csv"  # headerless, as Magneto's logs
    for path, values in ((accel, tumble.accel), (mag, tumble.mag)):
        path.write_text("".join(f"{x:.0f},{y:.0f},{z:.0f}\n" for x, y, z in values))
    sessions = ("--sessions-dir", str(tmp_path / "s"))
    files = (str(accel), str(mag), "--step", "tumble")
    result = run_cli("import", *files, "--sensor", "accel,mag", "--into", "both", *sessions)
    assert result.returncode == 0, result.stderr
    (folder,) = (tmp_path / "s").iterdir()
    table = Session.open(folder).read_raw("tumble")
    assert table.columns == ("ax", "ay", "az", "mx", "my", "mz")
    np.testing.assert_array_equal(table.data[:, :3], np.round(tumble.accel))
    np.testing.assert_array_equal(table.data[:, 3:], np.round(tumble.mag))
    replay = run_cli("replay", "both", *sessions, "--json")
    assert replay.returncode == 0, replay.stderr
    calibration = json.loads(replay.stdout)
    assert set(calibration["sensors"]) == {"accel", "mag"}
    dip = calibration["cross_checks"]["dip_validation"]["dip_mean_deg"]
    true_dip = dip_angles_deg(tumble.accel_field, tumble.mag_field)[tumble.still].mean()
    assert abs(dip - true_dip) < 1.0  # the rows joined are of one moment
    # the files must be of the same moments: as many rows, the same times
    short = tmp_path / "short.csv"
    short.write_text("".join(mag.read_text().splitlines(keepends=True)[:500]))
    refused = run_cli("import", str(accel), str(short), "--step", "tumble", "--sensor",
                      "accel,mag", "--into", "apart", *sessions)  # fmt: skip
    one_line_error(refused, "600 rows (acc.csv) and 500 rows (short.csv)", "a session of its own")
    timed = tmp_path / "timed.csv"
    timed.write_text("t_s,mx,my,mz\n" + "".join(
        f"{k / 50:g},{line}" for k, line in enumerate(mag.read_text().splitlines(keepends=True))
    ))  # fmt: skip
    accel_timed = tmp_path / "acc-timed.csv"
    accel_timed.write_text("t_s,ax,ay,az\n" + "".join(
        f"{k / 100:g},{line}" for k, line in enumerate(accel.read_text().splitlines(keepends=True))
    ))  # fmt: skip
    refused = run_cli("import", str(accel_timed), str(timed), "--step", "tumble", "--sensor",
                      "accel,mag", "--into", "apart", *sessions)  # fmt: skip
    one_line_error(refused, "timed.csv's times are not acc-timed.csv's")
    for sensors, why in (("accel", "names 1 sensor(s) for 2 file(s)"), ("mag,mag", "twice")):
        refused = run_cli("import", *files, "--sensor", sensors, "--into", "apart", *sessions)
        one_line_error(refused, why)
    assert [p.name for p in (tmp_path / "s").iterdir()] == [folder.name]  # none made for them


def test_the_icm_20948s_logs_imported_side_by_side_name_its_magnetometers_turned_axes(
    real_data, tmp_path
) -> None:
    folder = real_data / "icm20948-magneto"
    sessions = ("--sessions-dir", str(tmp_path))
    files = [str(folder / f"icm_20948_cal_{sensor}.csv") for sensor in ("acc", "mag")]
    result = run_cli("import", *files, "--step", "tumble", "--sensor", "accel,mag", "--into",
                     "icm", *sessions)  # fmt: skip
    assert result.returncode == 0, result.stderr
    replay = run_cli("replay", "icm", *sessions)
    assert replay.returncode == 0, replay.stderr
    # the datasheet's AK09916 has y and z opposite the accelerometer's: each fit is good alone,
    # and the dip between them wanders until the magnetometer's axes are read so
    (warning,) = [line for line in replay.stdout.splitlines() if "dip between" in line]
    assert "read as (x, -y, -z)" in warning
    # imported without --units, its counts are read as a BNO055's, and that is said
    assert "gravity reads 16.5 g at 1000 counts per g" in replay.stdout  # 16384 per g
    assert "--units accel=16534" in replay.stdout
    assert "the field reads 20.8 uT at 16 counts per uT, outside the Earth's" in replay.stdout
    (session,) = tmp_path.iterdir()
    before = json.loads((session / "calibration.json").read_text())
    axes = before["cross_checks"]["axes"]
    assert axes["dip_spread_deg"] > 30 > 5 > axes["dip_spread_deg_so"]
    # as the warning says: replayed with --mag-axes, the magnetometer is calibrated into the
    # accelerometer's axes, the dip holds, and the axes are recorded with the session's tumble
    assert "replay (or import, or fit) with --mag-axes x,-y,-z" in warning
    turned = run_cli("replay", "icm", "--mag-axes", "x,-y,-z", *sessions)
    assert turned.returncode == 0, turned.stderr
    assert "dip between" not in turned.stdout
    after = json.loads((session / "calibration.json").read_text())
    assert "axes" not in after["cross_checks"]
    assert after["cross_checks"]["dip_train"]["dip_std_deg"] < 5
    mag, was = after["sensors"]["mag"], before["sensors"]["mag"]
    assert mag["details"]["axes"] == "x, -y, -z"
    flip = np.diag([1.0, -1.0, -1.0])
    np.testing.assert_allclose(mag["A"], flip @ np.array(was["A"]), rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(mag["b"], flip @ np.array(was["b"]), rtol=1e-9, atol=1e-12)
    again = run_cli("replay", "icm", *sessions)  # the axes stay with the session
    assert again.returncode == 0, again.stderr
    assert "dip between" not in again.stdout
    assert run_cli("check", "icm", *sessions).returncode == 0
    header = run_cli("export", "icm", "--format", "c-header", "-o", "-", *sessions).stdout
    assert "raw counts -> uT, in the accelerometer's axes (the magnetometer's x, -y, -z)" in header


def test_a_magnetometers_axes_given_at_import_are_recorded_and_can_be_restated(tmp_path) -> None:
    steps, _, _ = simulate_session(4, {"tumble": 20.0})
    table = steps["tumble"]
    data = table.data.copy()
    data[:, 4:7] = data[:, [5, 6, 4]]  # logged turned a third about the diagonal
    log = tmp_path / "tumble.csv"
    np.savetxt(log, data, delimiter=",", header=",".join(table.columns), comments="")
    sessions = ("--sessions-dir", str(tmp_path / "s"))
    imported = run_cli("import", str(log), "--step", "tumble", "--into", "turned",
                       "--mag-axes", "z,x,y", *sessions)  # fmt: skip
    assert imported.returncode == 0, imported.stderr
    replay = run_cli("replay", "turned", "--json", *sessions)
    assert replay.returncode == 0, replay.stderr
    calibration = json.loads(replay.stdout)
    assert calibration["sensors"]["mag"]["details"]["axes"] == "z, x, y"
    assert "axes" not in calibration["cross_checks"]
    # imported again with the magnetometer's own axes: recorded so, and the dip check warns
    again = run_cli("import", str(log), "--step", "tumble", "--into", "turned",
                    "--mag-axes", "x,y,z", *sessions)  # fmt: skip
    assert again.returncode == 0, again.stderr
    assert "recorded mag axes x, y, z (was z, x, y)" in again.stdout
    replay = run_cli("replay", "turned", "--json", *sessions)
    assert json.loads(replay.stdout)["cross_checks"]["axes"]["mag_axes"] == "z, x, y"
    diff = run_cli("diff", "turned@0001", "turned", *sessions).stdout
    assert "axes: z, x, y -> x, y, z, so A and b turn" in diff
    assert "corrected norms differ by 0.000% RMS" in diff.split("\nmag: ")[1]  # the same fit
    refused = run_cli("replay", "turned", "--mag-axes", "x,y", *sessions)
    assert refused.returncode == 2
    assert "each of x, y and z once" in refused.stderr
    # other rows with the axes are not taken for a restatement: nothing is lost unsaid
    data[:, 4] += 1
    np.savetxt(log, data, delimiter=",", header=",".join(table.columns), comments="")
    other = run_cli("import", str(log), "--step", "tumble", "--into", "turned",
                    "--mag-axes", "z,x,y", *sessions)  # fmt: skip
    assert other.returncode == 1
    assert "already holds a tumble step of other rows" in other.stderr
    minmax = run_cli("import", str(log), "--step", "minmax", "--into", "turned",
                     "--mag-axes", "z,x,y", *sessions)  # fmt: skip
    assert minmax.returncode == 1
    assert "--mag-axes is of a tumble's fit, and this is minmax" in minmax.stderr


def test_a_rest_of_one_axis_is_fitted_and_kept_out_of_the_calibration_file(tmp_path) -> None:
    rest = tmp_path / "GyroY.csv"
    rest.write_text("".join(f"{v}, 0\n" for v in [3, 5, 4, 8] * 5))  # the course's `rate, 0`
    sessions = ("--sessions-dir", str(tmp_path / "s"))
    imported = run_cli("import", str(rest), "--step", "gyro-bias", "--into", "axis", *sessions)
    assert imported.returncode == 0, imported.stderr
    replay = run_cli("replay", "axis", *sessions)
    assert replay.returncode == 0, replay.stderr
    assert "bias y +0.312 dps" in replay.stdout  # 5 counts at 16 counts/dps, about y
    assert "note: gyro-bias holds gy only" in replay.stdout
    assert run_cli("check", "axis", *sessions).returncode == 0  # a calibration file it accepts
    exported = run_cli("export", "axis", "-o", "-", *sessions)
    assert exported.returncode == 0, exported.stderr
    assert "gyro" not in json.loads(exported.stdout)["sensors"]


def test_import_of_motioncal_raw_lines(tmp_path) -> None:
    from tumblecal.algorithms.simulate import simulate_tumble

    # in MotionCal's own counts: 8192 per g, 10 per uT
    tumble = simulate_tumble(600, seed=2, counts_per_g=8192, counts_per_ut=10)
    lines = [
        f"Raw:{a[0]:.0f},{a[1]:.0f},{a[2]:.0f},0,0,0,{m[0]:.0f},{m[1]:.0f},{m[2]:.0f}\n"
        # its sketches print each reading again in units: left out, and said as such
        f"Uni:{a[0] / 835:.2f},{a[1] / 835:.2f},{a[2] / 835:.2f},0,0,0,{m[0] / 10:.2f},"
        f"{m[1] / 10:.2f},{m[2] / 10:.2f}"
        for a, m in zip(tumble.accel, tumble.mag, strict=True)
    ]
    log = tmp_path / "motioncal.txt"
    log.write_text("MotionCal capture\n" + "\n".join(lines) + "\n")
    result = run_cli(
        "import",
        str(log),
        "--step",
        "tumble",
        "--sensor",
        "mag",
        "--into",
        "motioncal",
        "--sessions-dir",
        str(tmp_path / "s"),
    )
    assert result.returncode == 0, result.stderr
    assert "imported 600 rows" in result.stdout
    assert "read MotionCal's Raw: lines in their own counts per g, uT and dps (mag=10)" in (
        result.stdout
    )
    assert (
        "skipped 601 line(s) of " + str(log) + " (1 from line 1: header or preamble; 600 from "
        "line 3: MotionCal's Uni: line, the Raw: line's readings in units (the counts are read))"
    ) in result.stdout
    # without --sensor, a tumble takes every sensor the lines name, and both get calibrated
    every = ("import", str(log), "--step", "tumble", "--into", "both",
             "--sessions-dir", str(tmp_path / "s"))  # fmt: skip
    one_field = run_cli(*every, "--reference", "50")
    assert one_field.returncode == 1
    assert "--reference is one sensor's field" in one_field.stderr
    assert run_cli(*every).returncode == 0
    (both,) = (tmp_path / "s").glob("*-both")
    session = Session.open(both)
    assert session.steps["tumble"]["columns"] == [
        "ax",
        "ay",
        "az",
        "mx",
        "my",
        "mz",
        "gx",
        "gy",
        "gz",
    ]
    assert session.steps["tumble"]["options"]["counts_per_unit"] == MOTIONCAL_COUNTS
    replayed = run_cli("replay", str(both), "--json")
    assert replayed.returncode == 0, replayed.stderr
    assert "gravity reads" not in replayed.stdout  # read at 8192 per g, it is 1 g
    sensors = json.loads(replayed.stdout)["sensors"]
    assert {"accel", "mag"} <= set(sensors)


def test_a_label_names_its_newest_session(simulated, tmp_path) -> None:
    older = fresh_copy(simulated, tmp_path)
    newer = older.parent / ("29991231T235959Z-" + older.name.split("Z-", 1)[1])
    shutil.copytree(older, newer)  # a copy, its session.json naming the original
    folder = str(older.parent)
    result = run_cli("check", "round-trip", "--sessions-dir", folder)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(f"{newer.name}: ")
    replay = run_cli("replay", "round-trip", "--sessions-dir", folder, "--json")
    assert json.loads(replay.stdout)["session"] == newer.name
    assert (newer / "fits" / "0002").is_dir()
    assert not (older / "fits" / "0002").exists()
    # a label no session has is said as such; a broken newest session is not passed over
    one_line_error(run_cli("check", "no-such-label", "--sessions-dir", folder), "no session")
    (newer / "session.json").write_text("{")
    one_line_error(run_cli("check", "round-trip", "--sessions-dir", folder), "not valid JSON")
    args = ("import", str(tmp_path / "x.csv"), "--step", "minmax", "--into", "round-trip")
    (tmp_path / "x.csv").write_text("1,2,3\n4,5,7\n" * 10)
    one_line_error(run_cli(*args, "--sessions-dir", folder), "not valid JSON")
    assert len(list(older.parent.iterdir())) == 2  # no new session was made beside it


def test_a_copied_session_is_known_by_its_folder_and_a_renamed_one_says_how_to_name_it(
    simulated, tmp_path
) -> None:
    original = fresh_copy(simulated, tmp_path)
    backup = original.parent / f"{original.name}-before"
    shutil.copytree(original, backup)  # as `cp -r ID ID-before` makes one
    before = snapshot(original)
    folder = str(original.parent)
    checked = run_cli("check", backup.name, "--sessions-dir", folder)
    assert checked.returncode == 0, checked.stderr
    assert checked.stdout.startswith(f"{backup.name}: ")
    assert f"session.json names it {original.name}: a copy" in checked.stdout
    replayed = run_cli("replay", backup.name, "--sessions-dir", folder, "--json")
    assert replayed.returncode == 0, replayed.stderr
    assert json.loads(replayed.stdout)["session"] == backup.name
    assert (backup / "fits" / "0002").is_dir()
    assert snapshot(original) == before  # what the copy's commands did stayed in the copy
    listed = json.loads(run_cli("sessions", "--sessions-dir", folder, "--json").stdout)
    assert [entry["id"] for entry in listed] == [original.name, backup.name]
    # a folder renamed to what is no id is listed, and refused saying what to rename it to
    renamed = original.parent / "robot-cal"
    original.rename(renamed)
    stamp = original.name.split("Z-")[0]
    for result in (
        run_cli("check", "robot-cal", "--sessions-dir", folder),
        run_cli("check", str(renamed)),
        run_cli("recover", str(renamed)),
    ):
        one_line_error(result, f"and 'robot-cal' is not: rename it ({stamp}Z-robot-cal, say)")
    listing = run_cli("sessions", "--sessions-dir", folder).stdout.splitlines()
    assert listing[-1].split()[:2] == ["robot-cal", "unreadable"]


def test_a_label_that_is_also_a_folder_here_names_the_session(tmp_path) -> None:
    (tmp_path / "robot").mkdir()  # the user's own folder, beside where they work
    folder = str(tmp_path / "sessions")
    flags = (
        "--into",
        "robot",
        "--driver",
        "simulator",
        "--seconds",
        "0.3",
        "--sessions-dir",
        folder,
    )
    for step in ("minmax", "gyro-bias"):
        result = run_cli("capture", step, *flags, cwd=tmp_path)
        assert result.returncode == 0, result.stderr
    (session,) = (tmp_path / "sessions").iterdir()
    assert sorted(json.loads((session / "session.json").read_text())["steps"]) == [
        "gyro-bias",
        "minmax",
    ]
    check = run_cli("check", "robot", "--sessions-dir", folder, cwd=tmp_path)
    assert check.stdout.startswith(f"{session.name}: 2 steps"), check.stderr
    # a path is a path: a folder that is not a session says so
    one_line_error(run_cli("check", "./robot", cwd=tmp_path), "robot: not a session folder")


def test_replay_fits_what_it_can_and_says_what_it_could_not(tmp_path) -> None:
    steps, _, device = simulate_session(3, {"six-position": 12.0, "gyro-bias": 3.0})
    session = Session.create(tmp_path, "partial", device)
    six = steps["six-position"]
    held = np.isin(six.data[:, six.columns.index("side")], [0, 1, 2])  # +x and -x so far
    for step, rows in (("six-position", six.data[held]), ("gyro-bias", steps["gyro-bias"].data)):
        with session.begin_step(step, steps[step].columns, steps[step].rate_hz, {}) as writer:
            writer.append_block(rows)
    result = run_cli("replay", str(session.path))
    one_line_error(result, "1 step(s) not fitted", "six-position", "revision 0001", "other 1")
    assert "six-position not fitted:" in result.stdout  # beside the gyro bias it did fit
    assert "gyro-bias" in result.stdout
    calibration = json.loads((session.path / "calibration.json").read_text())
    assert set(calibration["sensors"]) == {"gyro"}
    assert run_cli("check", str(session.path)).returncode == 0


def one_line_error(result, *words: str) -> None:
    assert result.returncode == 1, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("tumblecal: error: ")
    for word in words:
        assert word in lines[0], lines[0]


def edit_raw_value(session: Path) -> None:
    raw = session / "raw" / "gyro-bias.csv"
    lines = raw.read_text().splitlines(keepends=True)
    lines[5] = "0.04,oops,1,2\n"
    raw.write_text("".join(lines))


def change_raw_digit(session: Path) -> None:
    raw = session / "raw" / "gyro-bias.csv"
    text = raw.read_text()
    raw.write_text(text.replace("\n0.05,", "\n0.05000001,", 1))


def truncate_raw(session: Path) -> None:
    raw = session / "raw" / "tumble.csv"
    raw.write_bytes(raw.read_bytes()[:-7])


def manifest_edit(change):
    def edit(session: Path) -> None:
        path = session / "session.json"
        path.write_text(change(json.loads(path.read_text())))

    return edit


def raw_path(path: str):
    def change(manifest: dict) -> str:
        manifest["steps"]["tumble"]["raw"] = path
        return json.dumps(manifest)

    return change


BAD = {
    "edited raw value": (edit_raw_value, ("gyro-bias.csv:6",)),
    "hash mismatch": (change_raw_digit, ("sha256", "gyro-bias.csv")),
    "truncated raw": (truncate_raw, ("tumble.csv:", "cut short")),
    "manifest not json": (
        lambda s: (s / "session.json").write_text('{"format": '),
        ("not valid JSON",),
    ),
    "manifest too large": (
        lambda s: (s / "session.json").write_text(" " * 1_100_000 + "{}"),
        ("too large",),
    ),
    "path with ..": (manifest_edit(raw_path("raw/../../../etc/passwd")), ("outside",)),
    "absolute path": (manifest_edit(raw_path("/etc/passwd")), ("outside",)),
    "unknown step": (
        manifest_edit(
            lambda m: json.dumps({**m, "steps": {**m["steps"], "juggling": m["steps"]["tumble"]}})
        ),
        ("juggling",),
    ),
    "newer version": (
        manifest_edit(lambda m: json.dumps({**m, "format_version": 7})),
        ("version 7", "version 1"),
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_sessions_fail_with_one_line_and_change_nothing(simulated, tmp_path, case) -> None:
    session = fresh_copy(simulated, tmp_path)
    damage, words = BAD[case]
    damage(session)
    before = snapshot(session.parent)
    for command in (
        ["replay", str(session)],
        ["check", str(session)],
        ["export", str(session), "--format", "json", "-o", str(tmp_path / "o.json")],
    ):
        result = run_cli(*command)
        if command[0] == "export" and case in (
            "edited raw value",
            "hash mismatch",
            "truncated raw",
        ):
            assert result.returncode == 0  # export reads calibration.json only
            continue
        one_line_error(result, *words)
        assert snapshot(session.parent) == before


def test_a_raw_file_cut_short_is_named_by_check_and_its_rows_kept_by_recover(
    simulated, tmp_path
) -> None:
    """No copy left to restore: check and replay say how to keep the rows before the cut,
    and recover --step keeps them, the cut file beside them, so replay fits the step again."""
    session = fresh_copy(simulated, tmp_path)
    raw = session / "raw" / "tumble.csv"
    raw.write_bytes(raw.read_bytes()[:-20])
    cut = raw.read_bytes()
    advice = f"`tumblecal recover {session} --step tumble`"
    for command in ("check", "replay"):
        one_line_error(run_cli(command, str(session)), "the last line is cut short", advice)
    one_line_error(run_cli("recover", str(session), "--step", "six-side"), "six-side")
    result = run_cli("recover", str(session), "--step", "tumble", "--json")
    assert result.returncode == 0, result.stderr
    kept = json.loads(result.stdout)
    rows = cut.count(b"\n") - 1
    assert (kept["rows"], kept["left_out_lines"]) == (rows, [rows + 2])
    assert Path(kept["kept_as"]).read_bytes() == cut
    checked = run_cli("check", str(session))
    assert checked.returncode == 0, checked.stderr
    assert "tumble: `tumblecal recover --step` kept its readable rows" in checked.stdout
    assert run_cli("replay", str(session)).returncode == 0
    one_line_error(run_cli("recover", str(session), "--step", "tumble"), "nothing to salvage")


def test_a_broken_calibration_is_found_by_check_and_mended_by_replay(simulated, tmp_path) -> None:
    session = fresh_copy(simulated, tmp_path)
    path = session / "calibration.json"
    calibration = json.loads(path.read_text())
    calibration["sensors"]["accel"]["b"] = [0.0, 0.0]
    path.write_text(json.dumps(calibration))
    before = snapshot(session.parent)
    for command in (
        ["check", str(session)],
        ["export", str(session), "--format", "c-header", "-o", str(tmp_path / "cal.h")],
    ):
        one_line_error(run_cli(*command), "sensors/accel/b: [0.0, 0.0] is too short")
        assert snapshot(session.parent) == before
    # the raw data are intact: a replay writes a whole calibration again
    assert run_cli("replay", str(session)).returncode == 0
    assert run_cli("check", str(session)).returncode == 0


def test_a_calibration_changed_after_its_replay_is_found_and_not_exported(
    simulated, tmp_path
) -> None:
    """A value edited by hand, the schema still met: check and export name it, replay mends."""
    session = fresh_copy(simulated, tmp_path)
    path = session / "calibration.json"
    calibration = json.loads(path.read_text())
    calibration["sensors"]["mag"]["b"][2] += 0.5
    path.write_text(json.dumps(calibration, indent=2))
    before = snapshot(session.parent)
    said = ("calibration.json's mag is not revision 0001's tumble fit", "(they differ at b[2])")
    one_line_error(run_cli("check", str(session)), *said)
    one_line_error(
        run_cli("export", str(session), "--format", "c-header", "-o", str(tmp_path / "c.h")), *said
    )
    assert snapshot(session.parent) == before
    assert not (tmp_path / "c.h").exists()
    calibration["sensors"]["mag"]["b"][2] -= 0.5
    del calibration["sensors"]["accel"]  # a sensor left out is found too
    path.write_text(json.dumps(calibration, indent=2))
    one_line_error(run_cli("check", str(session)), "lacks the accel that revision 0001 gives")
    assert run_cli("replay", str(session)).returncode == 0
    assert run_cli("check", str(session)).returncode == 0


def test_a_replay_the_disk_refuses_leaves_the_session_as_it_was(simulated, tmp_path) -> None:
    """Files past 60 kB refused (RLIMIT_FSIZE, as a full disk refuses them): no half revision."""
    session = fresh_copy(simulated, tmp_path)
    before = snapshot(session.parent)

    replay = run_cli("replay", str(session), file_limit=60_000)
    one_line_error(replay, "no new revision, fits/ is as it was", "(File too large)")
    assert snapshot(session.parent) == before
    assert sorted(p.name for p in (session / "fits").iterdir()) == ["0001"]


def test_an_import_the_disk_refuses_keeps_no_part_of_it(tmp_path) -> None:
    log = tmp_path / "tumble.csv"
    rows = np.random.default_rng(0).integers(-900, 900, size=(5000, 3))
    log.write_text("mx,my,mz\n" + "".join(f"{x},{y},{z}\n" for x, y, z in rows))
    folder = tmp_path / "sessions"
    argv = ["import", str(log), "--step", "tumble", "--sensor", "mag", "--into", "lab"]

    refused = run_cli(*argv, "--sessions-dir", str(folder), file_limit=20_000)
    one_line_error(refused, "(File too large)", "nothing was imported, import again once it fits")
    assert list(folder.iterdir()) == []  # the session made for it held nothing: gone
    imported = run_cli(*argv, "--sessions-dir", str(folder))
    assert imported.returncode == 0, imported.stderr
    (session,) = folder.iterdir()
    assert len(Session.open(session).read_raw("tumble").data) == 5000


def test_each_revision_lists_its_files_sums_and_check_holds_them(simulated, tmp_path) -> None:
    session = fresh_copy(simulated, tmp_path)
    revision = session / "fits" / "0001"
    listed = (revision / "SHA256SUMS").read_text().splitlines()
    assert {line.split("  ")[1] for line in listed} == {
        str(p.relative_to(revision)) for p in revision.rglob("*") if p.is_file()
    } - {"SHA256SUMS"}
    if shutil.which("sha256sum"):  # the format coreutils reads, so anyone can check a revision
        coreutils = subprocess.run(["sha256sum", "-c", "--quiet", "SHA256SUMS"], cwd=revision)
        assert coreutils.returncode == 0
    residual = revision / "residuals" / "tumble-validation.csv"
    residual.write_text(residual.read_text()[:-200])  # cut short: no longer the file written
    one_line_error(run_cli("check", str(session)), "tumble-validation.csv: not the file SHA256SUMS")
    residual.unlink()
    one_line_error(run_cli("check", str(session)), "tumble-validation.csv: removed from revision")


def test_check_as_json_for_scripts(simulated, tmp_path) -> None:
    session = fresh_copy(simulated, tmp_path)
    good = run_cli("check", str(session), "--json")
    assert good.returncode == 0, good.stderr
    findings = json.loads(good.stdout)
    assert (findings["ok"], findings["problems"], findings["revisions"]) == (True, [], ["0001"])
    edit_raw_value(session)
    bad = run_cli("check", str(session), "--json")
    assert bad.returncode == 1  # a script hears it from the status, and reads why
    assert bad.stderr == ""
    findings = json.loads(bad.stdout)
    assert findings["ok"] is False
    (problem,) = findings["problems"]
    assert "gyro-bias.csv:6: not a row of 4 numbers" in problem


def test_check_notes_a_calibration_older_than_the_newest_revision(simulated, tmp_path) -> None:
    session = fresh_copy(simulated, tmp_path)
    shutil.copytree(session / "fits" / "0001", session / "fits" / "0002")
    result = run_cli("check", ".", cwd=session)  # from inside the session's folder
    assert result.returncode == 0, result.stderr
    assert "note: calibration.json is of revision 0001; the newest is 0002" in result.stdout


def test_an_import_in_the_wrong_unit_is_named_and_restated(tmp_path) -> None:
    """A 180 deg turn logged in dps, imported without its unit, reads 180 / 16 = 11.25 deg."""
    t_s = np.arange(300) / 100
    rates = np.zeros((300, 3))
    rates[60:260, 0] = 90.0  # dps, about x
    turn = tmp_path / "turn.csv"
    turn.write_text(
        "t_s,gx,gy,gz\n"
        + "".join(f"{t},{x},{y},{z}\n" for t, (x, y, z) in zip(t_s, rates, strict=True))
    )
    folder = ["--sessions-dir", str(tmp_path / "sessions")]
    imported = run_cli("import", str(turn), "--step", "gyro-scale", "--into", "lab", *folder)
    assert imported.returncode == 0, imported.stderr
    replay = run_cli("replay", "lab", *folder)
    one_line_error(replay, "it reads as 1 counts/dps, as a log in dps would: 1")
    command = re.search(r"`(tumblecal import [^`]+)` records it", replay.stderr)
    assert command is not None, replay.stderr
    argv = shlex.split(command.group(1))[1:]
    assert argv[-2:] == ["--units", "gyro=1"]
    session = tmp_path / "sessions" / argv[argv.index("--into") + 1]
    raw_before = (session / "raw" / "gyro-scale.csv").read_bytes()
    restated = run_cli(*argv, *folder)  # the command the error gave, as printed
    assert restated.returncode == 0, restated.stderr
    assert "recorded counts per unit gyro=1 (was the device's)" in restated.stdout
    assert (session / "raw" / "gyro-scale.csv").read_bytes() == raw_before
    options = json.loads((session / "session.json").read_text())["steps"]["gyro-scale"]["options"]
    assert options["counts_per_unit"] == {"gyro": 1.0}
    assert options["restated"][0]["counts_per_unit"] is None
    fitted = run_cli("replay", "lab", *folder, "--json")
    assert fitted.returncode == 0, fitted.stderr
    scale = json.loads(fitted.stdout)["sensors"]["gyro"]["A"]
    assert scale[0][0] == pytest.approx(1.0, rel=1e-3)  # dps per dps
    # the same units again, no units at all, or other rows: nothing is rewritten
    one_line_error(run_cli(*argv, *folder), "already holds these rows in these units")
    one_line_error(run_cli(*argv[:-2], *folder), "add --units to correct its units")
    turn.write_text(turn.read_text().replace("90.0", "91.0", 1))
    one_line_error(run_cli(*argv, *folder), "of other rows")
    # a fit made before a restatement is noted as stale by check
    turn.write_text(turn.read_text().replace("91.0", "90.0", 1))
    assert run_cli(*argv[:-1], "gyro=2", *folder).returncode == 0
    check = run_cli("check", "lab", *folder)
    assert check.returncode == 0, check.stderr
    assert "fitted before gyro-scale's options changed (its units restated)" in check.stdout


def test_unknown_steps_and_unsafe_ids_fail_cleanly(simulated, tmp_path) -> None:
    folder = str(tmp_path)
    csv = tmp_path / "x.csv"
    csv.write_text("1,2,3\n4,5,6\n")
    one_line_error(
        run_cli(
            "import", str(csv), "--step", "juggling", "--into", "new", "--sessions-dir", folder
        ),
        "unknown step",
    )
    one_line_error(run_cli("replay", "bad id!", "--sessions-dir", folder), "not a session id")
    one_line_error(
        run_cli("simulate", "session", "--label", "../escape", "--sessions-dir", folder),
        "not allowed",
    )
    # a length or a sensitivity no step can use is a usage error naming its flag, before any
    # session is made
    for flag, value, said in (
        ("--duration", "tumble=-3", "'tumble=-3': must be positive"),
        ("--duration", "tumble=0", "'tumble=0': must be positive"),
        ("--duration", "gyro-drift=nan", "must be a finite number"),
        ("--duration", "juggling=3", "NAME one of six-position, minmax"),
        ("--units", "gyro=0", "'gyro=0': must be positive"),
        ("--units", "gyro=-16", "must be positive"),
        ("--units", "gyro=nan", "must be a finite number"),
        ("--units", "bogus=3", "NAME one of accel, mag, gyro (e.g. accel=9.80665)"),
    ):
        command = (
            ("simulate", "session")
            if flag == "--duration"
            else ("import", str(csv), "--step", "gyro-bias", "--into", "new")
        )
        result = run_cli(*command, flag, value, "--sessions-dir", folder)
        assert result.returncode == 2, result.stderr
        assert f"argument {flag}: " in result.stderr
        assert said in result.stderr
    one_line_error(
        run_cli(
            "import", str(csv), "--step", "gyro-bias", "--units", "accel=1000", "--into", "new",
            "--sessions-dir", folder,
        ),
        "the gyro-bias step imported holds no accel columns (it holds gyro)",
    )  # fmt: skip
    one_line_error(
        run_cli(
            "import", str(csv), "--step", "minmax", "--into", "a/../b", "--sessions-dir", folder
        ),
        "no such session",
    )
    assert not any(tmp_path.glob("*/session.json"))
    interrupted = next(Path(__file__).resolve().parents[2].glob("sessions/*-example-interrupted"))
    one_line_error(
        run_cli("export", str(interrupted), "-o", str(tmp_path / "x.json")), "no calibration yet"
    )
    two_columns = tmp_path / "two.csv"
    two_columns.write_text("1,2\n3,4\n5,6\n")
    one_line_error(run_cli("fit", "gyro-drift", str(two_columns)), "where a sensor has three")


def test_a_sessions_dir_that_is_a_file_is_refused(tmp_path) -> None:
    not_a_folder = tmp_path / "file"
    not_a_folder.write_text("x")
    one_line_error(run_cli("sessions", "--sessions-dir", str(not_a_folder)), "not a folder")


def test_a_file_where_the_sessions_folder_should_be_names_the_setting_to_change(tmp_path) -> None:
    (tmp_path / "sessions").write_text("not a folder")
    simulated = ("--driver", "simulator", "--speed", "100", "--seconds", "2")
    said = "sessions is a file, not a folder of sessions: give "
    runs = {
        "TUMBLECAL_SESSIONS a folder": run_cli(
            "capture", "gyro-bias", "--into", "a", *simulated, cwd=tmp_path,
            env={"TUMBLECAL_SESSIONS": "sessions"},
        ),
        "--sessions-dir a folder": run_cli("sessions", "--sessions-dir", "sessions", cwd=tmp_path),
        "--sessions-dir (or TUMBLECAL_SESSIONS) a folder": run_cli(
            "sessions", cwd=tmp_path, env={"TUMBLECAL_SESSIONS": ""}
        ),
    }  # fmt: skip
    for named, result in runs.items():
        assert result.returncode == 1
        assert result.stderr == f"tumblecal: error: {said}{named}\n"
    assert (tmp_path / "sessions").read_text() == "not a folder"


def test_an_id_no_session_has_is_refused_where_a_label_would_make_a_session(tmp_path) -> None:
    """A mistyped id once made a session labelled with it (20261218T...Z-20261218T000000Z-x)."""
    where = ("--sessions-dir", str(tmp_path))
    simulated = ("--driver", "simulator", "--speed", "100", "--seconds", "2")
    for typo in ("20261218T000000Z-bench", "20261218T000000Z"):
        result = run_cli("capture", "gyro-bias", "--into", typo, *simulated, *where)
        assert result.returncode == 1
        assert result.stderr == (
            f"tumblecal: error: no session {typo} in {tmp_path}: `tumblecal sessions` lists "
            "them; a new session is named by a label alone (--into bench), its id made from the "
            "time\n"
        )
    assert list(tmp_path.iterdir()) == []
    assert run_cli("capture", "gyro-bias", "--into", "bench", *simulated, *where).returncode == 0


def test_a_reference_for_a_step_of_no_field_is_refused(tmp_path) -> None:
    rest = tmp_path / "rest.csv"
    rest.write_text("t_s,gx,gy,gz\n" + "".join(f"{k / 100},1,2,3\n" for k in range(50)))
    where = ("--into", "bench", "--sessions-dir", str(tmp_path / "s"))
    result = run_cli("import", str(rest), "--step", "gyro-bias", "--reference", "45", *where)
    assert result.returncode == 1
    assert result.stderr == (
        "tumblecal: error: --reference is the field an accelerometer or magnetometer reads (g or "
        "uT), and gyro-bias records neither: leave it out\n"
    )
    assert not (tmp_path / "s").exists()


def test_a_tumble_fit_method_for_a_session_of_no_tumble_is_refused(tmp_path) -> None:
    where = ("--sessions-dir", str(tmp_path))
    simulated = ("--driver", "simulator", "--speed", "100", "--seconds", "2")
    assert run_cli("capture", "gyro-bias", "--into", "rest", *simulated, *where).returncode == 0
    (session,) = tmp_path.iterdir()
    for flag in (("--method", "ils"), ("--mag-axes", "x,-y,-z")):
        result = run_cli("replay", "rest", *flag, *where)
        assert result.returncode == 1
        assert result.stderr.startswith(f"tumblecal: error: {session.name} holds no tumble: ")
    assert not (session / "fits").exists()  # refused before any fit


def test_import_of_the_adafruit_sketchs_lines_reads_them_in_its_units(tmp_path) -> None:
    """The same tumble logged as BNO055 counts and as the Adafruit sketch prints it (m/s^2, uT,
    rad/s, two decimals) imports to one calibration: the sketch's units are the format's."""
    from tumblecal.algorithms.simulate import simulate_tumble

    tumble = simulate_tumble(1500, seed=4, counts_per_g=1000, counts_per_ut=16)
    counts = tmp_path / "counts.csv"
    counts.write_text(
        "ax,ay,az,mx,my,mz\n"
        + "".join(
            f"{a[0]},{a[1]},{a[2]},{m[0]},{m[1]},{m[2]}\n"
            for a, m in zip(tumble.accel, tumble.mag, strict=True)
        )
    )
    log = tmp_path / "read_all_data.log"
    log.write_text(
        "Orientation Sensor Test\n\n"
        + "".join(
            adafruit_loop(tuple(a * 9.80665 / 1000), tuple(m / 16), (0.01, -0.02, 0.0))
            for a, m in zip(tumble.accel, tumble.mag, strict=True)
        )
    )
    sessions = str(tmp_path / "s")
    for path, label in ((counts, "counts"), (log, "sketch")):
        result = run_cli("import", str(path), "--step", "tumble", "--into", label,
                         "--sessions-dir", sessions)  # fmt: skip
        assert result.returncode == 0, result.stderr
    assert "imported 1500 rows" in result.stdout
    assert (
        "read the values as Adafruit_BNO055 events give them: m/s^2, uT, rad/s (accel=9.80665 "
        "mag=1 gyro=0.0174533); if its gyro printed dps (Adafruit_BNO055 before 1.5.0), import "
        "again with --units gyro=1"
    ) in result.stdout
    fits = {}
    for label in ("counts", "sketch"):
        replayed = run_cli("replay", label, "--json", "--sessions-dir", sessions)
        assert replayed.returncode == 0, replayed.stderr
        fits[label] = json.loads(replayed.stdout)["sensors"]
    for sensor, raw, per_count in (
        ("accel", tumble.accel, 9.80665 / 1000),
        ("mag", tumble.mag, 1 / 16),
    ):
        corrected = {
            label: raw * (per_count if label == "sketch" else 1) @ np.array(fit[sensor]["A"]).T
            + fit[sensor]["b"]
            for label, fit in fits.items()
        }
        norms = {label: np.linalg.norm(c, axis=1) for label, c in corrected.items()}
        # the two decimals a sketch prints are all that differs
        np.testing.assert_allclose(norms["sketch"], norms["counts"], rtol=2e-3)
        assert fits["sketch"][sensor]["reference_magnitude"] == pytest.approx(
            fits["counts"][sensor]["reference_magnitude"], rel=1e-3
        )
    # a library that printed dps: said again, recorded as the step's units
    again = run_cli("import", str(log), "--step", "tumble", "--into", "sketch", "--units",
                    "gyro=1", "--sessions-dir", sessions)  # fmt: skip
    assert again.returncode == 0, again.stderr
    (sketch,) = (tmp_path / "s").glob("*-sketch")
    options = Session.open(sketch).steps["tumble"]["options"]
    assert options["counts_per_unit"]["gyro"] == 1
