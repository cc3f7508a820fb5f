"""MAVSDK-Python 4.1 against t3d (run by tests/tests/mavsdk.rs): connect, health_all_ok and
armable, param get/set of a float and an int, mission upload and download compared, take-off to
5 m (MIS_TAKEOFF_ALT), goto a location, hold, gimbal pitch to -20 deg moves the fuselage,
offboard velocity for 5 s, RTL, landing and auto-disarm. argv: the UDP port MAVSDK listens on
(t3d's configured peer), t3d's port (unused), the simulator's speed factor. Prints one line per
measured figure."""
import asyncio
import sys
import time

from mavsdk.asyncio import Mavsdk, Configuration, ComponentType, Autopilot
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.gimbal import GimbalAsync
from mavsdk.asyncio.plugins.mission import MissionAsync, MissionItem, MissionPlan
from mavsdk.asyncio.plugins.offboard import OffboardAsync, VelocityNedYaw
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync, LandedState, FlightMode
from mavsdk.plugins.gimbal import GimbalMode, SendMode, ControlMode

from common import distance, fail, offset, wait_for

def item(lat, lon, alt, speed):
    return MissionItem(
        latitude_deg=lat, longitude_deg=lon, relative_altitude_m=alt, speed_m_s=speed,
        is_fly_through=True, gimbal_pitch_deg=float("nan"), gimbal_yaw_deg=float("nan"),
        camera_action=MissionItem.CameraAction.NONE, loiter_time_s=float("nan"),
        camera_photo_interval_s=1.0, acceptance_radius_m=2.0, yaw_deg=float("nan"),
        camera_photo_distance_m=float("nan"), vehicle_action=MissionItem.VehicleAction.NONE)


async def main(port, speed):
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
        mission, offboard, gimbal = MissionAsync(system), OffboardAsync(system), GimbalAsync(system)

        async def healthy():
            return await telemetry.health_all_ok()
        await wait_for(healthy, 30, "health_all_ok")
        # health_all_ok does not include is_armable (MAVSDK: sensors, positions and home only);
        # the pre-arm checks may pass a moment later (the estimator settling), as on PX4.
        async def armable():
            return (await telemetry.health()).is_armable
        await wait_for(armable, 10 / speed + 5, "is_armable after health_all_ok")
        print("health_all_ok and armable", flush=True)

        await asyncio.wait_for(param.set_param_float("MPC_XY_P", 1.7), 10)
        v = await asyncio.wait_for(param.get_param_float("MPC_XY_P"), 10)
        if abs(v - 1.7) > 1e-5:
            fail(f"float param read back {v}")
        await asyncio.wait_for(param.set_param_int("T3_SERVO_MODE", 0), 10)
        i = await asyncio.wait_for(param.get_param_int("T3_SERVO_MODE"), 10)
        if i != 0:
            fail(f"int param read back {i}")
        print("params: float and int set and read back", flush=True)

        home = await telemetry.home()
        lat0, lon0 = home.latitude_deg, home.longitude_deg
        wps = [offset(lat0, lon0, 20, 0), offset(lat0, lon0, 20, 20), offset(lat0, lon0, 0, 20)]
        plan = MissionPlan([item(la, lo, 6.0, 4.0) for la, lo in wps])
        await asyncio.wait_for(mission.clear_mission(), 10)
        await asyncio.wait_for(mission.upload_mission(plan), 20)
        back = await asyncio.wait_for(mission.download_mission(), 20)
        if len(back.mission_items) != 3:
            fail(f"downloaded {len(back.mission_items)} items")
        for a, b in zip(plan.mission_items, back.mission_items):
            if (abs(a.latitude_deg - b.latitude_deg) > 1e-7 or abs(a.longitude_deg - b.longitude_deg) > 1e-7
                    or abs(a.relative_altitude_m - b.relative_altitude_m) > 1e-4
                    or abs(a.speed_m_s - b.speed_m_s) > 1e-4 or a.is_fly_through != b.is_fly_through
                    or abs(a.acceptance_radius_m - b.acceptance_radius_m) > 1e-4):
                fail(f"downloaded item differs: {vars(a)} vs {vars(b)}")
        print("mission: 3 items uploaded, downloaded and equal", flush=True)

        await asyncio.wait_for(action.set_takeoff_altitude(5.0), 10)
        await asyncio.wait_for(action.arm(), 10)

        async def armed():
            return await telemetry.armed()
        await wait_for(armed, 5, "armed")
        await asyncio.wait_for(action.takeoff(), 10)

        async def at_alt():
            return (await telemetry.position()).relative_altitude_m >= 4.7
        await wait_for(at_alt, 60 / speed + 10, "5 m")
        print("took off to", round((await telemetry.position()).relative_altitude_m, 2), "m", flush=True)

        # Goto: 15 m north, 10 m east, 5 m above home (AMSL altitude, as MAVSDK sends it).
        glat, glon = offset(lat0, lon0, 15, 10)
        galt = home.absolute_altitude_m + 5.0
        t0 = time.monotonic()
        await asyncio.wait_for(action.goto_location(glat, glon, galt, 0.0), 10)

        async def arrived():
            p = await telemetry.position()
            return distance(p.latitude_deg, p.longitude_deg, glat, glon) < 0.5 and abs(p.absolute_altitude_m - galt) < 0.5
        await wait_for(arrived, 60 / speed + 10, "goto arrival")
        print("goto: arrived within 0.5 m after %.1f s of vehicle time" % ((time.monotonic() - t0) * speed), flush=True)
        await asyncio.wait_for(action.hold(), 10)

        async def holding():
            return FlightMode(await telemetry.flight_mode()) == FlightMode.HOLD
        await wait_for(holding, 3, "Hold")
        # The vehicle was still closing the last 0.5 m of the goto when Hold was seen (how far
        # depends on when the script looked: the client runs in real time, the vehicle at
        # `speed`); it stops where braking ends, as PX4's Hold does. Let it settle 2 s, then
        # judge the hold itself over 3 s.
        p_hold = await telemetry.position()
        await asyncio.sleep(2.0 / speed)
        p0 = await telemetry.position()
        settle = distance(p_hold.latitude_deg, p_hold.longitude_deg, p0.latitude_deg, p0.longitude_deg)
        if settle > 1.0:
            fail(f"hold ran on {settle:.2f} m after it was entered")
        await asyncio.sleep(3.0 / speed)
        p1 = await telemetry.position()
        drift = distance(p0.latitude_deg, p0.longitude_deg, p1.latitude_deg, p1.longitude_deg)
        if drift > 0.3:
            fail(f"hold drifted {drift:.2f} m in 3 s")
        print("hold: settled %.3f m, then drift %.3f m over 3 s" % (settle, drift), flush=True)

        # Gimbal: the fuselage is the gimbal.
        async def gimbals():
            return (await gimbal.gimbal_list()).gimbals
        gl = await wait_for(gimbals, 15, "a gimbal in gimbal_list")
        gid = gl[0].gimbal_id
        await asyncio.wait_for(gimbal.take_control(gid, ControlMode.PRIMARY), 10)
        await asyncio.wait_for(gimbal.set_angles(gid, 0.0, -20.0, 0.0, GimbalMode.YAW_FOLLOW, SendMode.ONCE), 10)

        async def pitched():
            a = await telemetry.attitude_euler()
            return abs(a.pitch_deg + 20.0) < 2.0
        await wait_for(pitched, 10 / speed + 5, "fuselage pitch -20 deg")
        await asyncio.sleep(2.0 / speed)
        a = await telemetry.attitude_euler()
        g = await gimbal.get_attitude(gid)
        if abs(a.pitch_deg + 20.0) > 2.0 or abs(g.euler_angle_forward.pitch_deg + 20.0) > 2.0:
            fail(f"fuselage pitch {a.pitch_deg:.2f}, gimbal pitch {g.euler_angle_forward.pitch_deg:.2f}")
        print("gimbal: fuselage pitch %.2f deg (gimbal attitude %.2f deg) for -20 asked"
              % (a.pitch_deg, g.euler_angle_forward.pitch_deg), flush=True)
        await asyncio.wait_for(gimbal.set_angles(gid, 0.0, 0.0, 0.0, GimbalMode.YAW_FOLLOW, SendMode.ONCE), 10)
        await asyncio.wait_for(gimbal.release_control(gid), 10)

        # Offboard: 2 m/s north for 5 s of vehicle time.
        await offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
        await asyncio.wait_for(offboard.start(), 10)

        async def in_offboard():
            return FlightMode(await telemetry.flight_mode()) == FlightMode.OFFBOARD
        await wait_for(in_offboard, 3, "Offboard")
        await offboard.set_velocity_ned(VelocityNedYaw(2.0, 0.0, 0.0, 0.0))
        await asyncio.sleep(2.0 / speed)
        samples = []
        t_end = time.monotonic() + 3.0 / speed
        while time.monotonic() < t_end:
            samples.append((await telemetry.velocity_ned()).north_m_s)
            await asyncio.sleep(0.05)
        await asyncio.wait_for(offboard.stop(), 10)
        mean = sum(samples) / len(samples)
        if abs(mean - 2.0) > 0.3:
            fail(f"offboard velocity north {mean:.2f} m/s for 2 asked")
        print("offboard: velocity north %.2f m/s (2.0 asked) over the last 3 s of 5" % mean, flush=True)

        # Return to launch: climb to RTL_RETURN_ALT, fly home, land, disarm.
        await asyncio.wait_for(action.return_to_launch(), 10)

        async def returning():
            return FlightMode(await telemetry.flight_mode()) == FlightMode.RETURN_TO_LAUNCH
        await wait_for(returning, 3, "Return mode")

        async def disarmed():
            return not await telemetry.armed()
        await wait_for(disarmed, 120 / speed + 20, "auto-disarm after RTL")

        async def on_ground():
            return LandedState(await telemetry.landed_state()) == LandedState.ON_GROUND
        await wait_for(on_ground, 5, "ON_GROUND")
        p = await telemetry.position()
        d = distance(p.latitude_deg, p.longitude_deg, lat0, lon0)
        if d > 1.5:
            fail(f"RTL landed {d:.2f} m from home")
        print("rtl: landed %.2f m from home, landed and disarmed" % d, flush=True)
    print("1 passed, 0 failed", flush=True)


asyncio.run(main(int(sys.argv[1]), float(sys.argv[3])))
