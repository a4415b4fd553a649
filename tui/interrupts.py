"""Ctrl-C, SIGTERM and SIGHUP (a dropped SSH link) end a headless command the same way: a
capture closes its step as incomplete with every row, and the exit status is the shell's."""

import signal

STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


class Stopped(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised where Ctrl-C would be."""

    def __init__(self, number: int) -> None:
        super().__init__(signal.Signals(number).name)
        self.exit_code = 128 + number


def _raise_stopped(number: int, _frame: object) -> None:
    raise Stopped(number)


def raise_on_stop_signals() -> None:
    for number in STOP_SIGNALS:
        signal.signal(number, _raise_stopped)


def interrupted_by(interrupt: KeyboardInterrupt) -> str:
    """`interrupted` for Ctrl-C, `stopped by SIGTERM` for a signal."""
    return f"stopped by {interrupt}" if isinstance(interrupt, Stopped) else "interrupted"


def exit_code(interrupt: KeyboardInterrupt) -> int:
    return interrupt.exit_code if isinstance(interrupt, Stopped) else 128 + signal.SIGINT
