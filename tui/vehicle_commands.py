"""`send --device mavlink`: a session's calibration set on an autopilot (ArduPilot, PX4) over
MAVLink, as its ground stations set parameters, each checked by the value the vehicle sends
back; the vehicle's previous values are saved first, in a file that puts them back."""

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tumblecal.algorithms.autopilot import (
    AUTOPILOTS,
    Parameter,
    ParameterSet,
    autopilot_parameters,
    parameter_file,
    parameter_value,
)
from tumblecal.drivers.mavlink_vehicle import MavlinkVehicle, Vehicle
from tumblecal.drivers.source import DeviceError
from tumblecal.tui.output import write_output

SUFFIX = {"ardupilot": ".param", "px4": ".params"}


@dataclass(frozen=True)
class SetOnVehicle:
    """The parameters set on a vehicle, and its values before."""

    vehicle: Vehicle
    parameters: ParameterSet
    before: dict[str, float]
    backup: Path


def backup_path(vehicle: Vehicle, folder: Path, now: float | None = None) -> Path:
    """Where the vehicle's values go before any is set: named by its autopilot, its system id
    and the time, in `folder`."""
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(now))
    return folder / f"{vehicle.autopilot}-system{vehicle.system}-before-{stamp}" \
        f"{SUFFIX[vehicle.autopilot]}"  # fmt: skip


def set_on_vehicle(
    calibration: dict[str, Any],
    port: str,
    baud: int,
    instance: int | None,
    wait_s: float,
    backup: Path | None = None,
) -> SetOnVehicle:
    """Set `calibration`'s parameters on the autopilot on `port`, its sensor `instance`; the
    vehicle's values are read first, and written to `backup` (else a file named by
    `backup_path` in the current directory) before any is set. DeviceError where the vehicle
    lacks one (nothing is set then) or does not send one back at the value set."""
    link = MavlinkVehicle(port, baud)
    try:
        vehicle = link.heartbeat(wait_s)
        autopilot = AUTOPILOTS[vehicle.autopilot]
        parameters = autopilot_parameters(calibration, autopilot, instance)
        names = list(parameters.values())
        before = link.read(names)
        missing = [name for name in names if name not in before]
        if missing:
            raise DeviceError(
                f"{autopilot.name} (system {vehicle.system}) has no {', '.join(missing[:3])}"
                f"{', ...' if len(missing) > 3 else ''}: it has no sensor numbered "
                f"{parameters.instance}; give --instance in its numbering "
                f"({autopilot.instances[0]} to {autopilot.instances[-1]}); nothing was set"
            )
        backup = backup or backup_path(vehicle, Path.cwd())
        previous = ParameterSet(
            autopilot,
            parameters.instance,
            tuple(Parameter(name, before[name]) for name in names),
            parameters.sensors,
            (),
        )
        said = [
            f"{autopilot.name} system {vehicle.system}'s values before tumblecal set "
            f"{calibration['session']} revision {calibration['revision']}: load this file to "
            "put them back"
        ]
        write_output(backup, parameter_file(previous, said, vehicle.system))
        landed = link.set(parameters.values())
    finally:
        link.close()
    lost = [name for name in names if name not in landed]
    if lost:
        raise DeviceError(
            f"{len(lost)} of {len(names)} parameters did not come back from the vehicle at the "
            f"value set ({', '.join(lost[:3])}{', ...' if len(lost) > 3 else ''}): send again; "
            f"its values before are in {backup}"
        )
    return SetOnVehicle(vehicle, parameters, before, backup)


def print_set(done: SetOnVehicle, port: str) -> None:
    """What was set, beside what the vehicle held, in 80 columns."""
    autopilot = done.parameters.autopilot
    print(
        f"set {len(done.parameters.parameters)} parameters on {autopilot.name} (system "
        f"{done.vehicle.system}) on {port}: each came back as set; its values before are in "
        f"{done.backup}"
    )
    for parameter in done.parameters.parameters:
        was = parameter_value(done.before[parameter.name])
        print(f"  {parameter.name:<18}{was:>16} -> {parameter_value(parameter.value)}")
    for note in done.parameters.notes:
        print(f"  note: {note}")
