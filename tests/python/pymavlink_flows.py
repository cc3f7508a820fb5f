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
"""
import sys
import time

from pymavlink import mavutil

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
else:
    fail(f"no flow {flow}")
print(f"{flow}: done", flush=True)
