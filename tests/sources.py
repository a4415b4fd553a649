"""Simulated sources with a real sensor's troubles, shared by the driver and app tests."""

import os
import time

import numpy as np

from tumblecal.algorithms.ellipsoid import sphere_fit
from tumblecal.algorithms.simulate import BNO055_COUNTS
from tumblecal.drivers.simulator import SimulatedBNO055
from tumblecal.drivers.source import PortError


class PulledAfter(SimulatedBNO055):
    """The simulator until its cable is pulled: the read after `good_reads` fails."""

    def __init__(self, *args: object, good_reads: int = 3, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self.good_reads = good_reads
        self.reads = 0

    def read(self, timeout_s: float) -> np.ndarray:
        self.reads += 1
        if self.reads > self.good_reads:
            raise PortError("/dev/ttyUSB0 went away (input/output error): reconnect the sensor")
        return super().read(timeout_s)


class FaultsAfter(PulledAfter):
    """The simulator until a fault in the code reading it (no port error: a bug) ends a read,
    as a sleep of a negative time once did."""

    def read(self, timeout_s: float) -> np.ndarray:
        try:
            return super().read(timeout_s)
        except PortError:
            raise ValueError("sleep length must be non-negative") from None


class RatesOnly(SimulatedBNO055):
    """The simulated turns without their turn column, as a real gyroscope gives them."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self.columns = self.columns[:4]

    def read(self, timeout_s: float) -> np.ndarray:
        return super().read(timeout_s)[:, :4]


class Silent(SimulatedBNO055):
    """A port that is open but sends nothing the driver can read (the wrong baud, say)."""

    def read(self, timeout_s: float) -> np.ndarray:
        time.sleep(timeout_s)  # as a port does: the whole timeout, then nothing
        return np.empty((0, len(self.columns)))


class SignalledMidRead(SimulatedBNO055):
    """The simulator, but the process gets `number` (SIGTERM, say) while block `on_read` is
    being read: the moment a user's Ctrl-C is most likely to land."""

    def __init__(self, *args: object, number: int, on_read: int = 3, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self.number, self.on_read = number, on_read
        self.reads = 0

    def read(self, timeout_s: float) -> np.ndarray:
        self.reads += 1
        if self.reads == self.on_read:
            os.kill(os.getpid(), self.number)
        return super().read(timeout_s)


class FieldChangesAfter(SimulatedBNO055):
    """The simulator, until something changes beside it: from row `after` on, the magnetometer
    reads a field `factor` times as strong (iron moved: its raw counts scaled about the sensor's
    hard-iron centre), its offset moved by `shift` counts (a motor switched on), or both."""

    def __init__(
        self,
        *args: object,
        after: int,
        factor: float = 1.0,
        shift: tuple[float, float, float] = (0.0, 0.0, 0.0),
        **kwargs: object,
    ) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self.after, self.factor, self.shift = after, factor, np.asarray(shift)
        self.served = 0
        self.mag = [self.columns.index(name) for name in ("mx", "my", "mz")]
        fit = sphere_fit(self._data[:, self.mag])
        self.centre = -np.linalg.solve(fit.A, fit.b)

    def read(self, timeout_s: float) -> np.ndarray:
        rows = super().read(timeout_s).copy()
        changed = np.arange(self.served, self.served + len(rows)) >= self.after
        mag = rows[np.ix_(changed, self.mag)]
        changed_mag = self.centre + self.factor * (mag - self.centre) + self.shift
        rows[np.ix_(changed, self.mag)] = changed_mag
        self.served += len(rows)
        return rows


IN_UNITS = {"accel": 9.80665, "mag": 1.0, "gyro": 1.0}  # counts per g, uT, dps: m/s^2, uT, dps


class InUnits(SimulatedBNO055):
    """The simulator as a sketch that prints its values in m/s^2, uT and dps, with the counts
    per unit it was given (`--units accel=9.80665 --units mag=1 --units gyro=1`)."""

    def read(self, timeout_s: float) -> np.ndarray:
        rows = super().read(timeout_s)
        for sensor, axes in (("accel", "ax"), ("mag", "mx"), ("gyro", "gx")):
            if axes in self.columns:
                first = self.columns.index(axes)
                rows[:, first : first + 3] *= IN_UNITS[sensor] / BNO055_COUNTS[sensor]
        return rows

    def device(self) -> dict:
        return {**super().device(), "counts_per_unit": dict(IN_UNITS)}


def adafruit_loop(
    accel, mag, gyro, with_end: bool = True, temperature: int = 27, status=(0, 3, 0, 1)
) -> str:
    """One loop of the Adafruit_BNO055 read_all_data sketch, as it prints it (Serial.print of a
    double: two decimals), with the chip's temperature and calibration status (sys, gyro,
    accel, mag)."""

    def event(label: str, values) -> str:
        x, y, z = (f"{v:.2f}" if isinstance(v, float) else v for v in values)
        return f"{label}:\tx= {x} |\ty= {y} |\tz= {z}\r\n"

    return (
        event("Orient", (359.94, -1.94, 0.12))
        + event("Gyro", gyro)
        + event("Linear", (0.02, 0.0, 0.12))
        + event("Mag", mag)
        + event("Accl", accel)
        + event("Gravity", accel)
        + f"\r\ntemperature: {temperature}\r\n\r\nCalibration: Sys={status[0]} Gyro={status[1]} "
        f"Accel={status[2]} Mag={status[3]}\r\n" + ("--\r\n" if with_end else "")
    )


def circuitpython_loop(accel, mag, gyro, temperature: int = 27) -> str:
    """One loop of the adafruit_bno055 CircuitPython library's simpletest, as it prints it (a
    tuple's repr; None where a reading failed)."""

    def printed(values) -> str:
        return repr(tuple(None if v is None else float(v) for v in values))

    return (
        f"Temperature: {temperature} degrees C\n"
        f"Accelerometer (m/s^2): {printed(accel)}\n"
        f"Magnetometer (microteslas): {printed(mag)}\n"
        f"Gyroscope (rad/sec): {printed(gyro)}\n"
        "Euler angle: (359.9375, -1.9375, 0.125)\n"
        "Quaternion: (0.99, 0.0, 0.01, -0.02)\n"
        "Linear acceleration (m/s^2): (0.02, 0.0, 0.12)\n"
        f"Gravity (m/s^2): {printed(accel)}\n"
        "\n"
    )
