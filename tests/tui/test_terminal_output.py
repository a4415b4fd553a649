"""A summary on a terminal wraps to its width; piped, every line stays whole for scripts."""

import fcntl
import io
import os
import struct
import termios

import pytest

from tests.conftest import on_a_terminal, run_cli
from tumblecal.tui.output import say


@pytest.fixture(scope="module")
def partial_tumble(tmp_path_factory) -> str:
    """A tumble missing part of the sphere: its fit warns in lines past 80 columns."""
    log = tmp_path_factory.mktemp("partial") / "partial.csv"
    made = run_cli(
        "simulate", "tumble", "--samples", "1500", "--seed", "1", "--scenario", "partial",
        "--out", str(log),
    )  # fmt: skip
    assert made.returncode == 0, made.stderr
    return str(log)


def test_a_fit_summary_fits_an_80_column_terminal(partial_tumble) -> None:
    piped = run_cli("fit", "tumble", partial_tumble, "--sensor", "mag")
    assert piped.returncode == 0, piped.stderr
    long_lines = [line for line in piped.stdout.splitlines() if len(line) > 80]
    assert any(line.startswith("warning: ") for line in long_lines)  # whole, for grep

    shown = on_a_terminal("fit", "tumble", partial_tumble, "--sensor", "mag", columns=80)
    lines = shown.splitlines()
    assert max(map(len, lines)) <= 80
    assert shown.split() == piped.stdout.split()  # every word kept, in order
    for line in long_lines:  # each wrapped under its text, one line a warning still
        assert sum(other.startswith(line[:40]) for other in lines) == 1
    warned = lines.index(next(line for line in lines if line.startswith("warning: ")))
    assert lines[warned + 1].startswith(" " * len("warning: ") + lines[warned + 1].split()[0])


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize(
    ("line", "indent"),
    [
        ("warning: " + "word " * 12, 9),
        ("    note: " + "word " * 12, 10),
        ("drift       second half " + "word " * 10, 12),
        ("a-label-of-twenty-eight-chars  " + "word " * 8, 4),  # its column too narrow
    ],
)
def test_a_wrapped_line_hangs_under_its_text(monkeypatch, line: str, indent: int) -> None:
    monkeypatch.setenv("COLUMNS", "40")
    terminal = Terminal()
    say(line.rstrip(), terminal)
    first, *rest = terminal.getvalue().splitlines()
    assert rest
    assert all(len(wrapped) <= 40 for wrapped in [first, *rest])
    assert all(len(wrapped) - len(wrapped.lstrip()) == indent for wrapped in rest)
    assert " ".join(terminal.getvalue().split()) == " ".join(line.split())


def test_a_line_that_fits_is_left_as_it_is(monkeypatch) -> None:
    monkeypatch.setenv("COLUMNS", "40")
    terminal, pipe = Terminal(), io.StringIO()
    say("  [ 6.02783e-05   6.77208e-08]\n" + "word " * 20, terminal)
    say("word " * 20, pipe)
    assert terminal.getvalue().splitlines()[0] == "  [ 6.02783e-05   6.77208e-08]"
    assert pipe.getvalue() == "word " * 20 + "\n"
    ending, piped = Terminal(), io.StringIO()
    say("the last line\n", ending)  # a blank line after it, as print gives
    say("the last line\n", piped)
    assert ending.getvalue() == piped.getvalue() == "the last line\n\n"


def test_a_line_wraps_to_the_width_of_the_terminal_it_goes_to(monkeypatch) -> None:
    """stderr on a terminal 50 wide wraps there, whatever stdout is (a pipe in a script)."""
    monkeypatch.delenv("COLUMNS", raising=False)
    master, slave = os.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 50, 0, 0))
    line = "warning: " + "word " * 30
    with open(slave, "w", closefd=True) as terminal:
        say(line.rstrip(), terminal)
    shown = os.read(master, 4096).decode().replace("\r\n", "\n")
    os.close(master)
    assert len(shown.splitlines()) > 1
    assert max(len(wrapped) for wrapped in shown.splitlines()) <= 50
