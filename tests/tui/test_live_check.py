"""The app applies the session's calibration to a second tumble as it is recorded."""

import asyncio

import numpy as np

from tests.tui.test_app import fit, record, simulator
from tumblecal.algorithms.session.directory import Session
from tumblecal.drivers.simulator import SimulatedBNO055
from tumblecal.tui.app import TumblecalApp


def test_a_second_tumble_is_checked_live_against_the_first_ones_fit(tmp_path) -> None:
    async def drive() -> float:
        app = TumblecalApp(simulator, tmp_path)
        async with app.run_test(size=(80, 24)) as pilot:
            await record(pilot, "tumble", 3000)
            assert not app.screen.query_one("#check").display  # no calibration yet
            await fit(pilot)
            await pilot.press("escape")
            await record(pilot, "tumble-validation", 3000)
            check = app.screen.query_one("#check")
            assert check.display
            text = str(check.render())
            assert text.startswith("calibration 0001 applied: |a| ")
            return app.screen.check.rms_pct("mag")

    shown = asyncio.run(drive())
    (folder,) = tmp_path.iterdir()
    session = Session.open(folder)
    mag = session.read_calibration()["sensors"]["mag"]
    table = session.read_raw("tumble-validation")
    norms = np.linalg.norm(table.get("mx", "my", "mz") @ np.array(mag["A"]).T + mag["b"], axis=1)
    # every recorded row, once each: the file's figure to rounding
    expected = 100 * np.sqrt(np.mean((norms / mag["reference_magnitude"] - 1) ** 2))
    assert np.isclose(shown, expected, rtol=1e-9)
    assert 0.5 < shown < 2.0  # the simulator's 1% noise under a good fit


async def fit_then_record(pilot, fitted: tuple[str, int], then: tuple[str, int]) -> None:
    """Record a step of so many samples and fit it, then record another: the second capture
    is where the first one's calibration would be checked live."""
    await record(pilot, *fitted)
    await fit(pilot)
    await pilot.press("escape")
    await record(pilot, *then)


def test_a_calibration_of_another_sensor_is_not_applied(tmp_path) -> None:
    def source(
        step: str, _stop: object = None
    ) -> SimulatedBNO055:  # the validation tumble from another board
        return SimulatedBNO055(seed=4 if step == "tumble-validation" else 3, step=step, speed=60)

    async def drive() -> None:
        app = TumblecalApp(source, tmp_path)
        async with app.run_test(size=(80, 24)) as pilot:
            await fit_then_record(pilot, ("tumble", 3000), ("tumble-validation", 1000))
            assert app.screen.check is None
            shown = str(app.screen.query_one("#check").render())
            assert shown == "calibration 0001 is of another sensor than this source: not applied"

    asyncio.run(drive())


def test_a_calibration_of_none_of_the_steps_sensors_shows_no_check(tmp_path) -> None:
    """An accelerometer's six-position fit says nothing of a magnetometer's min/max turns."""

    async def drive() -> None:
        app = TumblecalApp(simulator, tmp_path)
        async with app.run_test(size=(80, 24)) as pilot:
            await fit_then_record(pilot, ("six-position", 2500), ("minmax", 1000))
            assert app.screen.check is None
            assert not app.screen.query_one("#check").display
            await pilot.press("escape")
            await record(pilot, "tumble", 1000)  # its accelerometer is checked
            assert set(app.screen.check.maps) == {"accel"}
            assert app.screen.query_one("#check").display

    asyncio.run(drive())
