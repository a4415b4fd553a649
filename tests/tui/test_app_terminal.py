"""The app in its own process on a pseudo-terminal, as over SSH: when the user quits, the link
drops or the process is told to stop, the recording ends with its step closed and every row
kept."""

import fcntl
import os
import pty
import signal
import struct
import subprocess
import sys
import termios
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from tumblecal.algorithms.session.directory import Session
from tumblecal.algorithms.session.names import find_sessions

DOWN, ENTER, SPACE = b"\x1b[B", b"\r", b" "


class Terminal:
    """A pty the app runs on; its screen output is drained so the app never blocks writing."""

    def __init__(self, sessions_dir: Path) -> None:
        self.master, slave = pty.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 80, 0, 0))
        self.app = subprocess.Popen(
            [sys.executable, "-m", "tumblecal.tui.cli", "app", "--sessions-dir", str(sessions_dir)],
            stdin=slave,
            stdout=slave,
            stderr=slave,
            start_new_session=True,  # the pty is all it has, as a login shell's job
            env={**os.environ, "TERM": "xterm-256color"},
        )
        os.close(slave)
        self.screen = b""
        threading.Thread(target=self._drain, daemon=True).start()

    def _drain(self) -> None:
        try:
            while chunk := os.read(self.master, 65536):
                self.screen += chunk
        except OSError:  # the far end hung up
            pass

    def type(self, *keys: bytes) -> None:
        for key in keys:
            os.write(self.master, key)
            time.sleep(0.1)

    def hang_up(self) -> None:
        os.close(self.master)

    def close(self) -> None:
        if self.app.poll() is None:
            self.app.kill()
            self.app.wait()


def until(condition: Callable[[], bool], what: str, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def recorded_rows(sessions_dir: Path) -> int:
    folders = list(find_sessions(sessions_dir))
    if not folders:
        return 0
    session = Session.open(folders[0])
    if "tumble" not in session.steps:  # the session is made a moment before its first step
        return 0
    raw = session.raw_path("tumble")
    return max(0, len(raw.read_bytes().splitlines()) - 1) if raw.exists() else 0


@pytest.mark.parametrize(
    ("stop", "exit_code"),
    [
        ("q", 0),
        ("q_while_recording", 0),
        ("hang_up", 128 + signal.SIGHUP),
        ("sigterm", 128 + signal.SIGTERM),
    ],
)
def test_a_dropped_link_ends_the_recording_and_keeps_every_row(
    tmp_path, stop: str, exit_code: int
) -> None:
    terminal = Terminal(tmp_path)
    try:
        until(lambda: b"open a step" in terminal.screen, "the home screen")
        terminal.type(*[DOWN] * 6, ENTER)  # the tumble, seventh on the list
        until(lambda: b"space: record" in terminal.screen, "the tumble screen")
        terminal.type(SPACE)
        until(lambda: recorded_rows(tmp_path) > 50, "rows on disk")
        if stop == "q":
            terminal.screen = b""
            terminal.type(b"\x1b")  # back to the home screen
            until(lambda: b"open a step" in terminal.screen, "the home screen again")
            terminal.type(b"q")
        elif stop == "q_while_recording":
            terminal.type(b"q")
        elif stop == "hang_up":
            terminal.hang_up()
        else:
            terminal.app.send_signal(signal.SIGTERM)
        assert terminal.app.wait(timeout=20) == exit_code
    finally:
        terminal.close()
    session = Session.open(next(find_sessions(tmp_path)))
    record = session.steps["tumble"]
    assert record["status"] == "complete"
    assert record["samples"] == recorded_rows(tmp_path) > 50
    assert len(session.read_raw("tumble").data) == record["samples"]
