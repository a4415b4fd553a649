"""What each lab step asks the user to do, and which sensors its screen shows live."""

from dataclasses import dataclass

from tumblecal.algorithms.tumble_rows import SETTLED_HOLDS


@dataclass(frozen=True)
class StepGuide:
    step: str
    title: str
    how: str
    sensors: tuple[str, ...]  # shown live: coverage maps for accel and mag, rates for gyro, a
    # scatter plot for the 2D points


GUIDES = {
    guide.step: guide
    for guide in (
        StepGuide(
            "ellipse2d",
            "2D ellipse (simulated)",
            "Simulated points on an ellipse: space records them, f fits the lab's least "
            "squares and maps the ellipse onto the unit circle.",
            ("xy",),
        ),
        StepGuide(
            "six-position",
            "Six-position accelerometer",
            "Hold the sensor still on each of its six faces for 3 s, turning it between holds.",
            ("accel",),
        ),
        StepGuide(
            "minmax",
            "Magnetometer min/max",
            "Turn the sensor slowly through every direction, away from steel and magnets.",
            ("mag",),
        ),
        StepGuide(
            "gyro-bias",
            "Gyroscope bias",
            "Leave the sensor still on the bench for at least 10 s.",
            ("gyro",),
        ),
        StepGuide(
            "gyro-drift",
            "Gyroscope drift",
            "Leave the sensor still for a long rest (30 min or more) to see the bias drift.",
            ("gyro",),
        ),
        StepGuide(
            "gyro-scale",
            "Gyroscope scale",
            "From rest, turn the sensor by exactly 180 deg about one axis, then rest; do the "
            "same about the next axis (a rest parts the turns; t marks one as well).",
            ("gyro",),
        ),
        StepGuide(
            "tumble",
            "Tumble (ellipsoid fit)",
            f"Turn the sensor through every direction, pausing in {SETTLED_HOLDS} places or more, "
            "until the coverage maps are full.",
            ("accel", "mag"),
        ),
        StepGuide(
            "tumble-validation",
            "Tumble for validation",
            "A second, separate tumble: the fit is checked on it, not on its own samples.",
            ("accel", "mag"),
        ),
    )
}
