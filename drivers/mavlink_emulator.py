"""An autopilot's MAVLink parameter service, served on a pseudo-terminal, for tests and demos
without a vehicle: a heartbeat a second, and each PARAM_REQUEST_READ or PARAM_SET of a
parameter it has answered by a PARAM_VALUE of its (new) value, as ArduPilot and PX4 answer
them. A name it lacks gets no answer, as from a vehicle without that sensor."""

import time
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import numpy as np

from tumblecal.algorithms.autopilot import MAV_PARAM_TYPE_REAL32
from tumblecal.drivers.mavlink_vehicle import AUTOPILOT_CODES, mavlink
from tumblecal.drivers.pty_device import PtyDevice

HEARTBEAT_S = 1.0
MAV_TYPE_QUADROTOR = 2
MAV_STATE_STANDBY = 3


class EmulatedAutopilot:
    """The parameter service of an `autopilot` ("ardupilot", "px4") whose parameters are
    `values`; MAVLink system `system`. A PARAM_SET of a name in `deaf_to` is never taken or
    answered, as one lost on a noisy link every time."""

    def __init__(
        self,
        autopilot: str,
        values: Mapping[str, float],
        system: int = 1,
        deaf_to: Iterable[str] = (),
    ) -> None:
        self.messages = mavlink()
        self.autopilot = autopilot
        self.values = {name: float(np.float32(v)) for name, v in values.items()}
        self.deaf_to = set(deaf_to)
        self.sets = 0  # PARAM_SETs taken
        self._mav = self.messages.MAVLink(None, system, 1)
        self._mav.robust_parsing = True
        self._heartbeat_due: float | None = None
        self._code = {name: code for code, name in AUTOPILOT_CODES.items()}[autopilot]

    def exchange(self, received: bytes, now: float) -> bytes:
        out = bytearray()
        if self._heartbeat_due is None or now >= self._heartbeat_due:
            self._heartbeat_due = now + HEARTBEAT_S
            heartbeat = self._mav.heartbeat_encode(
                MAV_TYPE_QUADROTOR, self._code, 0, 0, MAV_STATE_STANDBY
            )
            out += heartbeat.pack(self._mav)
        for message in self._mav.parse_buffer(received) or ():
            kind = message.get_type()
            if kind not in ("PARAM_REQUEST_READ", "PARAM_SET"):
                continue
            name = message.param_id
            if name not in self.values or (kind == "PARAM_SET" and name in self.deaf_to):
                continue
            if kind == "PARAM_SET":
                self.values[name] = float(np.float32(message.param_value))
                self.sets += 1
            out += self._value(name).pack(self._mav)
        return bytes(out)

    def _value(self, name: str) -> Any:
        """The PARAM_VALUE of `name`, with its index among the vehicle's parameters."""
        names = list(self.values)
        return self._mav.param_value_encode(
            name.encode(), self.values[name], MAV_PARAM_TYPE_REAL32, len(names), names.index(name)
        )


class PtyAutopilot(PtyDevice):
    """An emulated autopilot on a pseudo-terminal; what the host does not read is lost, as a
    vehicle's heartbeats are when nothing reads its port."""

    def __init__(
        self, autopilot: EmulatedAutopilot, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.autopilot = autopilot
        super().__init__("mavlink-autopilot", clock, drop_unread=True)

    def exchange(self, received: bytes, now: float) -> bytes:
        return self.autopilot.exchange(received, now)
