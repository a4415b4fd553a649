"""`send --device mavlink`: a session's calibration set on an autopilot (ArduPilot, PX4) over
MAVLink, as its ground stations set parameters, each checked by the value the vehicle sends
back; the vehicle's previous values are saved first, in a file that puts them back. And
`profile --device mavlink`: the calibration parameters a vehicle holds, beside a session's."""

import argparse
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
    uncalibrated_parameters,
    vehicle_maps,
)
from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.simulate import device_counts
from tumblecal.drivers.mavlink_vehicle import MavlinkVehicle, Vehicle
from tumblecal.drivers.source import DeviceError, PortError
from tumblecal.tui.calibration_commands import refuse_flags, session_calibration
from tumblecal.tui.output import say, write_output
from tumblecal.tui.session_commands import open_session
from tumblecal.tui.validation_compare import print_validation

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
        before = read_all(link, vehicle, names, parameters.instance, "nothing was set")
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
        try:
            landed = link.set(parameters.values())
        except PortError as error:  # some may have landed: say where the old values are
            raise PortError(f"{error}; its values before are in {backup}") from None
    finally:
        link.close()
    lost = [name for name in names if name not in landed]
    if lost:
        raise DeviceError(
            f"{len(lost)} of {len(names)} parameters did not come back from the vehicle at the "
            f"value set ({first_of(lost)}): send again; its values before are in {backup}"
        )
    return SetOnVehicle(vehicle, parameters, before, backup)


def first_of(names: list[str]) -> str:
    """A message's list of parameters: the first three, and ... for more."""
    return ", ".join(names[:3]) + (", ..." if len(names) > 3 else "")


def read_all(
    link: MavlinkVehicle, vehicle: Vehicle, names: list[str], instance: int, after: str
) -> dict[str, float]:
    """The vehicle's values of `names`, or DeviceError naming those it lacks (then `after`)."""
    autopilot = AUTOPILOTS[vehicle.autopilot]
    held = link.read(names)
    missing = [name for name in names if name not in held]
    if missing:
        raise DeviceError(
            f"{autopilot.name} (system {vehicle.system}) has no {first_of(missing)}: it has no "
            f"sensor numbered {instance} (or its firmware predates these parameters); give "
            f"--instance in its numbering ({autopilot.instances[0]} to "
            f"{autopilot.instances[-1]}); {after}"
        )
    return held


def run_vehicle_profile(args: argparse.Namespace) -> int:
    """`profile --device mavlink`: the vehicle's calibration parameters for its sensor
    `--instance`, and beside them what `send` would set (`--compare SESSION`); `run_profile`
    gives `--baud` and `--wait` their defaults."""
    if args.write:
        raise CalibrationError(
            f"a vehicle takes a calibration by `tumblecal send {args.write} --device mavlink "
            f"--port {args.port}`, which saves its values first and checks each landed"
        )
    refuse_flags(args, ["library"], "--device motioncal")
    calibration = session = None
    if args.compare:
        session = open_session(args.compare, args)
        calibration = session_calibration(session, None)
    link = MavlinkVehicle(args.port, args.baud)
    try:
        vehicle = link.heartbeat(args.wait)
        autopilot = AUTOPILOTS[vehicle.autopilot]
        instance = autopilot.instances[0] if args.instance is None else args.instance
        if calibration is None:
            names = list(uncalibrated_parameters(autopilot, instance))
            wanted = None
        else:
            wanted = autopilot_parameters(calibration, autopilot, instance)
            names = list(wanted.values())
        held = read_all(link, vehicle, names, instance, "nothing to show")
    finally:
        link.close()
    print(f"{autopilot.name} (system {vehicle.system}) on {args.port} holds:")
    if calibration is None or wanted is None or session is None:
        for name in names:
            print(f"  {name:<18}{parameter_value(held[name]):>16}")
        return 0
    print(f"  {'':<18}{'the vehicle':>16}  {'the session':>16}")
    for name, value in wanted.values().items():
        print(f"  {name:<18}{parameter_value(held[name]):>16}  {parameter_value(value):>16}")
    print(f"  the session: {calibration['session']} revision {calibration['revision']}")
    counts = device_counts(calibration["device"])
    print_validation(
        session, calibration, vehicle_maps(held, autopilot, instance, counts), "vehicle"
    )
    for note in wanted.notes:
        say(f"  note: {note}")
    return 0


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
        say(f"  note: {note}")
