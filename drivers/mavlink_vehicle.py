"""An autopilot (ArduPilot, PX4) over MAVLink: its parameters read and set as its ground
stations do, each set checked by the PARAM_VALUE the vehicle sends back [1].

MAVLink is pymavlink's: the `mavlink` extra (pip install 'tumblecal[mavlink]').

References
----------
.. [1] MAVLink parameter protocol: PARAM_REQUEST_READ and PARAM_SET are each answered by a
   PARAM_VALUE of the parameter's (new) value; a sender retries one that does not come.
"""

import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from tumblecal.algorithms.autopilot import MAV_PARAM_TYPE_REAL32
from tumblecal.drivers.serial_port import close_port, open_port, port_kept
from tumblecal.drivers.source import DeviceError

READ_TIMEOUT_S = 0.05
REPLY_WAIT_S = 1.0  # for each try's PARAM_VALUEs, as MAVProxy waits
TRIES = 3
GROUND_STATION = (255, 190)  # the system and component ids MAVProxy and QGroundControl use
AUTOPILOT_CODES = {3: "ardupilot", 12: "px4"}  # MAV_AUTOPILOT_ARDUPILOTMEGA, MAV_AUTOPILOT_PX4
MAV_TYPE_GCS = 6  # a ground station's heartbeat, which is not the vehicle's


def mavlink() -> ModuleType:
    """pymavlink's MAVLink 2 messages, or DeviceError saying how to install them."""
    try:
        from pymavlink.dialects.v20 import common
    except ImportError:
        raise DeviceError(
            "talking to an autopilot needs pymavlink: pip install 'tumblecal[mavlink]'"
        ) from None
    return common


@dataclass(frozen=True)
class Vehicle:
    """Who sent the heartbeat: its MAVLink system and component, and its autopilot."""

    system: int
    component: int
    autopilot: str  # a key of algorithms.autopilot.AUTOPILOTS


def float32(value: float) -> float:
    """A value as a parameter holds it: MAVLink carries each as a float32."""
    return float(np.float32(value))


class MavlinkVehicle:
    """The autopilot on `port`; `clock` times the waits."""

    def __init__(
        self, port: str, baud: int = 115200, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self._messages = mavlink()
        self.port = port
        self._clock = clock
        self._mav = self._messages.MAVLink(None, *GROUND_STATION)
        self._mav.robust_parsing = True  # garbage is skipped, not raised
        self._serial = open_port(
            port,
            baud,
            READ_TIMEOUT_S,
            "an autopilot's parameters are set over its port both ways, each answered: give "
            "its serial port (or a pyserial URL)",
        )
        self.vehicle: Vehicle | None = None

    def _received(self, wait_s: float) -> Iterator[Any]:
        """The MAVLink messages that come whole, for `wait_s`."""
        deadline = self._clock() + wait_s
        while self._clock() < deadline:
            with port_kept(self.port):
                data = self._serial.read(max(1, self._serial.in_waiting))
            for message in self._mav.parse_buffer(data) or ():
                if message.get_type() != "BAD_DATA":
                    yield message

    def _send(self, message: Any) -> None:
        with port_kept(self.port):
            self._serial.write(message.pack(self._mav))

    def heartbeat(self, wait_s: float) -> Vehicle:
        """The first autopilot heartbeat in `wait_s`, or DeviceError."""
        others = set()
        for message in self._received(wait_s):
            if message.get_type() != "HEARTBEAT" or message.type == MAV_TYPE_GCS:
                continue
            if message.autopilot in AUTOPILOT_CODES:
                self.vehicle = Vehicle(
                    message.get_srcSystem(),
                    message.get_srcComponent(),
                    AUTOPILOT_CODES[message.autopilot],
                )
                return self.vehicle
            others.add(message.autopilot)
        if others:
            raise DeviceError(
                f"the heartbeats on {self.port} are of MAV_AUTOPILOT {sorted(others)}, not "
                "ArduPilot's (3) or PX4's (12), whose parameters tumblecal writes"
            )
        raise DeviceError(
            f"no MAVLink heartbeat on {self.port} in {wait_s:g} s: check --baud, and that the "
            "port is the autopilot's (its USB port, or a telemetry radio's)"
        )

    def _exchange(
        self, pending: dict[str, float | None], ask: Callable[[str, float | None], Any]
    ) -> dict[str, float]:
        """Send `ask(name, value)` for each pending name, and take the PARAM_VALUEs that
        answer them (of the value asked for, where one was), TRIES times over the rest."""
        vehicle = self._vehicle()
        answered: dict[str, float] = {}
        for _ in range(TRIES):
            waiting = {n: v for n, v in pending.items() if n not in answered}
            if not waiting:
                break
            for name, value in waiting.items():
                self._send(ask(name, value))
            for message in self._received(REPLY_WAIT_S):
                if message.get_type() != "PARAM_VALUE" or message.get_srcSystem() != vehicle.system:
                    continue
                name, value = message.param_id, float32(message.param_value)
                if name in waiting and waiting[name] in (None, value):
                    answered[name] = value
                if all(n in answered for n in waiting):
                    break
        return answered

    def read(self, names: Iterable[str]) -> dict[str, float]:
        """The vehicle's values of `names`: those it has (it answers no name it lacks)."""
        vehicle = self._vehicle()
        return self._exchange(
            dict.fromkeys(names),
            lambda name, _: self._mav.param_request_read_encode(
                vehicle.system, vehicle.component, name.encode(), -1
            ),
        )

    def set(self, values: Mapping[str, float]) -> dict[str, float]:
        """Set each parameter; gives those the vehicle sent back at the value set."""
        vehicle = self._vehicle()
        return self._exchange(
            {name: float32(value) for name, value in values.items()},
            lambda name, value: self._mav.param_set_encode(
                vehicle.system, vehicle.component, name.encode(), value, MAV_PARAM_TYPE_REAL32
            ),
        )

    def _vehicle(self) -> Vehicle:
        if self.vehicle is None:
            raise DeviceError("no heartbeat read yet: call heartbeat() first")
        return self.vehicle

    def close(self) -> None:
        close_port(self._serial)
