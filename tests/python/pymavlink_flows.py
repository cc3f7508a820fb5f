"""pymavlink against t3d, for the flows MAVSDK has no call for (tests/tests/mavsdk_flows.rs).

argv: FLOW, the UDP port this ground station listens on (t3d's configured peer), the simulator's
speed factor, t3d's own port. Exits non-zero with a message on failure.

Flows:
  takeoff_low   MAVProxy's `takeoff 5`: NAV_TAKEOFF with param 7 = 5 m AMSL, far below home.
                PX4 raises it to MIS_TAKEOFF_ALT above home and says so; so does t3d.
  companion     Other components of the vehicle's own system (a companion computer's process
                1/191, a camera 1/100) talk to t3d's port: their messages reach the ground
                station, as PX4 and mavlink-router route them; ours are never looped back.
  battery_msgs  BATTERY_STATUS and SYS_STATUS as PX4 fills them: remaining percent, charge
                drawn, charge state, no fault bits, no extended sensor bits.
  orbit         QGroundControl's "Orbit at location": COMMAND_INT DO_ORBIT (global frame, the
                centre as degrees·1e7, AMSL, NaN speed). ORBIT_EXECUTION_STATUS reports it
                (PX4's encoding), the mode is PX4's Orbit (Posctl/Orbit); absurd orbits are
                refused and change nothing.
  roi           DO_SET_ROI_LOCATION then DO_SET_ROI_NONE (COMMAND_LONG, as a mission's items or
                a ground station send them): the fuselage pitches to look at the point, then
                back to level; a point off the earth is DENIED.
"""
import math
import os
import sys
import time

import struct

# MAVLink 2, as QGroundControl speaks it.
os.environ["MAVLINK20"] = "1"
os.environ["MAVLINK_DIALECT"] = "common"
from pymavlink import mavutil  # noqa: E402

from common import fail, wait_ack

M = mavutil.mavlink
NAN = float("nan")
flow, listen_port, speed, daemon_port = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])


def command(cmd, p1=NAN, p7=NAN):
    gcs.mav.command_long_send(1, 1, cmd, 0, p1, NAN, NAN, NAN, NAN, NAN, p7)
    return wait_ack(gcs, cmd, 1.5)


def recv(kind, timeout):
    return gcs.recv_match(type=kind, blocking=True, timeout=timeout)


gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{listen_port}", source_system=255, source_component=190)
if gcs.wait_heartbeat(timeout=5) is None:
    fail("no heartbeat")
deadline = time.time() + 30
while True:
    st = recv("SYS_STATUS", 1.5)
    if st is not None and st.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK:
        break
    if time.time() > deadline:
        fail("never armable")
home = recv("HOME_POSITION", 3)
if home is None:
    fail("no HOME_POSITION")
home_amsl = home.altitude / 1000.0


def arm():
    deadline = time.time() + 20
    while command(M.MAV_CMD_COMPONENT_ARM_DISARM, p1=1) != M.MAV_RESULT_ACCEPTED:
        if time.time() > deadline:
            fail("could not arm")
        time.sleep(0.2)


def height():
    p = recv("GLOBAL_POSITION_INT", 2)
    if p is None:
        fail("no GLOBAL_POSITION_INT")
    return p.relative_alt / 1000.0


def take_off_to(h):
    """Arms, takes off to `h` m above home (NAV_TAKEOFF, AMSL) and waits until nearly there."""
    arm()
    if command(M.MAV_CMD_NAV_TAKEOFF, p7=home_amsl + h) != M.MAV_RESULT_ACCEPTED:
        fail("takeoff refused")
    deadline = time.time() + 30
    while height() < h - 0.3:
        if time.time() > deadline:
            fail(f"did not climb to {h} m")


if flow == "takeoff_low":
    arm()
    r = command(M.MAV_CMD_NAV_TAKEOFF, p7=5.0)
    if r != M.MAV_RESULT_ACCEPTED:
        fail(f"NAV_TAKEOFF to 5 m AMSL (home at {home_amsl:.1f} m): {r}")
    said = None
    deadline = time.time() + 5
    while said is None and time.time() < deadline:
        t = recv("STATUSTEXT", 0.5)
        if t is not None and "MIS_TAKEOFF_ALT" in t.text:
            said = t.text
    if said is None:
        fail("no STATUSTEXT about the raised take-off altitude")
    # Climbs and holds at MIS_TAKEOFF_ALT (2.5 m).
    deadline = time.time() + 30 / speed + 10
    while True:
        hb = recv("HEARTBEAT", 1.5)
        if hb is not None and hb.custom_mode == (4 << 16) | (3 << 24) and height() > 2.0:
            break
        if time.time() > deadline:
            fail("the take-off did not end in Hold")
    time.sleep(2.0 / speed)
    h = height()
    print(f"takeoff_low: 5 m AMSL accepted ({said!r}); holds at {h:.2f} m above home", flush=True)
    if abs(h - 2.5) > 0.3:
        fail(f"holds at {h:.2f} m, MIS_TAKEOFF_ALT is 2.5 m")
elif flow == "companion":
    companion = mavutil.mavlink_connection(f"udpout:127.0.0.1:{daemon_port}", source_system=1, source_component=191)
    camera = mavutil.mavlink_connection(f"udpout:127.0.0.1:{daemon_port}", source_system=1, source_component=100)
    got = {}
    deadline = time.time() + 5
    while time.time() < deadline and len(got) < 3:
        companion.mav.heartbeat_send(M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        companion.mav.statustext_send(M.MAV_SEVERITY_INFO, b"companion: obstacle map ready")
        camera.mav.heartbeat_send(M.MAV_TYPE_CAMERA, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        end = time.time() + 0.3
        while time.time() < end:
            m = gcs.recv_match(blocking=True, timeout=0.1)
            if m is None:
                continue
            src = (m.get_srcSystem(), m.get_srcComponent())
            if src == (1, 191) and m.get_type() == "STATUSTEXT" and "obstacle map" in m.text:
                got["companion STATUSTEXT"] = m.text
            elif src == (1, 191) and m.get_type() == "HEARTBEAT":
                got["companion HEARTBEAT"] = m.type
            elif src == (1, 100) and m.get_type() == "HEARTBEAT":
                got["camera HEARTBEAT"] = m.type
    print(f"companion: the ground station received {sorted(got)}", flush=True)
    if len(got) < 3:
        fail(f"not forwarded: only {sorted(got)}")
    # t3d's own messages are not sent back to where they came from: the companion hears the
    # autopilot, and never its own frames.
    own = 0
    deadline = time.time() + 1.0
    while time.time() < deadline:
        m = companion.recv_match(blocking=True, timeout=0.1)
        if m is not None and (m.get_srcSystem(), m.get_srcComponent()) == (1, 191):
            own += 1
    if own:
        fail(f"{own} of the companion's own messages came back to it")
    print("companion: none of its own messages came back to it", flush=True)
elif flow == "battery_msgs":
    b = recv("BATTERY_STATUS", 3)
    s = recv("SYS_STATUS", 3)
    if b is None or s is None:
        fail("no BATTERY_STATUS or SYS_STATUS")
    if b.fault_bitmask != 0:
        fail(f"BATTERY_STATUS fault_bitmask {b.fault_bitmask} on a healthy battery")
    if not (0 < b.battery_remaining <= 100) or not (0 < s.battery_remaining <= 100):
        fail(f"battery_remaining {b.battery_remaining} / {s.battery_remaining}")
    if b.charge_state != M.MAV_BATTERY_CHARGE_STATE_OK:
        fail(f"charge_state {b.charge_state}")
    for f in ("present", "enabled", "health"):
        v = getattr(s, f"onboard_control_sensors_{f}_extended", 0)
        if v != 0:
            fail(f"SYS_STATUS onboard_control_sensors_{f}_extended {v}: no such sensor")
    arm()
    if command(M.MAV_CMD_NAV_TAKEOFF, p7=home_amsl + 4.0) != M.MAV_RESULT_ACCEPTED:
        fail("takeoff refused")
    time.sleep(15.0 / speed)
    b2 = recv("BATTERY_STATUS", 3)
    print(f"battery_msgs: remaining {b.battery_remaining} % -> {b2.battery_remaining} %, "
          f"{b2.current_consumed} mAh drawn after 15 s, charge state {b2.charge_state}, "
          f"fault bits {b2.fault_bitmask}", flush=True)
    if not (b2.current_consumed > 0 and b2.battery_remaining <= b.battery_remaining):
        fail("no charge drawn in flight")
elif flow == "orbit":
    take_off_to(5.0)
    lat, lon = home.latitude + 200, home.longitude + 300  # about 22 m north, 22 m east

    # pymavlink's definitions lack DO_ORBIT (34) and ORBIT_EXECUTION_STATUS (360): sent by
    # number, read from the raw payload (time_usec u64, radius f32, x i32, y i32, z f32,
    # frame u8; MAVLink 2 trims trailing zeros).
    DO_ORBIT = 34

    def orbit(radius, speed=NAN, x=lat, y=lon, z=home_amsl + 6.0):
        gcs.mav.command_int_send(1, 1, M.MAV_FRAME_GLOBAL, DO_ORBIT, 0, 0,
                                 radius, speed, 0, NAN, x, y, z)
        return wait_ack(gcs, DO_ORBIT, 1.5)

    class Status:
        def __init__(self, frame):
            # The whole frame: a 10-byte MAVLink 2 header (payload length at byte 1).
            frame = bytes(frame)
            data = frame[10:10 + frame[1]]
            data = data + bytes(25 - len(data))
            (_, self.radius, self.x, self.y, self.z, self.frame) = struct.unpack("<QfiifB", data[:25])

    def recv_orbit(timeout):
        m = recv("UNKNOWN_360", timeout)
        return None if m is None else Status(m.data)
    r = orbit(-8.0)
    if r != M.MAV_RESULT_ACCEPTED:
        fail(f"DO_ORBIT: {r}")
    st = recv_orbit(3)
    if st is None:
        fail("no ORBIT_EXECUTION_STATUS")
    hb = recv("HEARTBEAT", 3)
    main, sub = (hb.custom_mode >> 16) & 0xFF, (hb.custom_mode >> 24) & 0xFF
    print(f"orbit: ORBIT_EXECUTION_STATUS radius {st.radius} at {st.x}, {st.y}, {st.z:.1f} m "
          f"(frame {st.frame}); mode {main}/{sub}", flush=True)
    if (st.radius, st.x, st.y, st.frame) != (-8.0, lat, lon, M.MAV_FRAME_GLOBAL) \
            or abs(st.z - (home_amsl + 6.0)) > 0.01:
        fail("ORBIT_EXECUTION_STATUS does not say the orbit asked for")
    if (main, sub) != (3, 1):
        fail(f"mode {main}/{sub}, PX4's Orbit is 3/1")
    # Refused whole: the orbit in progress goes on unchanged.
    for bad in (dict(radius=float("inf")), dict(radius=0.5), dict(radius=5000.0),
                dict(radius=8.0, speed=float("inf")), dict(radius=8.0, x=910000000),
                dict(radius=8.0, z=float("inf"))):
        r = orbit(**bad)
        if r != M.MAV_RESULT_DENIED:
            fail(f"DO_ORBIT {bad}: {r}, not DENIED")
    st = recv_orbit(3)
    if st is None or st.radius != -8.0 or st.x != lat:
        fail("a refused orbit changed the orbit in progress")
    print("orbit: six absurd orbits DENIED, the orbit in progress unchanged", flush=True)
    # Faster: 4.5 m/s on 8 m (2.5 m/s² towards the centre). The thrust part banks into the
    # turn, the fuselage stays level (ATTITUDE is the fuselage; NAMED_VALUE_FLOAT the TGP).
    if orbit(-8.0, speed=4.5) != M.MAV_RESULT_ACCEPTED:
        fail("the faster orbit was refused")
    time.sleep(25.0 / speed)
    fp, tgp = 0.0, 0.0
    end = time.time() + 10.0 / speed
    while time.time() < end:
        m = gcs.recv_match(type=["ATTITUDE", "NAMED_VALUE_FLOAT"], blocking=True, timeout=1)
        if m is None:
            continue
        if m.get_type() == "ATTITUDE":
            fp = max(fp, math.degrees(math.hypot(m.roll, m.pitch)))
        elif m.name in ("tgp_roll", "tgp_pitch"):
            tgp = max(tgp, abs(m.value))
    print(f"orbit: at 4.5 m/s on 8 m the thrust part banks {tgp:.1f} deg, the fuselage tilts "
          f"{fp:.2f} deg at most", flush=True)
    if not (tgp > 8.0 and fp < 1.5):
        fail(f"thrust part {tgp:.1f} deg, fuselage {fp:.2f} deg")
    if command(M.MAV_CMD_NAV_LAND) != M.MAV_RESULT_ACCEPTED:
        fail("land refused")
    # Orbiting no more: no status.
    recv_orbit(0.5)
    if recv_orbit(1.5) is not None:
        fail("ORBIT_EXECUTION_STATUS after the orbit ended")
elif flow == "roi":
    take_off_to(8.0)

    def roi(lat, lon, alt):
        # What queued while this script slept is read past first.
        while gcs.recv_match(blocking=False) is not None:
            pass
        gcs.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_ROI_LOCATION, 0, 0, NAN, NAN, NAN,
                                  lat, lon, alt)
        return wait_ack(gcs, M.MAV_CMD_DO_SET_ROI_LOCATION, 1.5)

    def pitch_after(secs):
        time.sleep(secs / speed)
        while gcs.recv_match(blocking=False) is not None:
            pass
        a = recv("ATTITUDE", 2)
        return math.degrees(a.pitch)
    # 8 m below, 8 m North: 45 degrees down.
    lat = home.latitude / 1e7 + math.degrees(8.0 / 6378137.0)
    if roi(lat, home.longitude / 1e7, home_amsl) != M.MAV_RESULT_ACCEPTED:
        fail("DO_SET_ROI_LOCATION refused")
    looking = pitch_after(6.0)
    r = roi(95.0, 0.0, home_amsl)
    if r != M.MAV_RESULT_DENIED:
        fail(f"an ROI at latitude 95: {r}, not DENIED")
    while gcs.recv_match(blocking=False) is not None:
        pass
    gcs.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_ROI_NONE, 0, 0, NAN, NAN, NAN, NAN, NAN, NAN)
    if wait_ack(gcs, M.MAV_CMD_DO_SET_ROI_NONE, 1.5) != M.MAV_RESULT_ACCEPTED:
        fail("DO_SET_ROI_NONE refused")
    level = pitch_after(6.0)
    print(f"roi: the fuselage pitched {looking:.1f} deg looking at the point (45 deg down, "
          f"within the joint's travel less 2 deg), {level:.1f} deg once released", flush=True)
    if not (-29.0 <= looking <= -26.0 and abs(level) < 1.5):
        fail(f"pitch {looking:.1f} looking, {level:.1f} released")
else:
    fail(f"no flow {flow}")
print(f"{flow}: done", flush=True)
