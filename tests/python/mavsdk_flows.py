"""MAVSDK-Python 4.1's standard flows against t3d, one per run (tests/tests/mavsdk_flows.rs):
each does what the MAVSDK example of that name does and checks that the vehicle did what the
example says. argv: FLOW, the UDP port MAVSDK listens on (t3d's configured peer), the
simulator's speed factor. Prints one line per measured figure.

Flows:
  goto           examples/goto.py: arm, take off, goto_location a moment later (the vehicle still
                 on the ground; MAVSDK switches to Hold first), arrive.
  preflight      arm and do nothing: PX4 disarms after COM_DISARM_PRFLT (10 s), and says so.
  battery        Telemetry.battery while flying: remaining percent and charge drawn.
  landed_state   Telemetry.landed_state through a flight: on ground, taking off, in air,
                 landing, on ground.
  geofence       examples/geofence.py: an inclusion polygon around home uploaded, downloaded,
                and the vehicle armable inside it. (MAVSDK 4.1 refuses a circle of radius 0
                itself, before sending anything; t3d takes one as PX4 does: t3-mission's test.)
  gimbal_info    Gimbal.gimbal_list: the fuselage, with its vendor and model names.
  offboard_attitude  examples/offboard_attitude.py: from the ground, roll 30 deg at 60 % thrust,
                 -30 deg, level, each 2 s, stop: flying, in Hold. Then level at 45 % (under
                 hover) until it comes down hard: landed and armed, never a failure.
  offboard_start MAVSDK's documented offboard sequence (arm, set a setpoint, start) 50 times:
                 start() succeeds every time.
  offboard_velocity_ned   examples/offboard_velocity_ned.py: up 2 m/s, then 2 m/s North, South,
                 West and East with heading turns, a turn to face South, down 1 m/s facing North.
  offboard_velocity_body  examples/offboard_velocity_body.py: climb turning clockwise 60 deg/s,
                 turn back, a 5 m/s circle at 30 deg/s forward, then one sideways.
  offboard_position_ned   examples/offboard_position_ned.py: up 5 m, 5 m North turning to face
                 East, 10 m East, back down to the local origin's height turning to face South.
  offboard_trajectory     examples/offboard_from_csv.py's loop: position, velocity and
                 acceleration setpoints of a timed trajectory (a 4 m circle at 2 m/s), at 10 Hz.
  manual_position         examples/manual_control.py: sticks in Position mode (forward, right,
                 yaw, climb, centred), flying where the sticks say, holding when centred.
  do_orbit       examples/do_orbit.py: take off, orbit the example's own point (about 54 m from
                 home) at 10 m radius, 2 m/s, facing the centre, 10 m up, for 60 s; then return.
                 On the circle, the radius, speed, heading and height are held and the fuselage
                 stays level.
  failure_injection  examples/failure_injection.py: SYS_FAILURE_EN 1, arm, take off, goto 20 m up
                 over home, inject a GPS failure; the vehicle says so, raises its GNSS-loss
                 failsafe and comes down safely, never a termination. Before that: refused while
                 SYS_FAILURE_EN is 0, and a magnetometer failure (the simulator has none to
                 inject) UNSUPPORTED.
  gimbal_roi     examples/gimbal.py's set_roi_location: 10 m up, a point on the ground 20 m East:
                 the vehicle faces it and the fuselage (the gimbal) looks 26.6 deg down at it.
  shell          examples/shell.py's commands through MAVSDK's Shell (SERIAL_CONTROL): help, ver,
                 status, param show/set (the set seen through the parameter protocol), log list,
                 failsafe status, sensors; a command outside the console is not found, a long
                 line is taken in 70-byte chunks.
  calibration    examples/calibration.py: gyro and level-horizon calibration with progress, their
                 parameters written (small: the simulated IMUs' turn-on biases), the
                 accelerometer's six-side step failing as PX4's does when nobody turns the
                 vehicle; refused armed; the vehicle then arms and flies.
  follow_me      examples/follow_me_example.py: its configuration (8 m up, 2 m behind), take off,
                 start, its three fake positions; then a target walking East at 1.5 m/s: kept 2 m
                 behind it, 8 m up, facing it, the fuselage looking down at it; fixes stop: the
                 target lost, the vehicle holds; stop() is Hold.
  ftp            MAVSDK's Ftp: list, download (burst and read by read), CRC compare, upload,
                 mkdir, rename, remove into /files; a flight's log fetched from /log and read by
                 pyulog, then removed; refusals outside the served tree and while armed.
Every offboard and stick flow also checks that no failsafe fired (no "failure" or "locked"
STATUSTEXT) and that the vehicle ends armed in the mode the example left it in.
"""
import asyncio
import math
import sys
import time

from mavsdk.asyncio import Mavsdk, Configuration, ComponentType
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.plugins.action import OrbitYawBehavior
from mavsdk.asyncio.plugins.geofence import GeofenceAsync
from mavsdk.asyncio.plugins.gimbal import GimbalAsync
from mavsdk.plugins.geofence import FenceType, GeofenceData, Point, Polygon
from mavsdk.asyncio.plugins.offboard import (Attitude, OffboardAsync, OffboardError, PositionNedYaw,
    VelocityBodyYawspeed, VelocityNedYaw, AccelerationNed)
from mavsdk.asyncio.plugins.manual_control import ManualControlAsync
from mavsdk.asyncio.plugins.failure import FailureAsync
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.shell import ShellAsync
from mavsdk.asyncio.plugins.calibration import CalibrationAsync
from mavsdk.plugins.calibration import CalibrationError
from mavsdk.plugins.shell import Device as ShellDevice
from mavsdk.plugins.failure import FailureError, FailureType, FailureUnit
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync, LandedState

from common import distance, fail, offset, wait_for


async def connect(mavsdk, port):
    await mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
    system = await mavsdk.first_autopilot(timeout_s=10)
    if system is None:
        fail("no autopilot")
    telemetry, action = TelemetryAsync(system), ActionAsync(system)
    global offboard, gimbal, geofence, manual, failure, param
    offboard, gimbal = OffboardAsync(system), GimbalAsync(system)
    manual = ManualControlAsync(system)
    failure, param = FailureAsync(system), ParamAsync(system)
    global shell, calibration, action_system
    action_system = system
    shell = ShellAsync(system)
    calibration = CalibrationAsync(system)
    geofence = GeofenceAsync(system)

    async def armable():
        return await telemetry.health_all_ok() and (await telemetry.health()).is_armable
    await wait_for(armable, 40, "health_all_ok and armable")
    return telemetry, action


async def status_texts(telemetry, into):
    async for t in telemetry.subscribe_status_text():
        into.append(t.text)


async def goto(telemetry, action, speed):
    home = await telemetry.home()
    await asyncio.wait_for(action.arm(), 10)
    await asyncio.wait_for(action.takeoff(), 10)
    # The example sleeps a second; at this speed half a second of vehicle time: still spooling
    # up on the ground.
    await asyncio.sleep(0.5 / speed)
    if LandedState(await telemetry.landed_state()) != LandedState.ON_GROUND:
        fail("the goto was meant to be sent on the ground")
    glat, glon = offset(home.latitude_deg, home.longitude_deg, 20.0, 10.0)
    galt = home.absolute_altitude_m + 8.0
    t0 = time.monotonic()
    await asyncio.wait_for(action.goto_location(glat, glon, galt, 0.0), 10)
    print("goto_location on the ground: accepted", flush=True)
    climb_drift = 0.0

    async def arrived():
        nonlocal climb_drift
        p = await telemetry.position()
        d = distance(p.latitude_deg, p.longitude_deg, glat, glon)
        off_home = distance(p.latitude_deg, p.longitude_deg, home.latitude_deg, home.longitude_deg)
        if p.relative_altitude_m < 2.0:
            climb_drift = max(climb_drift, off_home)
        return d < 1.0 and abs(p.absolute_altitude_m - galt) < 0.5 and (d, p)
    d, p = await wait_for(arrived, 90 / speed + 15, "arrival at the goto location")
    print("goto: arrived within %.2f m, %.2f m of the altitude, after %.1f s of vehicle time"
          % (d, abs(p.absolute_altitude_m - galt), (time.monotonic() - t0) * speed), flush=True)
    if climb_drift > 1.0:
        fail(f"moved {climb_drift:.2f} m sideways below 2 m")
    print(f"goto: {climb_drift:.2f} m sideways below 2 m (climbs first)", flush=True)


async def preflight(telemetry, action, speed):
    texts = []
    listener = asyncio.ensure_future(status_texts(telemetry, texts))
    await asyncio.wait_for(action.arm(), 10)

    async def armed():
        return await telemetry.armed()
    await wait_for(armed, 5, "armed")
    t0 = time.monotonic()

    async def disarmed():
        return not await telemetry.armed()
    await wait_for(disarmed, 30 / speed + 10, "the pre-flight auto-disarm")
    took = (time.monotonic() - t0) * speed
    listener.cancel()
    # Measured on the client's clock: the vehicle's is exact (the commander's unit test).
    if not 7.0 < took < 16.0:
        fail(f"disarmed after {took:.1f} s of vehicle time, COM_DISARM_PRFLT is 10 s")
    said = [t for t in texts if "COM_DISARM_PRFLT" in t]
    if not said:
        fail(f"no STATUSTEXT about the auto-disarm in {texts}")
    print(f"preflight: disarmed after about {took:.1f} s armed on the ground: {said[0]!r}", flush=True)


async def fly_up(telemetry, action, speed, height):
    await asyncio.wait_for(action.set_takeoff_altitude(height), 10)
    await asyncio.wait_for(action.arm(), 10)
    await asyncio.wait_for(action.takeoff(), 10)

    async def up():
        return (await telemetry.position()).relative_altitude_m > height - 0.3
    await wait_for(up, 60 / speed + 10, f"{height} m")


async def battery(telemetry, action, speed):
    b0 = await telemetry.battery()
    if not (0.0 < b0.remaining_percent <= 100.0):
        fail(f"remaining {b0.remaining_percent} % on the ground")
    await fly_up(telemetry, action, speed, 5.0)
    await asyncio.sleep(10.0 / speed)
    b1 = await telemetry.battery()
    print("battery: %.1f %% at %.2f V on the ground, %.1f %% at %.2f V and %.2f A after the climb, "
          "%.1f mAh drawn" % (b0.remaining_percent, b0.voltage_v, b1.remaining_percent, b1.voltage_v,
                             b1.current_battery_a, b1.capacity_consumed_ah * 1000.0), flush=True)
    if not (0.0 < b1.remaining_percent <= b0.remaining_percent):
        fail("remaining charge does not fall in flight")
    if not b1.capacity_consumed_ah > 0.0:
        fail(f"no charge drawn: {b1.capacity_consumed_ah} Ah")
    await asyncio.wait_for(action.land(), 10)


async def landed_state(telemetry, action, speed):
    seen = []

    async def watch():
        async for s in telemetry.subscribe_landed_state():
            s = LandedState(s)
            if not seen or seen[-1] != s:
                seen.append(s)
    # EXTENDED_SYS_STATE comes at 1 Hz by default (wall clock); the simulator runs faster than
    # real time, so ask for 10 Hz (as a client that wants to see each phase would).
    await asyncio.wait_for(telemetry.set_rate_landed_state(10.0), 10)
    watcher = asyncio.ensure_future(watch())
    await asyncio.sleep(1.0)
    await fly_up(telemetry, action, speed, 6.0)
    await asyncio.sleep(3.0 / speed)
    await asyncio.wait_for(action.land(), 10)

    async def disarmed():
        return not await telemetry.armed()
    await wait_for(disarmed, 60 / speed + 10, "landed and disarmed")
    await asyncio.sleep(1.0)
    watcher.cancel()
    names = [s.name for s in seen]
    print("landed_state: " + " -> ".join(names), flush=True)
    want = [LandedState.ON_GROUND, LandedState.TAKING_OFF, LandedState.IN_AIR,
            LandedState.LANDING, LandedState.ON_GROUND]
    if seen != want:
        fail(f"landed states {names}")


async def offboard_start(telemetry, action, speed):
    runs, failed = 50, []
    for i in range(runs):
        await asyncio.wait_for(action.arm(), 10)
        await offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
        try:
            await asyncio.wait_for(offboard.start(), 10)
        except OffboardError as e:
            failed.append((i, str(e)))
        else:
            await asyncio.wait_for(offboard.stop(), 10)
        await asyncio.wait_for(action.disarm(), 10)
    print(f"offboard_start: start() succeeded {runs - len(failed)} of {runs} times", flush=True)
    if failed:
        fail(f"start() failed: {failed}")


async def gimbal_info(telemetry, action, speed):
    async def listed():
        async for gl in gimbal.subscribe_gimbal_list():
            return gl.gimbals
    gimbals = await asyncio.wait_for(listed(), 10)
    if len(gimbals) != 1:
        fail(f"{len(gimbals)} gimbals listed")
    g = gimbals[0]
    print(f"gimbal_info: {g.vendor_name!r} {g.model_name!r}, device {g.gimbal_device_id} "
          f"of manager component {g.gimbal_manager_component_id}", flush=True)
    if (g.vendor_name, g.model_name) != ("T3", "fuselage joint"):
        fail(f"names {g.vendor_name!r} {g.model_name!r}")


async def geofence_flow(telemetry, action, speed):
    home = await telemetry.home()
    lat, lon = home.latitude_deg, home.longitude_deg
    if math.isnan(lat):
        fail("no home")
    d = 0.0001
    square = [Point(lat - d, lon - d), Point(lat + d, lon - d), Point(lat + d, lon + d), Point(lat - d, lon + d)]
    data = GeofenceData(polygons=[Polygon(square, FenceType.INCLUSION)], circles=[])
    await asyncio.wait_for(geofence.upload_geofence(data), 20)
    back = await asyncio.wait_for(geofence.download_geofence(), 20)
    print(f"geofence: uploaded a 4-point inclusion polygon; downloaded "
          f"{len(back.polygons)} polygon(s) of {[len(p.points) for p in back.polygons]} points and "
          f"{len(back.circles)} circle(s)", flush=True)
    if len(back.polygons) != 1 or len(back.polygons[0].points) != 4:
        fail("the polygon did not come back")
    # Armable inside it: the zero circle excludes nothing.
    await asyncio.wait_for(action.arm(), 10)
    await asyncio.wait_for(action.disarm(), 10)
    print("geofence: armed and disarmed inside it", flush=True)


async def offboard_attitude(telemetry, action, speed):
    texts = []
    listener = asyncio.ensure_future(status_texts(telemetry, texts))
    await asyncio.wait_for(action.arm(), 10)
    await offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.0))
    await asyncio.wait_for(offboard.start(), 10)
    lowest, highest = 1e9, -1e9
    for roll in (30.0, -30.0, 0.0):
        await offboard.set_attitude(Attitude(roll, 0.0, 0.0, 0.6))
        end = time.monotonic() + 2.0 / speed  # the example's 2 s, of vehicle time
        while time.monotonic() < end:
            h = (await telemetry.position()).relative_altitude_m
            lowest, highest = min(lowest, h), max(highest, h)
            await asyncio.sleep(0.02)
    await asyncio.wait_for(offboard.stop(), 10)
    await asyncio.sleep(1.0 / speed)
    h = (await telemetry.position()).relative_altitude_m
    print(f"offboard_attitude: the example's 6 s flown, {highest:.2f} m at most, {h:.2f} m at "
          f"the stop", flush=True)
    if not (await telemetry.armed()) or h < 1.0:
        fail(f"not flying after the example: armed {await telemetry.armed()}, {h:.2f} m")
    # Under hover thrust, level, until it comes down: a hard touchdown ends landed.
    await offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.45))
    await asyncio.wait_for(offboard.start(), 10)
    fastest = 0.0

    async def down():
        nonlocal fastest
        v = await telemetry.velocity_ned()
        fastest = max(fastest, v.down_m_s)
        return LandedState(await telemetry.landed_state()) == LandedState.ON_GROUND
    await wait_for(down, 40 / speed + 10, "the touchdown")
    await asyncio.sleep(2.0 / speed)
    armed = await telemetry.armed()
    listener.cancel()
    bad = [t for t in texts if "failure" in t.lower() or "disarm" in t.lower()]
    print(f"offboard_attitude: came down at {fastest:.1f} m/s, landed, armed {armed}; "
          f"texts {texts}", flush=True)
    if bad or not armed:
        fail(f"a touchdown ended in {bad}, armed {armed}")
    await asyncio.wait_for(offboard.stop(), 10)
    await asyncio.wait_for(action.disarm(), 10)


class Track:
    """What a flow watches while it flies: headings (unwrapped), positions and velocities (NED),
    the vehicle's STATUSTEXTs. Sampled every 20 ms of wall time."""

    def __init__(self, telemetry, speed):
        self.telemetry, self.speed, self.texts = telemetry, speed, []
        self.listener = asyncio.ensure_future(status_texts(telemetry, self.texts))
        self.unwrapped = None

    async def sample(self):
        pv = await self.telemetry.position_velocity_ned()
        h = (await self.telemetry.heading()).heading_deg
        if not math.isfinite(h):
            # No heading received yet (MAVSDK's NaN): wait for one.
            await wait_for(lambda: self._finite_heading(), 10, "a heading")
            h = (await self.telemetry.heading()).heading_deg
        if self.unwrapped is None:
            self.unwrapped = h
        else:
            self.unwrapped += (h - self.unwrapped + 180.0) % 360.0 - 180.0
        return pv.position, pv.velocity, h

    async def _finite_heading(self):
        return math.isfinite((await self.telemetry.heading()).heading_deg)

    async def hold_for(self, seconds):
        """Samples for `seconds` of vehicle time (wall time over the speed factor); returns the
        samples as (position, velocity, heading, unwrapped heading)."""
        out = []
        end = time.monotonic() + seconds / self.speed
        while time.monotonic() < end:
            p, v, h = await self.sample()
            out.append((p, v, h, self.unwrapped))
            await asyncio.sleep(0.02)
        return out

    def alarms(self):
        return [t for t in self.texts if any(w in t.lower() for w in ("failure", "locked", "disarm", "terminat"))]

    async def finish(self, flow, mode):
        self.listener.cancel()
        armed = await self.telemetry.armed()
        fm = await self.telemetry.flight_mode()
        print(f"{flow}: armed {armed}, {fm.name}; texts {self.texts}", flush=True)
        if self.alarms() or not armed or fm.name != mode:
            fail(f"{flow}: alarms {self.alarms()}, armed {armed}, mode {fm.name}")


def angle_off(a, b):
    return abs((a - b + 180.0) % 360.0 - 180.0)


def check_heading(flow, what, samples, want, tol=15.0):
    h = samples[-1][2]
    print(f"{flow}: {what}: heading {h:.0f} deg (want {want:.0f})", flush=True)
    if not angle_off(h, want) <= tol:
        fail(f"{flow}: {what}: heading {h:.1f}, want {want}")


def mean_velocity(samples, last=1.0):
    """The mean NED velocity over the last `last` fraction of the samples."""
    tail = samples[int(len(samples) * (1.0 - last)):] or samples[-1:]
    n = len(tail)
    return (sum(s[1].north_m_s for s in tail) / n, sum(s[1].east_m_s for s in tail) / n,
            sum(s[1].down_m_s for s in tail) / n)


async def begin_offboard(telemetry, action, speed, set_first):
    """Arms, sends the first setpoint (`set_first`, a coroutine) and starts Offboard, as every
    MAVSDK offboard example begins; returns the flow's Track."""
    tr = Track(telemetry, speed)
    await asyncio.wait_for(action.arm(), 10)
    await set_first
    await asyncio.wait_for(offboard.start(), 10)
    return tr


async def offboard_velocity_ned(telemetry, action, speed):
    f = "offboard_velocity_ned"
    tr = await begin_offboard(telemetry, action, speed,
                              offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0)))
    await offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, -2.0, 0.0))
    s = await tr.hold_for(4.0)
    h = -s[-1][0].down_m
    print(f"{f}: up 2 m/s for 4 s: {h:.1f} m up", flush=True)
    if h < 4.5:
        fail(f"{f}: only {h:.1f} m up")
    legs = [("North 2 m/s, facing East", (2.0, 0.0), 90.0),
            ("South 2 m/s, facing West", (-2.0, 0.0), 270.0),
            ("West 2 m/s, facing East", (0.0, -2.0), 90.0),
            ("East 2 m/s", (0.0, 2.0), 90.0)]
    for what, (vn, ve), yaw in legs:
        await offboard.set_velocity_ned(VelocityNedYaw(vn, ve, 0.0, yaw))
        s = await tr.hold_for(4.0)
        n, e, d = mean_velocity(s, 0.25)
        print(f"{f}: {what}: {n:.2f} N {e:.2f} E {d:.2f} D m/s over the last second", flush=True)
        if not (math.hypot(n - vn, e - ve) <= 0.4 and abs(d) <= 0.4):
            fail(f"{f}: {what}: velocity {n:.2f} {e:.2f} {d:.2f}")
        check_heading(f, what, s, yaw)
    await offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 180.0))
    s = await tr.hold_for(2.0)
    check_heading(f, "turn to face South", s, 180.0, 25.0)
    await offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 1.0, 0.0))
    s = await tr.hold_for(4.0)
    n, e, d = mean_velocity(s, 0.25)
    print(f"{f}: down 1 m/s facing North: {d:.2f} m/s down", flush=True)
    if not abs(d - 1.0) <= 0.3:
        fail(f"{f}: descending at {d:.2f} m/s")
    check_heading(f, "down, facing North", s, 0.0)
    await tr.finish(f, "OFFBOARD")
    await asyncio.wait_for(offboard.stop(), 10)


async def offboard_velocity_body(telemetry, action, speed):
    f = "offboard_velocity_body"
    tr = await begin_offboard(telemetry, action, speed,
                              offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0)))
    legs = [("turn clockwise and climb", VelocityBodyYawspeed(0.0, 0.0, -1.0, 60.0), 5.0),
            ("turn back anti-clockwise", VelocityBodyYawspeed(0.0, 0.0, 0.0, -60.0), 5.0),
            ("wait", VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0), 2.0),
            ("circle", VelocityBodyYawspeed(5.0, 0.0, 0.0, 30.0), 15.0),
            ("wait", VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0), 5.0),
            ("sideways circle", VelocityBodyYawspeed(0.0, -5.0, 0.0, 30.0), 15.0),
            ("wait", VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0), 8.0)]
    for what, sp, secs in legs:
        await offboard.set_velocity_body(sp)
        await tr.sample()
        u0 = tr.unwrapped
        s = await tr.hold_for(secs)
        # The rate over the second half (past the spin-up of the turn).
        half = s[len(s) // 2:]
        dt = secs / 2.0
        rate = (half[-1][3] - half[0][3]) / dt if len(half) > 1 else 0.0
        hs = [math.hypot(x[1].north_m_s, x[1].east_m_s) for x in half]
        hspeed = sum(hs) / len(hs)
        up = -s[-1][0].down_m
        print(f"{f}: {what}: turned {s[-1][3] - u0:+.0f} deg, {rate:+.0f} deg/s over the second "
              f"half, {hspeed:.2f} m/s horizontal, {up:.1f} m up", flush=True)
        if not abs(rate - sp.yawspeed_deg_s) <= 0.2 * max(abs(sp.yawspeed_deg_s), 10.0):
            fail(f"{f}: {what}: yaw rate {rate:.1f} deg/s, asked {sp.yawspeed_deg_s}")
        want = math.hypot(sp.forward_m_s, sp.right_m_s)
        if not abs(hspeed - want) <= 0.5:
            fail(f"{f}: {what}: {hspeed:.2f} m/s, asked {want}")
    await tr.finish(f, "OFFBOARD")
    await asyncio.wait_for(offboard.stop(), 10)


async def offboard_position_ned(telemetry, action, speed):
    f = "offboard_position_ned"
    tr = await begin_offboard(telemetry, action, speed,
                              offboard.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0)))
    p0, _, _ = await tr.sample()
    legs = [("up 5 m", PositionNedYaw(0.0, 0.0, -5.0, 0.0), 10.0),
            ("5 m North, facing East", PositionNedYaw(5.0, 0.0, -5.0, 90.0), 10.0),
            ("10 m East", PositionNedYaw(5.0, 10.0, -5.0, 90.0), 15.0),
            ("down, facing South", PositionNedYaw(0.0, 10.0, 0.0, 180.0), 10.0)]
    for what, sp, secs in legs:
        await offboard.set_position_ned(sp)
        s = await tr.hold_for(secs)
        p = s[-1][0]
        off = math.dist((p.north_m, p.east_m, p.down_m), (sp.north_m, sp.east_m, sp.down_m))
        # The last leg ends on the ground: the local origin (where the estimate started) is at
        # ground level.
        print(f"{f}: {what}: {off:.2f} m off the target", flush=True)
        if not off <= 0.5:
            fail(f"{f}: {what}: {off:.2f} m from the target")
        check_heading(f, what, s, sp.yaw_deg)
    await tr.finish(f, "OFFBOARD")
    await asyncio.wait_for(offboard.stop(), 10)


async def offboard_trajectory(telemetry, action, speed):
    f = "offboard_trajectory"
    tr = await begin_offboard(telemetry, action, speed,
                              offboard.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0)))
    await offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -5.0, 0.0))
    await tr.hold_for(8.0)
    # A 4 m circle at 2 m/s centred 4 m West of the start, at 5 m: what the CSV example reads
    # row by row (time, position, velocity, acceleration), sent at 10 Hz of vehicle time.
    r, v = 4.0, 2.0
    w = v / r
    t0 = time.monotonic()
    worst, n = 0.0, 0
    while True:
        t = (time.monotonic() - t0) * speed
        if t > 2 * math.pi / w:
            break
        a = w * t
        pos = PositionNedYaw(r * math.sin(a), -r + r * math.cos(a), -5.0, 0.0)
        vel = VelocityNedYaw(v * math.cos(a), -v * math.sin(a), 0.0, 0.0)
        acc = AccelerationNed(-v * w * math.sin(a), -v * w * math.cos(a), 0.0)
        await offboard.set_position_velocity_acceleration_ned(pos, vel, acc)
        p, _, _ = await tr.sample()
        if t > 2.0:
            worst = max(worst, math.dist((p.north_m, p.east_m, p.down_m),
                                         (pos.north_m, pos.east_m, pos.down_m)))
        n += 1
        await asyncio.sleep(0.1 / speed)
    print(f"{f}: one lap of a 4 m circle at 2 m/s from {n} setpoints: {worst:.2f} m from the "
          f"setpoint at worst", flush=True)
    if not worst <= 0.8:
        fail(f"{f}: {worst:.2f} m off the trajectory")
    await tr.finish(f, "OFFBOARD")
    await asyncio.wait_for(offboard.stop(), 10)


async def manual_position(telemetry, action, speed):
    f = "manual_position"
    tr = Track(telemetry, speed)
    await fly_up(telemetry, action, speed, 5.0)
    # The example sends the centred sticks first, then starts position control.
    await manual.set_manual_control_input(0.0, 0.0, 0.5, 0.0)
    await asyncio.wait_for(manual.start_position_control(), 10)

    async def sticks(x, y, z, r, secs):
        end = time.monotonic() + secs / speed
        out = []
        while time.monotonic() < end:
            await manual.set_manual_control_input(x, y, z, r)
            p, v, h = await tr.sample()
            out.append((p, v, h, tr.unwrapped))
            await asyncio.sleep(0.05 / speed)
        return out
    legs = [("forward", (0.5, 0.0, 0.5, 0.0)), ("right", (0.0, 0.5, 0.5, 0.0)),
            ("yaw clockwise", (0.0, 0.0, 0.5, 0.5)), ("climb", (0.0, 0.0, 0.8, 0.0)),
            ("centred", (0.0, 0.0, 0.5, 0.0))]
    for what, st in legs:
        h0 = (await telemetry.heading()).heading_deg
        s = await sticks(*st, 4.0)
        n, e, d = mean_velocity(s, 0.25)
        yaw = math.radians(s[-1][2])
        fwd = n * math.cos(yaw) + e * math.sin(yaw)
        right = -n * math.sin(yaw) + e * math.cos(yaw)
        turned = s[-1][3] - s[0][3]
        print(f"{f}: {what}: {fwd:+.2f} forward {right:+.2f} right {-d:+.2f} up m/s, turned "
              f"{turned:+.0f} deg", flush=True)
        x, y, z, r = st
        if not all(map(math.isfinite, (fwd, right, d, turned))) or (x > 0) != (fwd > 0.5) or (y > 0) != (right > 0.5) or (z > 0.6) != (-d > 0.3) \
                or (r > 0) != (turned > 20.0):
            fail(f"{f}: {what}: did not fly as the sticks say")
        if st == (0.0, 0.0, 0.5, 0.0) and not math.hypot(n, e) <= 0.3:
            fail(f"{f}: centred sticks: still moving {math.hypot(n, e):.2f} m/s")
    await tr.finish(f, "POSCTL")


async def do_orbit(telemetry, action, speed):
    f = "do_orbit"
    tr = Track(telemetry, speed)
    position = await telemetry.position()
    orbit_height = position.absolute_altitude_m + 10
    await asyncio.wait_for(action.arm(), 10)
    await asyncio.wait_for(action.takeoff(), 10)
    await asyncio.sleep(10 / speed)
    lat, lon = 47.398036222362471, 8.5450146439425509
    await asyncio.wait_for(action.do_orbit(radius_m=10, velocity_ms=2,
                                           yaw_behavior=OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER,
                                           latitude_deg=lat, longitude_deg=lon,
                                           absolute_altitude_m=orbit_height), 10)
    print(f"{f}: accepted, {distance(position.latitude_deg, position.longitude_deg, lat, lon):.0f} m "
          f"from the centre", flush=True)
    # The example's 60 s; judged over the last 30 (the approach and the speed-up before).
    await asyncio.sleep(30 / speed)
    radius, speeds, facing, heights, tilt = [], [], [], [], 0.0
    end = time.monotonic() + 30 / speed
    while time.monotonic() < end:
        p = await telemetry.position()
        v = await telemetry.velocity_ned()
        h = (await telemetry.heading()).heading_deg
        e = await telemetry.attitude_euler()
        radius.append(distance(p.latitude_deg, p.longitude_deg, lat, lon))
        speeds.append(math.hypot(v.north_m_s, v.east_m_s))
        # Bearing from the vehicle to the centre (flat earth).
        n = math.radians(lat - p.latitude_deg) * 6378137.0
        ea = math.radians(lon - p.longitude_deg) * 6378137.0 * math.cos(math.radians(lat))
        facing.append(angle_off(h, math.degrees(math.atan2(ea, n))))
        heights.append(p.absolute_altitude_m - orbit_height)
        tilt = max(tilt, abs(e.roll_deg), abs(e.pitch_deg))
        await asyncio.sleep(0.05)
    rr = (min(radius), max(radius))
    print(f"{f}: over 30 s on the circle: radius {rr[0]:.2f}-{rr[1]:.2f} m, speed "
          f"{min(speeds):.2f}-{max(speeds):.2f} m/s, heading within {max(facing):.1f} deg of the "
          f"centre, height {min(heights):+.2f}..{max(heights):+.2f} m, fuselage tilt at most "
          f"{tilt:.1f} deg", flush=True)
    if not (9.5 <= rr[0] and rr[1] <= 10.5):
        fail(f"{f}: radius {rr}")
    if not (1.7 <= min(speeds) and max(speeds) <= 2.3):
        fail(f"{f}: speed {min(speeds):.2f}-{max(speeds):.2f}")
    if not max(facing) <= 10.0:
        fail(f"{f}: heading {max(facing):.1f} deg off the centre")
    if not (min(heights) >= -0.5 and max(heights) <= 0.5):
        fail(f"{f}: height off by {min(heights):.2f}..{max(heights):.2f} m")
    if not tilt <= 3.0:
        fail(f"{f}: the fuselage tilted {tilt:.1f} deg")
    # MAVSDK 4.1 names PX4's Orbit (Posctl, sub-mode Orbit) by its main mode.
    await tr.finish(f, "POSCTL")
    await asyncio.wait_for(action.return_to_launch(), 10)


async def failure_injection(telemetry, action, speed):
    f = "failure_injection"
    texts = []
    listener = asyncio.ensure_future(status_texts(telemetry, texts))
    # Refused while SYS_FAILURE_EN is 0 (its default, as PX4's).
    try:
        await asyncio.wait_for(failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0), 10)
        fail(f"{f}: injected with SYS_FAILURE_EN 0")
    except FailureError as e:
        print(f"{f}: with SYS_FAILURE_EN 0: {e.result.name}", flush=True)
    # The example from here.
    await asyncio.wait_for(param.set_param_int("SYS_FAILURE_EN", 1), 10)
    # MAVSDK's failure plugin learns the value from the vehicle's announcement of the change
    # (a PARAM_VALUE after the one answering the set, as PX4 sends it), a moment later.
    await asyncio.sleep(0.5)
    try:
        await asyncio.wait_for(failure.inject(FailureUnit.SENSOR_MAG, FailureType.OFF, 0), 10)
        fail(f"{f}: a magnetometer failure was taken")
    except FailureError as e:
        print(f"{f}: a magnetometer failure: {e.result.name}", flush=True)
        if e.result.name != "UNSUPPORTED":
            fail(f"{f}: magnetometer: {e.result.name}, not UNSUPPORTED")
    await asyncio.wait_for(action.arm(), 10)
    await asyncio.wait_for(action.takeoff(), 10)
    await asyncio.sleep(5 / speed)
    home = await telemetry.home()
    await asyncio.wait_for(action.goto_location(home.latitude_deg, home.longitude_deg,
                                                home.absolute_altitude_m + 20.0, 0), 10)
    await asyncio.sleep(5 / speed)
    h0 = (await telemetry.position()).relative_altitude_m
    await asyncio.wait_for(failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0), 10)
    print(f"{f}: GPS failure injected at {h0:.1f} m", flush=True)
    fastest, lowest, seen = 0.0, h0, len(texts)
    heard_at = []  # (text, the height when it came)
    end = time.monotonic() + 20 / speed
    while time.monotonic() < end:
        v = await telemetry.velocity_ned()
        lowest = min(lowest, (await telemetry.position()).relative_altitude_m)
        if math.isfinite(v.down_m_s):
            fastest = max(fastest, v.down_m_s)
        heard_at += [(t, lowest) for t in texts[seen:]]
        seen = len(texts)
        await asyncio.sleep(0.05)
    await asyncio.wait_for(param.set_param_int("SYS_FAILURE_EN", 0), 10)
    await asyncio.sleep(0.5)
    listener.cancel()
    h1 = (await telemetry.position()).relative_altitude_m
    said = [t for t in texts if "Failure injected" in t]
    reacted = [t for t in texts if "Failsafe" in t or "GNSS" in t or "position" in t.lower()]
    # Without GNSS the estimate dead-reckons and the vehicle drifts (0.8 m/s at the touchdown
    # with this seed's sensors); a drifting touchdown can tip it over, which the attitude check
    # then disarms, on the ground. In the air, nothing of the kind.
    bad = [t for t, h in heard_at if ("terminat" in t.lower() or "attitude failure" in t.lower())
           and h > 0.5]
    print(f"{f}: texts with the height they came at: {heard_at}", flush=True)
    print(f"{f}: {h0:.1f} m -> {h1:.1f} m in the 20 s after, descending at {fastest:.1f} m/s at "
          f"most; texts {texts}", flush=True)
    if not said:
        fail(f"{f}: the operator was not told of the injected failure")
    if not [t for t in reacted if t not in said]:
        fail(f"{f}: no failsafe reaction to the GNSS loss in {texts}")
    if bad or not fastest <= 1.5:
        fail(f"{f}: {bad}, {fastest:.1f} m/s down")
    # Down on the ground: landed (and disarmed by the landing, or by the attitude check after a
    # tip-over on the ground).
    async def down():
        return LandedState(await telemetry.landed_state()) == LandedState.ON_GROUND
    await wait_for(down, 10, "on the ground after the GNSS-loss landing")
    tipped = [t for t in texts if "attitude failure" in t.lower()]
    print(f"{f}: landed; {'tipped over on the ground' if tipped else 'stood'} after the drifting "
          f"touchdown", flush=True)


async def gimbal_roi(telemetry, action, speed):
    f = "gimbal_roi"
    from mavsdk.plugins.gimbal import ControlMode
    await fly_up(telemetry, action, speed, 10.0)
    home = await telemetry.home()
    lat, lon = offset(home.latitude_deg, home.longitude_deg, 0.0, 20.0)

    async def listed():
        async for gl in gimbal.subscribe_gimbal_list():
            return gl.gimbals
    g = (await asyncio.wait_for(listed(), 10))[0]
    await asyncio.wait_for(gimbal.take_control(g.gimbal_id, ControlMode.PRIMARY), 10)
    await asyncio.wait_for(gimbal.set_roi_location(g.gimbal_id, lat, lon, home.absolute_altitude_m), 10)
    # Pitching the fuselage 27 degrees moves the centre of gravity: the vehicle strays a couple
    # of metres and comes back; judged once settled.
    await asyncio.sleep(20 / speed)
    heads, pitches = [], []
    end = time.monotonic() + 3 / speed
    while time.monotonic() < end:
        p = await telemetry.position()
        e = await telemetry.attitude_euler()
        n = math.radians(lat - p.latitude_deg) * 6378137.0
        ea = math.radians(lon - p.longitude_deg) * 6378137.0 * math.cos(math.radians(lat))
        bearing = math.degrees(math.atan2(ea, n))
        heads.append(angle_off((await telemetry.heading()).heading_deg, bearing))
        want = -math.degrees(math.atan2(p.relative_altitude_m, math.hypot(n, ea)))
        pitches.append(e.pitch_deg - want)
        await asyncio.sleep(0.05)
    print(f"{f}: facing the point within {max(heads):.1f} deg, the fuselage pitched within "
          f"{max(map(abs, pitches)):.1f} deg of looking at it", flush=True)
    if not (max(heads) <= 5.0 and max(map(abs, pitches)) <= 3.0):
        fail(f"{f}: heading off {max(heads):.1f}, pitch off {max(map(abs, pitches)):.1f}")
    await asyncio.wait_for(gimbal.release_control(g.gimbal_id), 10)


async def shell_flow(telemetry, action, speed):
    f = "shell"
    got = []

    async def listen():
        async for r in shell.subscribe_receive():
            got.append(r.data)
    listener = asyncio.ensure_future(listen())
    await asyncio.sleep(0.2)

    async def run(line):
        got.clear()
        await asyncio.wait_for(shell.send(line, ShellDevice.SHELL), 10)

        async def prompted():
            return "t3d> " in "".join(got)
        await wait_for(prompted, 5, f"the prompt after {line[:30]!r}")
        return "".join(got).replace("t3d> ", "")
    out = await run("help")
    for c in ("ver", "status", "param show", "param set", "log list", "failsafe status", "sensors"):
        if c not in out:
            fail(f"{f}: help does not list {c}: {out!r}")
    checks = {
        "ver": "t3d ",
        "status": "disarmed",
        "param show MPC_XY_P": "MPC_XY_P = 1.5",
        "param show MPC_*": "MPC_THR_HOVER = 0.5",
        "param set MIS_TAKEOFF_ALT 4.5": "MIS_TAKEOFF_ALT = 4.5",
        "param set MIS_TAKEOFF_ALT 1e9": "out of range",
        "param set NO_SUCH 1": "no parameter NO_SUCH",
        "log list": "log",
        "failsafe status": "active: none",
        "sensors": "gnss ok",
        "rm -rf /": "rm: command not found",
        "reboot": "reboot: command not found",
        "param show " + "X" * 200: "no parameter",
    }
    for line, want in checks.items():
        out = await run(line)
        print(f"{f}: {line[:40]!r} -> {out.strip()[:100]!r}", flush=True)
        if want not in out:
            fail(f"{f}: {line!r}: {want!r} not in {out!r}")
    v = await asyncio.wait_for(param.get_param_float("MIS_TAKEOFF_ALT"), 10)
    print(f"{f}: MIS_TAKEOFF_ALT read back through the parameter protocol: {v}", flush=True)
    if abs(v - 4.5) > 1e-6:
        fail(f"{f}: the console's set did not take: {v}")
    listener.cancel()


async def calibration_flow(telemetry, action, speed):
    f = "calibration"

    async def run(name, calibrate):
        progress = []
        async for _, data in calibrate():
            if data.has_progress:
                progress.append(round(data.progress * 100))
        print(f"{f}: {name}: done, progress {progress}", flush=True)
        if not progress or progress[-1] < 90:
            fail(f"{f}: {name}: progress {progress}")
    await asyncio.wait_for(run("gyro", calibration.calibrate_gyro), 30)
    offs = [await param.get_param_float(f"CAL_GYRO{i}_{a}OFF") for i in (0, 1) for a in "XYZ"]
    print(f"{f}: gyro offsets (rad/s) {['%.4f' % o for o in offs]}", flush=True)
    if not (all(abs(o) < 0.05 for o in offs) and any(o != 0.0 for o in offs)):
        fail(f"{f}: gyro offsets {offs}")
    await asyncio.wait_for(run("level horizon", calibration.calibrate_level_horizon), 30)
    level = [await param.get_param_float(f"SENS_BOARD_{a}_OFF") for a in "XY"]
    print(f"{f}: level offsets (deg) {['%.3f' % o for o in level]}", flush=True)
    if not all(abs(o) < 1.0 for o in level):
        fail(f"{f}: level offsets {level}")
    try:
        async for _, data in calibration.calibrate_accelerometer():
            pass
        fail(f"{f}: the accelerometer calibration succeeded without the vehicle turned")
    except CalibrationError as e:
        print(f"{f}: accelerometer: {e.result.name}", flush=True)
    # Calibrated, it flies; armed, no calibration.
    await fly_up(telemetry, action, speed, 3.0)
    try:
        async for _ in calibration.calibrate_gyro():
            pass
        fail(f"{f}: a gyro calibration ran armed")
    except CalibrationError as e:
        print(f"{f}: armed: {e.result.name}", flush=True)
    await asyncio.sleep(3 / speed)
    e = await telemetry.attitude_euler()
    h = (await telemetry.position()).relative_altitude_m
    print(f"{f}: flying calibrated: {h:.2f} m, fuselage {e.roll_deg:.2f} / {e.pitch_deg:.2f} deg", flush=True)
    if not (2.5 < h < 3.5 and abs(e.roll_deg) < 2 and abs(e.pitch_deg) < 2):
        fail(f"{f}: not hovering level after the calibration")


async def follow_me_flow(telemetry, action, speed):
    f = "follow_me"
    from mavsdk.asyncio.plugins.follow_me import FollowMeAsync
    from mavsdk.plugins.follow_me import Config as FollowConfig, TargetLocation
    follow_me = FollowMeAsync(action_system)
    tr = Track(telemetry, speed)
    # The example: its configuration (8 m up, 2 m behind, responsiveness 0.02), take off, start,
    # three fake target positions 2 s apart, stop, land.
    await asyncio.wait_for(action.arm(), 10)
    conf = FollowConfig(follow_height_m=8.0, follow_distance_m=2.0, responsiveness=0.02,
                        follow_angle_deg=180.0)
    await asyncio.wait_for(follow_me.set_config(conf), 10)
    got = await asyncio.wait_for(follow_me.get_config(), 10)
    print(f"{f}: config set: height {got.follow_height_m}, distance {got.follow_distance_m}, "
          f"responsiveness {got.responsiveness:.2f}", flush=True)
    read = [await param.get_param_float(n) for n in ("FLW_TGT_HT", "FLW_TGT_DST", "FLW_TGT_RS")]
    if [round(v, 3) for v in read] != [8.0, 2.0, 0.02]:
        fail(f"{f}: FLW_TGT_HT/DST/RS read back {read}")
    await asyncio.wait_for(action.takeoff(), 10)
    await asyncio.sleep(8 / speed)
    await asyncio.wait_for(follow_me.start(), 10)
    await asyncio.sleep(8 / speed)
    if not await follow_me.is_active():
        fail(f"{f}: FollowMe not active after start()")
    fake = [[47.398039859999997, 8.5455725400000002],
            [47.398036222362471, 8.5450146439425509],
            [47.397825620791885, 8.5450092830163271]]
    for lat, lon in fake:
        await asyncio.wait_for(follow_me.set_target_location(TargetLocation(lat, lon, 0, 0, 0, 0)), 10)
        await asyncio.sleep(2 / speed)
    # Beyond the example (its targets jump 40 m in 2 s): a target walking East at 1.5 m/s from
    # 10 m North of home, a fix a second, for 40 s; judged over the last 15.
    home = await telemetry.home()
    lat0, lon0 = offset(home.latitude_deg, home.longitude_deg, 10.0, 0.0)
    walk, seen, tilt = 1.5, [], 0.0
    for k in range(40):
        lat, lon = offset(lat0, lon0, 0.0, walk * k)
        await asyncio.wait_for(follow_me.set_target_location(TargetLocation(lat, lon, 0, 0, 0, 0)), 10)
        end = time.monotonic() + 1 / speed
        while time.monotonic() < end:
            if k >= 25:
                p = await telemetry.position()
                v = await telemetry.velocity_ned()
                h = (await telemetry.heading()).heading_deg
                e = await telemetry.attitude_euler()
                # Where the target is now (moving on since its fix).
                t_lat, t_lon = offset(lat0, lon0, 0.0, walk * (k + (time.monotonic() - end) * speed + 1))
                n = math.radians(t_lat - p.latitude_deg) * 6378137.0
                ea = math.radians(t_lon - p.longitude_deg) * 6378137.0 * math.cos(math.radians(t_lat))
                seen.append((math.hypot(n, ea), ea, n, p.relative_altitude_m,
                             angle_off(h, math.degrees(math.atan2(ea, n))), v.east_m_s, e.pitch_deg))
            await asyncio.sleep(0.05)
    dist = [x[0] for x in seen]
    behind = [x[1] for x in seen]
    heights = [x[3] for x in seen]
    facing = [x[4] for x in seen]
    ve = [x[5] for x in seen]
    pitch = [x[6] for x in seen]
    print(f"{f}: following a target walking East at {walk} m/s: {min(dist):.2f}-{max(dist):.2f} m "
          f"from it, {min(behind):.2f}-{max(behind):.2f} m behind, height "
          f"{min(heights):.2f}-{max(heights):.2f} m, heading within {max(facing):.1f} deg of it, "
          f"East speed {min(ve):.2f}-{max(ve):.2f} m/s, fuselage pitch "
          f"{min(pitch):.1f}..{max(pitch):.1f} deg", flush=True)
    if not (1.0 <= min(dist) and max(dist) <= 3.5 and min(behind) > 0.5):
        fail(f"{f}: not 2 m behind the target: {min(dist):.2f}-{max(dist):.2f} m")
    if not (7.5 <= min(heights) and max(heights) <= 8.5):
        fail(f"{f}: height {min(heights):.2f}-{max(heights):.2f}")
    if not max(facing) <= 20.0:
        fail(f"{f}: heading {max(facing):.1f} deg off the target")
    if not (1.0 <= sum(ve) / len(ve) <= 2.0):
        fail(f"{f}: mean East speed {sum(ve) / len(ve):.2f}")
    # The fuselage (the camera's gimbal) looks down at the target, as far as its travel goes
    # (it is 8 m below and 2 m ahead: 76 deg down).
    if not max(pitch) <= -20.0:
        fail(f"{f}: the fuselage does not look down at the target: pitch up to {max(pitch):.1f}")
    # The target stops coming: lost, the vehicle holds, in Follow Me.
    p0 = await telemetry.position()
    await asyncio.sleep(8 / speed)
    p1 = await telemetry.position()
    moved = distance(p0.latitude_deg, p0.longitude_deg, p1.latitude_deg, p1.longitude_deg)
    lost = [t for t in tr.texts if "target lost" in t]
    print(f"{f}: no more fixes: {lost}, moved {moved:.1f} m in 8 s", flush=True)
    if not lost or moved > 6.0:
        fail(f"{f}: target loss: {lost}, moved {moved:.1f} m")
    await tr.finish(f, "FOLLOW_ME")
    await asyncio.wait_for(follow_me.stop(), 10)
    await asyncio.sleep(2 / speed)
    fm = await telemetry.flight_mode()
    if fm.name != "HOLD":
        fail(f"{f}: after stop(): {fm.name}")
    await asyncio.wait_for(action.land(), 10)


async def ftp_flow(telemetry, action, speed):
    """MAVSDK's Ftp plugin (examples/ftp_*.py): list, download (burst and not), upload, directories,
    rename, remove, CRC comparison; a flight log fetched over FTP and read by pyulog; refusals
    while armed and outside the served tree."""
    f = "ftp"
    import json
    import os
    import tempfile
    from mavsdk.asyncio.plugins.ftp import FtpAsync
    from mavsdk.plugins.ftp import FilesystemEntry, FtpError
    ftp = FtpAsync(action_system)

    class Listing:
        def __init__(self, d):
            kind = FilesystemEntry.EntryType
            self.dirs = sorted(e.name for e in d.entries if e.entry_type == kind.DIRECTORY)
            self.files = sorted(e.name for e in d.entries if e.entry_type == kind.FILE)
            self.sizes = {e.name: e.size_bytes for e in d.entries}

    async def ls(path):
        return Listing(await ftp.list_directory(path))
    local = tempfile.mkdtemp(prefix="t3-ftp-flow-")

    async def download(path, burst):
        async for _ in ftp.download(path, local, burst):
            pass
        return os.path.join(local, os.path.basename(path))

    async def refused(what, coro):
        try:
            await asyncio.wait_for(coro, 15)
        except FtpError as e:
            return e.result.name
        fail(f"{f}: {what} was not refused")

    root = await asyncio.wait_for(ls("/"), 15)
    print(f"{f}: / has {sorted(root.dirs)} {sorted(root.files)}", flush=True)
    if sorted(root.dirs) != ["component", "files", "log"]:
        fail(f"{f}: / lists {root.dirs}")
    comp = await asyncio.wait_for(ls("/component"), 15)
    if sorted(comp.files) != ["general.json", "parameters.json"]:
        fail(f"{f}: /component lists {comp.files}")
    t0 = time.monotonic()
    burst = await asyncio.wait_for(download("/component/parameters.json", True), 30)
    t_burst = time.monotonic() - t0
    data = open(burst, "rb").read()
    os.rename(burst, burst + ".burst")
    t0 = time.monotonic()
    plain = await asyncio.wait_for(download("/component/parameters.json", False), 60)
    t_plain = time.monotonic() - t0
    if open(plain, "rb").read() != data:
        fail(f"{f}: the burst and the plain download differ")
    params = json.loads(data)["parameters"]
    same = await asyncio.wait_for(ftp.are_files_identical(plain, "/component/parameters.json"), 15)
    print(f"{f}: parameters.json {len(data)} B ({len(params)} parameters): burst {t_burst:.2f} s, "
          f"read by read {t_plain:.2f} s, identical by CRC32: {same}", flush=True)
    if not same or len(params) < 50:
        fail(f"{f}: parameters.json")
    # Upload, directories, rename, remove, all disarmed.
    src = os.path.join(local, "mission-notes.txt")
    body = bytes(range(256)) * 20 + b"end"
    open(src, "wb").write(body)
    async for _ in ftp.upload(src, "/files"):
        pass
    same = await asyncio.wait_for(ftp.are_files_identical(src, "/files/mission-notes.txt"), 15)
    await asyncio.wait_for(ftp.create_directory("/files/sub"), 15)
    await asyncio.wait_for(ftp.rename("/files/mission-notes.txt", "/files/sub/notes.txt"), 15)
    sub = await asyncio.wait_for(ls("/files/sub"), 15)
    back = await asyncio.wait_for(download("/files/sub/notes.txt", True), 30)
    ok = open(back, "rb").read() == body
    await asyncio.wait_for(ftp.remove_file("/files/sub/notes.txt"), 15)
    await asyncio.wait_for(ftp.remove_directory("/files/sub"), 15)
    left = await asyncio.wait_for(ls("/files"), 15)
    print(f"{f}: uploaded {len(body)} B (identical {same}), renamed into /files/sub "
          f"({sub.files}), read back {'whole' if ok else 'DIFFERENT'}, removed: /files has "
          f"{left.dirs + left.files}", flush=True)
    if not (same and ok and sub.files == ["notes.txt"] and not left.dirs + left.files):
        fail(f"{f}: upload/rename/remove")
    # Outside the tree: refused.
    outside = [await refused("a download through ..", download("/log/../../../etc/passwd", True)),
               await refused("a listing of /etc", ls("/etc")),
               await refused("an upload outside", ftp.upload(src, "/files/../..").__anext__())]
    print(f"{f}: outside the served tree: {outside}", flush=True)
    # A flight: its log, listed and fetched over FTP, is a ULog pyulog reads.
    await asyncio.wait_for(action.arm(), 10)
    # Armed: nothing written, no log removed.
    armed = [await refused("an upload while armed", ftp.upload(src, "/files").__anext__()),
             await refused("a directory while armed", ftp.create_directory("/files/x"))]
    logs = await asyncio.wait_for(ls("/log"), 15)
    if logs.files:
        armed.append(await refused("a log removed while armed",
                                   ftp.remove_file("/log/" + logs.files[0])))
    print(f"{f}: armed: {armed}", flush=True)
    if any(a != "FILE_PROTECTED" for a in armed):
        fail(f"{f}: armed refusals {armed}")
    await asyncio.sleep(3 / speed)
    await asyncio.wait_for(action.disarm(), 10)
    await asyncio.sleep(1.0)
    logs = await asyncio.wait_for(ls("/log"), 15)
    ulg = sorted(n for n in logs.files if n.endswith(".ulg"))
    if not ulg:
        fail(f"{f}: no log in /log: {logs.files}")
    t0 = time.monotonic()
    got = await asyncio.wait_for(download("/log/" + ulg[-1], True), 120)
    t_log = time.monotonic() - t0
    size = os.path.getsize(got)
    from pyulog import ULog
    u = ULog(got)
    topics = sorted({d.name for d in u.data_list})
    print(f"{f}: /log/{ulg[-1]}: {size} B over FTP in {t_log:.2f} s ({size / 1e6 / t_log:.2f} MB/s); "
          f"pyulog reads {len(topics)} topics, {(u.last_timestamp - u.start_timestamp) / 1e6:.1f} s",
          flush=True)
    if len(topics) < 5:
        fail(f"{f}: the log has {topics}")
    if logs.sizes[ulg[-1]] != size:
        fail(f"{f}: listed {logs.sizes[ulg[-1]]} B, fetched {size} B")
    await asyncio.wait_for(ftp.remove_file("/log/" + ulg[-1]), 15)
    logs = await asyncio.wait_for(ls("/log"), 15)
    if ulg[-1] in logs.files:
        fail(f"{f}: the log was not removed disarmed")


FLOWS = {"offboard_attitude": offboard_attitude, "geofence": geofence_flow, "gimbal_info": gimbal_info, "offboard_start": offboard_start, "goto": goto, "preflight": preflight, "battery": battery, "landed_state": landed_state,
         "offboard_velocity_ned": offboard_velocity_ned, "offboard_velocity_body": offboard_velocity_body,
         "offboard_position_ned": offboard_position_ned, "offboard_trajectory": offboard_trajectory,
         "manual_position": manual_position, "do_orbit": do_orbit,
         "failure_injection": failure_injection, "gimbal_roi": gimbal_roi,
         "shell": shell_flow, "calibration": calibration_flow, "follow_me": follow_me_flow,
         "ftp": ftp_flow}


async def main(flow, port, speed):
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        telemetry, action = await connect(mavsdk, port)
        await FLOWS[flow](telemetry, action, speed)
    print(f"{flow}: done", flush=True)


if __name__ == "__main__":
    asyncio.run(main(sys.argv[1], int(sys.argv[2]), float(sys.argv[3])))
