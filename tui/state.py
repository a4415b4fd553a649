"""What the app's screens share: how to open the source, and the session being recorded into."""

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tumblecal.algorithms.motioncal import Library
from tumblecal.algorithms.replay import Replay
from tumblecal.algorithms.session.directory import Session
from tumblecal.drivers.source import Source


@dataclass(frozen=True)
class BoardPort:
    """Where a calibration goes back to: the serial port of a board running MotionCal's
    calibration sketch, its speed, and the library whose units its offsets take."""

    port: str
    baud: int
    library: Library


@dataclass
class Workbench:
    """The app's long-lived parts; screens get it when they are made."""

    # a source for a step (the simulator plays that step); its opening ends early on `stop()`
    open_source: Callable[[str, Callable[[], bool]], Source]
    sessions_dir: Path
    label: str = "tui"
    source_name: str | None = None  # shown on the home screen
    session: Session | None = None  # made on the first capture
    last_replay: Replay | None = None  # the newest fit, for the home screen
    # where the sensor turns (`LocalField.to_dict`), recorded with every step of the magnetometer
    local_field: dict[str, Any] | None = None
    board: BoardPort | None = None  # a lines source's port, which `s` sends the tumble's fit to

    def session_for(self, device: dict[str, Any]) -> Session:
        """The session to record into, made with the source's device on first use."""
        if self.session is None:
            self.session = Session.create(self.sessions_dir, self.label, device)
        return self.session

    def new_session(self) -> None:
        """The next capture starts a new session."""
        self.session = None
        self.last_replay = None
