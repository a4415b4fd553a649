"""Shared fixtures: where the real recordings are, and a way to run the command line."""

import fcntl
import os
import resource
import signal
import struct
import subprocess
import sys
import termios
from pathlib import Path

import pytest

from tests.real_data import real_data_dir


@pytest.fixture
def real_data() -> Path:
    """The public recordings of ../shared/data; tests using them skip where they are absent."""
    folder = real_data_dir()
    if not (folder / "ece167-bno055").is_dir():
        pytest.skip(f"real recordings not found at {folder} (set TUMBLECAL_REAL_DATA)")
    return folder


def run_cli(
    *args: str,
    cwd: Path | None = None,
    env: dict[str, str] | None = None,
    file_limit: int | None = None,
    stdin: str | None = None,
) -> subprocess.CompletedProcess[str]:
    """Run `tumblecal ARGS` as a user would, in a separate process (`env` adds variables,
    `stdin` is piped in).

    `file_limit` has the operating system refuse writes past that many bytes of a file
    (RLIMIT_FSIZE): what a full disk does to a write, without needing one."""

    def small_files() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a refused write, not a killed process
        resource.setrlimit(resource.RLIMIT_FSIZE, (file_limit, resource.RLIM_INFINITY))

    return subprocess.run(
        [sys.executable, "-m", "tumblecal.tui.cli", *args],
        capture_output=True,
        text=True,
        input=stdin,
        cwd=cwd,
        env={**os.environ, **(env or {})},
        timeout=120,
        preexec_fn=None if file_limit is None else small_files,
    )


def on_a_terminal(*args: str, stream: str = "stdout", columns: int = 80) -> str:
    """What `tumblecal ARGS` shows on a terminal `columns` wide: its `stream` ("stdout" or
    "stderr") a pty, the other thrown away. It must exit 0."""
    master, slave = os.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, columns, 0, 0))
    env = {key: value for key, value in os.environ.items() if key not in ("COLUMNS", "LINES")}
    streams = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, stream: slave}
    command = subprocess.Popen(
        [sys.executable, "-m", "tumblecal.tui.cli", *args], env=env, **streams
    )
    os.close(slave)
    shown = b""
    try:
        while chunk := os.read(master, 4096):
            shown += chunk
    except OSError:  # the command ended and closed its end
        pass
    finally:
        os.close(master)
    assert command.wait(timeout=60) == 0, shown
    return shown.decode().replace("\r\n", "\n")


def tumble_only_session(sessions: Path, label: str = "tumble-only") -> tuple[str, ...]:
    """A session labelled `label` in `sessions` whose one step, a simulated tumble of all nine
    axes, is fitted: a calibration of accel and mag, and of the gyro from the turns between the
    tumble's holds. Gives the `--sessions-dir` flags that find it."""
    where = ("--sessions-dir", str(sessions))
    for command in (
        ("capture", "tumble", "--into", label, "--driver", "simulator", "--seconds", "20",
         "--speed", "20"),
        ("replay", label),
    ):  # fmt: skip
        result = run_cli(*command, *where)
        assert result.returncode == 0, result.stderr
    return where


def fields_only_session(sessions: Path, label: str = "fields-only") -> tuple[str, ...]:
    """A session labelled `label` in `sessions` whose one step, a tumble logged with the
    accelerometer and magnetometer alone, is fitted: a calibration without a gyro, which a
    tumble of all nine axes now gives. Gives the `--sessions-dir` flags that find it."""
    where = ("--sessions-dir", str(sessions))
    log = sessions.parent / f"{label}.csv"
    made = run_cli("simulate", "tumble", "--samples", "1500", "--seed", "2", "--out", str(log))
    assert made.returncode == 0, made.stderr
    for command in (
        # the course's counts, 0.5 (2^15 - 1) per g and 1 / 0.15 per uT
        ("import", str(log), "--step", "tumble", "--into", label, "--units", "accel=16383.5",
         "--units", f"mag={1 / 0.15!r}"),
        ("replay", label),
    ):  # fmt: skip
        result = run_cli(*command, *where)
        assert result.returncode == 0, result.stderr
    return where
