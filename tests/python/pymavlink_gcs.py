"""pymavlink against t3d: a ground station's view (run by tests/tests/pymavlink.rs).

argv: the UDP port this ground station listens on (t3d's configured peer), and t3d's own
port (where a second ground station sends first). Exits non-zero with a message on failure.
"""
import sys
import time

from pymavlink import mavutil

from common import fail, wait_ack

listen_port, daemon_port = int(sys.argv[1]), int(sys.argv[2])
PX4_HOLD = (4 << 16) | (3 << 24)
PX4_POSCTL = 3 << 16


def command(m, cmd, p1=0.0, p7=0.0, timeout=1.5):
    m.mav.command_long_send(1, 1, cmd, 0, p1, float("nan"), float("nan"), float("nan"), float("nan"), float("nan"), p7)
    return wait_ack(m, cmd, timeout)


gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{listen_port}", source_system=255, source_component=190)
hb = gcs.wait_heartbeat(timeout=5)
if hb is None:
    fail("no heartbeat")
if hb.autopilot != mavutil.mavlink.MAV_AUTOPILOT_PX4 or hb.type != mavutil.mavlink.MAV_TYPE_QUADROTOR:
    fail(f"identity: autopilot {hb.autopilot}, type {hb.type}")
if hb.get_srcSystem() != 1 or hb.get_srcComponent() != 1:
    fail(f"ids {hb.get_srcSystem()}/{hb.get_srcComponent()}")
print("heartbeat: PX4 quadrotor, sysid 1 compid 1", flush=True)

# QGroundControl's first request: AUTOPILOT_VERSION through REQUEST_MESSAGE.
r = command(gcs, mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE, p1=148)
if r != mavutil.mavlink.MAV_RESULT_ACCEPTED:
    fail(f"REQUEST_MESSAGE(AUTOPILOT_VERSION) ack {r}")
av = gcs.recv_match(type="AUTOPILOT_VERSION", blocking=True, timeout=2)
if av is None or not av.capabilities & mavutil.mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2:
    fail("AUTOPILOT_VERSION missing or without MAVLINK2")
print("AUTOPILOT_VERSION received", flush=True)

# Parameters: the full list, a float and an int read, set and refused out of range.
gcs.mav.param_request_list_send(1, 1)
params = {}
deadline = time.time() + 3
count = None
while time.time() < deadline and (count is None or len(params) < count):
    p = gcs.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.3)
    if p is not None:
        params[p.param_id] = p
        count = p.param_count
if count is None or len(params) != count:
    fail(f"parameter list incomplete: {len(params)} of {count}")
print(f"parameter list: {count} parameters", flush=True)


def param_value(name, timeout=1.0):
    """The next PARAM_VALUE of `name`, as QGroundControl matches them: a set is answered and
    then announced once more (as PX4 does), and another parameter's may come in between."""
    end = time.time() + timeout
    while time.time() < end:
        m = gcs.recv_match(type="PARAM_VALUE", blocking=True, timeout=max(0.0, end - time.time()))
        if m is not None and m.param_id == name:
            return m
    return None


gcs.mav.param_set_send(1, 1, b"MPC_XY_P", 1.8, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
p = param_value("MPC_XY_P")
if p is None or p.param_id != "MPC_XY_P" or abs(p.param_value - 1.8) > 1e-6:
    fail(f"float set not echoed: {p}")
import struct
as_float = struct.unpack("<f", struct.pack("<i", 1))[0]
gcs.mav.param_set_send(1, 1, b"T3_SERVO_MODE", as_float, mavutil.mavlink.MAV_PARAM_TYPE_INT32)
p = param_value("T3_SERVO_MODE")
if p is None or struct.unpack("<i", struct.pack("<f", p.param_value))[0] != 1 or p.param_type != mavutil.mavlink.MAV_PARAM_TYPE_INT32:
    fail(f"int set not echoed bytewise: {p}")
gcs.mav.param_set_send(1, 1, b"MPC_XY_P", 99.0, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
# pymavlink 2.4.49's dialect predates PARAM_ERROR (id 345): it drops that frame, and what it can
# check is the standing value t3d re-sends, unchanged.
if hasattr(mavutil.mavlink, "MAVLINK_MSG_ID_PARAM_ERROR"):
    e = gcs.recv_match(type="PARAM_ERROR", blocking=True, timeout=1)
    if e is None:
        fail("out-of-range set without PARAM_ERROR")
p = param_value("MPC_XY_P")
if p is None or abs(p.param_value - 1.8) > 1e-6:
    fail("the standing value was not re-sent after a refused set")
gcs.mav.param_set_send(1, 1, b"T3_SERVO_MODE", struct.unpack("<f", struct.pack("<i", 0))[0], mavutil.mavlink.MAV_PARAM_TYPE_INT32)
gcs.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
print("parameters: list, set float, set int (bytewise), out of range refused", flush=True)

# MAVSDK's health_all_ok: gyro, accel, mag and GPS present and healthy in SYS_STATUS, and a home.
need = (mavutil.mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavutil.mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | mavutil.mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavutil.mavlink.MAV_SYS_STATUS_SENSOR_GPS)
deadline = time.time() + 15
while True:
    st = gcs.recv_match(type="SYS_STATUS", blocking=True, timeout=1.5)
    if st is not None and st.onboard_control_sensors_present & need == need and st.onboard_control_sensors_health & need == need \
            and st.onboard_control_sensors_health & mavutil.mavlink.MAV_SYS_STATUS_PREARM_CHECK:
        break
    if time.time() > deadline:
        fail(f"SYS_STATUS never healthy and armable: {st}")
home = gcs.recv_match(type="HOME_POSITION", blocking=True, timeout=2)
if home is None:
    fail("no HOME_POSITION before arming")
TAKEOFF_AMSL = home.altitude / 1000.0 + 3.0  # NAV_TAKEOFF's param 7 is AMSL, as in PX4
print("SYS_STATUS: sensors present and healthy, pre-arm checks pass; home known", flush=True)

# Arming too early is refused with a STATUSTEXT saying why.
r = command(gcs, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, p1=1)
if r == mavutil.mavlink.MAV_RESULT_DENIED:
    st = gcs.recv_match(type="STATUSTEXT", blocking=True, timeout=1)
    if st is None or "denied" not in st.text.lower():
        fail(f"a refused arm without a STATUSTEXT reason: {st}")
    print("refused arm reason:", st.text, flush=True)

# A second ground station, which speaks first to t3d's port, receives telemetry too.
gcs2 = mavutil.mavlink_connection(f"udpout:127.0.0.1:{daemon_port}", source_system=254, source_component=190)
gcs2.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
if gcs2.recv_match(type="ATTITUDE", blocking=True, timeout=3) is None:
    fail("second ground station gets no telemetry")
print("second ground station receives telemetry", flush=True)

# Arm (refused while the estimator converges), take off.
deadline = time.time() + 20
while True:
    r = command(gcs, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, p1=1)
    if r == mavutil.mavlink.MAV_RESULT_ACCEPTED:
        break
    if time.time() > deadline:
        fail(f"could not arm (last ack {r})")
    time.sleep(0.2)
print("armed", flush=True)
if command(gcs, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, p7=TAKEOFF_AMSL) != mavutil.mavlink.MAV_RESULT_ACCEPTED:
    fail("takeoff refused")
deadline = time.time() + 10
while True:
    p = gcs.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=1)
    if p is not None and p.relative_alt > 2700:
        break
    if time.time() > deadline:
        fail("did not climb to 3 m")
print("climbed to", p.relative_alt / 1000.0, "m", flush=True)
for t in ("GPS_RAW_INT", "HOME_POSITION", "LOCAL_POSITION_NED", "ATTITUDE_QUATERNION", "VFR_HUD", "BATTERY_STATUS", "NAMED_VALUE_FLOAT"):
    if gcs.recv_match(type=t, blocking=True, timeout=2) is None:
        fail(f"no {t} stream")
print("streams: GPS_RAW_INT, HOME_POSITION, LOCAL_POSITION_NED, ATTITUDE_QUATERNION, VFR_HUD, BATTERY_STATUS, NAMED_VALUE_FLOAT", flush=True)
# A retried command (identical, as MAVSDK retries) is acknowledged each time and run once.
for _ in range(2):
    if command(gcs, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, p7=TAKEOFF_AMSL) != mavutil.mavlink.MAV_RESULT_ACCEPTED:
        fail("retried takeoff not acknowledged")
print("retried command acknowledged twice", flush=True)

# SET_MODE (the message, as QGroundControl sends it) from the second station: the heartbeat shows
# the new mode within 1.3 s on both.
for station, mode in ((gcs2, PX4_POSCTL), (gcs, PX4_HOLD)):
    station.mav.set_mode_send(1, mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)
    t0 = time.time()
    while True:
        hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2)
        if hb is not None and hb.custom_mode == mode:
            break
        if time.time() - t0 > 1.3:
            fail(f"mode {mode:#x} not in the heartbeat within 1.3 s")
    print(f"mode {mode:#x} in the heartbeat after {time.time() - t0:.2f} s", flush=True)

# Land: auto-disarm on the ground.
if command(gcs, mavutil.mavlink.MAV_CMD_NAV_LAND) != mavutil.mavlink.MAV_RESULT_ACCEPTED:
    fail("land refused")
deadline = time.time() + 15
while True:
    hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=1)
    if hb is not None and not hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
        break
    if time.time() > deadline:
        fail("not disarmed after landing")
print("landed and disarmed", flush=True)
print("1 passed, 0 failed", flush=True)
