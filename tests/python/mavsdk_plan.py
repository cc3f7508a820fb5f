"""A QGroundControl .plan imported by MAVSDK-Python's MissionRaw, uploaded (mission, fence,
rally) to t3d, started, followed to the end (run by tests/tests/mavsdk_plan.rs).
argv: the UDP port MAVSDK listens on, t3d's port (unused), the speed factor, the plan file."""
import asyncio
import sys
import time

from mavsdk.asyncio import Mavsdk, Configuration, ComponentType
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

from common import fail, wait_for


async def main(port, speed, plan_path):
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        await mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await mavsdk.first_autopilot(timeout_s=10)
        if system is None:
            fail("no autopilot")
        telemetry, action, raw = TelemetryAsync(system), ActionAsync(system), MissionRawAsync(system)

        async def healthy():
            return await telemetry.health_all_ok()
        await wait_for(healthy, 30, "health_all_ok")
        data = await raw.import_qgroundcontrol_mission(plan_path)
        print(f"imported: {len(data.mission_items)} mission, {len(data.geofence_items)} fence, "
              f"{len(data.rally_items)} rally items", flush=True)
        await asyncio.wait_for(raw.upload_mission(data.mission_items), 20)
        await asyncio.wait_for(raw.upload_geofence(data.geofence_items), 20)
        await asyncio.wait_for(raw.upload_rally_points(data.rally_items), 20)
        back = await asyncio.wait_for(raw.download_mission(), 20)
        if len(back) != len(data.mission_items):
            fail(f"downloaded {len(back)} items of {len(data.mission_items)}")
        print("uploaded and read back", flush=True)
        await asyncio.wait_for(action.arm(), 10)
        await asyncio.wait_for(raw.start_mission(), 10)
        seen = set()
        deadline = time.monotonic() + 200 / speed + 20
        while not await raw.is_mission_finished():
            p = await raw.mission_progress()
            seen.add(p.current)
            if time.monotonic() > deadline:
                fail(f"mission not finished, progress {p.current}/{p.total}")
            await asyncio.sleep(0.05)
        p = await raw.mission_progress()
        print(f"finished: progress {p.current}/{p.total}; items current along the way: {sorted(seen)}",
              flush=True)

        async def disarmed():
            return not await telemetry.armed()
        await wait_for(disarmed, 60 / speed + 20, "auto-disarm after the mission's RTL")
        print("landed and disarmed", flush=True)
        print(f"reached up to item {p.total - 1}", flush=True)
    print("1 passed, 0 failed", flush=True)


asyncio.run(main(int(sys.argv[1]), float(sys.argv[3]), sys.argv[4]))
