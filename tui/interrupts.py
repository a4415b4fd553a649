"""Ctrl-C, SIGTERM and SIGHUP (a dropped SSH link) end a headless command the same way: a
capture closes its step as incomplete with every row, and the exit status is the shell's."""

import signal
from types import TracebackType
from typing import Self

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


class HeldStop:
    """Holds Ctrl-C, SIGTERM and SIGHUP while a capture records, for `check` to raise between
    blocks: a signal raised mid-block would leave rows on disk that no count has seen. A second
    signal raises at once, for a source that hangs.
    """

    def __init__(self) -> None:
        self.pending: KeyboardInterrupt | None = None
        self._previous: dict[int, object] = {}

    def __enter__(self) -> Self:
        for number in (signal.SIGINT, *STOP_SIGNALS):
            self._previous[number] = signal.signal(number, self._hold)
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        for number, handler in self._previous.items():
            signal.signal(number, handler)  # type: ignore[arg-type]

    def _hold(self, number: int, _frame: object) -> None:
        if self.pending is not None:
            raise self.pending
        self.pending = KeyboardInterrupt() if number == signal.SIGINT else Stopped(number)

    def check(self) -> bool:
        """A capture's `stop`: raises the held signal, if any, at this safe point."""
        if self.pending is not None:
            raise self.pending
        return False


def interrupted_by(interrupt: KeyboardInterrupt) -> str:
    """`interrupted` for Ctrl-C, `stopped by SIGTERM` for a signal."""
    return f"stopped by {interrupt}" if isinstance(interrupt, Stopped) else "interrupted"


def exit_code(interrupt: KeyboardInterrupt) -> int:
    return interrupt.exit_code if isinstance(interrupt, Stopped) else 128 + signal.SIGINT
