"""MAVSDK-Python 4.1 against t3d (run by tests/tests/mavsdk.rs): connect, health_all_ok,
take-off altitude through MIS_TAKEOFF_ALT, param get/set of a float and an int, arm, take off,
land, auto-disarm. argv: the UDP port MAVSDK listens on (t3d's configured peer); a second
argument (t3d's own port) is not needed here."""
import asyncio
import sys
import time

from mavsdk.asyncio import Mavsdk, Configuration, ComponentType, Autopilot
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync, LandedState


def fail(msg):
    print("FAIL:", msg, flush=True)
    sys.exit(1)


async def wait_for(pred, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if await pred():
            return
        await asyncio.sleep(0.2)
    fail("timed out waiting for " + what)


async def main(port):
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        await mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await mavsdk.first_autopilot(timeout_s=10)
        if system is None:
            fail("no autopilot")
        if Autopilot(await system.autopilot_type()) != Autopilot.PX4:
            fail("not seen as PX4")
        print("connected: PX4 autopilot", flush=True)
        telemetry, action, param = TelemetryAsync(system), ActionAsync(system), ParamAsync(system)

        async def healthy():
            return await telemetry.health_all_ok()
        await wait_for(healthy, 30, "health_all_ok")
        print("health_all_ok", flush=True)

        await asyncio.wait_for(param.set_param_float("MPC_XY_P", 1.7), 10)
        v = await asyncio.wait_for(param.get_param_float("MPC_XY_P"), 10)
        if abs(v - 1.7) > 1e-5:
            fail(f"float param read back {v}")
        await asyncio.wait_for(param.set_param_int("T3_SERVO_MODE", 0), 10)
        i = await asyncio.wait_for(param.get_param_int("T3_SERVO_MODE"), 10)
        if i != 0:
            fail(f"int param read back {i}")
        print("params: float and int set and read back", flush=True)

        await asyncio.wait_for(action.set_takeoff_altitude(4.0), 10)
        await asyncio.wait_for(action.arm(), 10)

        async def armed():
            return await telemetry.armed()
        await wait_for(armed, 5, "armed")
        print("armed", flush=True)
        await asyncio.wait_for(action.takeoff(), 10)

        async def at_alt():
            return (await telemetry.position()).relative_altitude_m >= 3.6
        await wait_for(at_alt, 30, "4 m")
        print("took off to", round((await telemetry.position()).relative_altitude_m, 2), "m", flush=True)

        await asyncio.wait_for(action.land(), 10)

        async def on_ground():
            return LandedState(await telemetry.landed_state()) == LandedState.ON_GROUND

        async def disarmed():
            return not await telemetry.armed()
        await wait_for(disarmed, 40, "auto-disarm")
        await wait_for(on_ground, 5, "ON_GROUND")
        print("landed and disarmed", flush=True)
    print("1 passed, 0 failed", flush=True)


asyncio.run(main(int(sys.argv[1])))
