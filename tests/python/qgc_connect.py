"""QGroundControl's connection sequence and fly-view actions, emulated with pymavlink against t3d
(run by tests/tests/qgc.rs), after mavlink-clients.md section 3: AUTOPILOT_VERSION, AVAILABLE_MODES,
COMPONENT_METADATA and the metadata files over MAVLink FTP (QGC's FTPManager), the full parameter download with index
re-reads of lost values, SYSTEM_TIME, mission/fence/rally download, the gimbal manager; then a
plan upload (mission, fence, rally) read back, take-off asked before arming, DO_REPOSITION goto and
pause, the mission by SET_MODE to its end, Return, landing and auto-disarm.

argv: the UDP port this ground station listens on, t3d's port, the simulator's speed factor.
"""
import json
import math
import struct
import sys
import time

from common import R, offset
from qgc_ftp import QgcFtp, crc32
from gcs import Gcs, M, NAN, fail

listen_port, daemon_port, speed = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
PX4 = {"hold": (4 << 16) | (3 << 24), "mission": (4 << 16) | (4 << 24), "rtl": (4 << 16) | (5 << 24),
       "takeoff": (4 << 16) | (2 << 24)}


# QGroundControl sends its own heartbeat at 1 Hz.
gcs = Gcs(listen_port, heartbeat=True)
recv, command, command_int = gcs.recv, gcs.command, gcs.command_int


hb = recv("HEARTBEAT", 5)
if hb is None or hb.get_srcComponent() != 1:
    fail("no autopilot heartbeat")

# 1. AUTOPILOT_VERSION.
if command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) != M.MAV_RESULT_ACCEPTED:
    fail("REQUEST_MESSAGE(AUTOPILOT_VERSION) not accepted")
av = recv("AUTOPILOT_VERSION", 2)
need = (M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
        | M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
        | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT)
if av is None or av.capabilities & need != need:
    fail(f"capabilities {av and hex(av.capabilities)} lack {hex(need)}")
print(f"1 AUTOPILOT_VERSION: capabilities 0x{av.capabilities:x}, vendor 0x{av.vendor_id:x}", flush=True)

# 2. AVAILABLE_MODES (id 435; this pymavlink predates it, so the payload is decoded here).
if command(M.MAV_CMD_REQUEST_MESSAGE, 435, 0) != M.MAV_RESULT_ACCEPTED:
    fail("REQUEST_MESSAGE(AVAILABLE_MODES) not accepted")
modes = {}
deadline = time.time() + 2
number = None
while time.time() < deadline and (number is None or len(modes) < number):
    m = recv("UNKNOWN_435", 0.3)
    if m is None:
        continue
    payload = bytes(m.data)[10:] if bytes(m.data)[0] == 0xFD else bytes(m.data)
    payload = payload[:-2] if len(payload) > 2 else payload
    payload = payload + bytes(46 - min(len(payload), 46))
    custom, props, number, index, std = struct.unpack("<IIBBB", payload[:11])
    modes[payload[11:46].split(b"\0")[0].decode()] = custom
if number is None or len(modes) != number:
    fail(f"AVAILABLE_MODES: {len(modes)} of {number}")
for name in ["Hold", "Mission", "Return", "Land", "Takeoff", "Position", "Offboard"]:
    if name not in modes:
        fail(f"AVAILABLE_MODES lacks {name}: {sorted(modes)}")
if modes["Hold"] != PX4["hold"] or modes["Mission"] != PX4["mission"]:
    fail("AVAILABLE_MODES custom_mode not PX4-encoded")
print(f"2 AVAILABLE_MODES: {number} modes, PX4 custom modes", flush=True)

# 3. Component information (RequestMetaDataTypeStateMachine): REQUEST_MESSAGE(COMPONENT_METADATA)
# gives the general metadata file's MAVLink FTP address and CRC (this pymavlink predates the
# message: decoded here); QGC downloads it by FTP (FTPManager), checks it, and downloads the
# parameter metadata file it names.
if command(M.MAV_CMD_REQUEST_MESSAGE, 397) != M.MAV_RESULT_ACCEPTED:
    fail("REQUEST_MESSAGE(COMPONENT_METADATA) not accepted")
cm = recv("UNKNOWN_397", 2)
if cm is None:
    fail("no COMPONENT_METADATA")
raw = bytes(cm.data)
payload = raw[10:10 + raw[1]] if raw[0] == 0xFD else raw
payload = payload + bytes(108 - min(len(payload), 108))
_, general_crc = struct.unpack("<II", payload[:8])
uri = payload[8:108].split(b"\0")[0].decode()
if not uri.startswith("mftp://[;comp=1]"):
    fail(f"COMPONENT_METADATA uri {uri!r}")
ftp = QgcFtp(gcs)
general, n_general = ftp.download(uri[len("mftp://[;comp=1]"):])
if crc32(general) != general_crc:
    fail(f"general metadata CRC {crc32(general):#x}, announced {general_crc:#x}")
types = {t["type"]: t for t in json.loads(general)["metadataTypes"]}
if 1 not in types:
    fail(f"no parameter metadata in {types}")
param_uri = types[1]["uri"]
param_json, n_params = ftp.download(param_uri[len("mftp://[;comp=1]"):])
if crc32(param_json) != types[1]["fileCrc"]:
    fail("parameter metadata CRC does not match the general file's")
meta = {p["name"]: p for p in json.loads(param_json)["parameters"]}
# FTPManager's directory listing (entry offsets until the EOF NAK of the expected number).
listing = ftp.list_directory("/component")
if sorted(listing) != sorted([f"Fgeneral.json\t{len(general)}", f"Fparameters.json\t{len(param_json)}"]):
    fail(f"/component lists {listing}")
root = ftp.list_directory("/")
if "Dcomponent" not in root:
    fail(f"/ lists {root}")
print(f"3 COMPONENT_METADATA: {uri}; general metadata {len(general)} B in {n_general} requests, "
      f"parameter metadata {len(param_json)} B ({len(meta)} parameters) in {n_params} requests, "
      f"CRCs match; / lists {root}, /component {listing}", flush=True)

# 4. Parameters: the list (target component 0), every third value "lost" and re-read by index.
gcs.mav.param_request_list_send(1, 0)
got, count, seen = {}, None, 0
deadline = time.time() + 3
while time.time() < deadline and (count is None or seen < count):
    p = recv("PARAM_VALUE", 0.3)
    if p is None:
        continue
    count = p.param_count
    seen += 1
    if seen % 3 != 0:
        got[p.param_index] = p
missing = [i for i in range(count or 0) if i not in got]
for i in missing:
    gcs.mav.param_request_read_send(1, 1, b"", i)
    p = recv("PARAM_VALUE", 1)
    if p is None or p.param_index != i:
        fail(f"re-read of index {i}: {p}")
    got[i] = p
names = {p.param_id for p in got.values()}
if count is None or len(got) != count:
    fail(f"parameters: {len(got)} of {count}")
for n in ["SYS_AUTOSTART", "CAL_GYRO0_ID", "CAL_ACC0_ID", "CAL_MAG0_ID", "SYS_HAS_MAG", "COM_RC_IN_MODE",
          "MIS_TAKEOFF_ALT", "RTL_RETURN_ALT", "SYS_HITL"]:
    if n not in names:
        fail(f"parameter {n} missing (QGroundControl reports it)")
print(f"4 parameters: {count}, {len(missing)} re-read by index", flush=True)
# The parameter editor: every parameter has its metadata (description, range, default; the T3_*
# ones too), and the defaults are the values of an untouched vehicle.
undescribed = [n for n in names if n not in meta or not meta[n].get("shortDesc")]
if undescribed:
    fail(f"parameters without metadata: {sorted(undescribed)}")
for p in got.values():
    m = meta[p.param_id]
    if not ("min" in m and "max" in m and "default" in m and m["type"] in ("Float", "Int32")):
        fail(f"metadata of {p.param_id}: {m}")
    value = p.param_value
    if m["type"] == "Int32":
        value = struct.unpack("<i", struct.pack("<f", p.param_value))[0]
    if not m["min"] - 1e-6 <= value <= m["max"] + 1e-6:
        fail(f"{p.param_id} = {value} outside its metadata's [{m['min']}, {m['max']}]")
t3 = sorted(n for n in meta if n.startswith("T3_"))
print(f"4 parameter metadata: all {len(names)} described, each value within its range; "
      f"{len(t3)} T3_*, e.g. {t3[0]}: {meta[t3[0]]['shortDesc']!r} [{meta[t3[0]]['min']}, "
      f"{meta[t3[0]]['max']}] {meta[t3[0]].get('units', '')}", flush=True)
for _ in range(2):
    gcs.mav.system_time_send(int(time.time() * 1e6), 0)

# 5-7. Mission, fence and rally download (empty lists).
def download(mtype):
    gcs.mav.mission_request_list_send(1, 1, mtype)
    c = recv("MISSION_COUNT", 1.5)
    if c is None or c.mission_type != mtype:
        fail(f"no MISSION_COUNT for type {mtype}")
    items = []
    for seq in range(c.count):
        gcs.mav.mission_request_int_send(1, 1, seq, mtype)
        it = recv("MISSION_ITEM_INT", 1)
        if it is None or it.seq != seq:
            fail(f"item {seq} of type {mtype}: {it}")
        items.append(it)
    gcs.mav.mission_ack_send(1, 1, M.MAV_MISSION_ACCEPTED, mtype)
    return items


for t in (0, 1, 2):
    download(t)
print("5-7 mission, fence and rally downloaded", flush=True)

# 8. The gimbal manager (the fuselage).
if command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_GIMBAL_MANAGER_INFORMATION) != M.MAV_RESULT_ACCEPTED:
    fail("gimbal manager information not accepted")
gi = recv("GIMBAL_MANAGER_INFORMATION", 1)
if gi is None or gi.gimbal_device_id != 1 or gi.pitch_min >= 0 or gi.pitch_max <= 0:
    fail(f"GIMBAL_MANAGER_INFORMATION {gi}")
for mid in (M.MAVLINK_MSG_ID_GIMBAL_MANAGER_STATUS, M.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS):
    if command(M.MAV_CMD_SET_MESSAGE_INTERVAL, mid, 0) != M.MAV_RESULT_ACCEPTED:
        fail(f"SET_MESSAGE_INTERVAL({mid}, default) refused")
if recv("GIMBAL_MANAGER_STATUS", 3) is None or recv("GIMBAL_DEVICE_ATTITUDE_STATUS", 1) is None:
    fail("gimbal status messages missing")
print("8 gimbal: manager information (pitch %.0f..%.0f deg), status, device attitude"
      % (math.degrees(gi.pitch_min), math.degrees(gi.pitch_max)), flush=True)

# The plan: two waypoints, a fence polygon, a rally point; uploaded as QGC does, read back.
home = None
command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION)
home = recv("HOME_POSITION", 2)
if home is None:
    fail("no HOME_POSITION")
lat0, lon0, amsl0 = home.latitude * 1e-7, home.longitude * 1e-7, home.altitude * 1e-3


def item(seq, cmd, frame, p, lat, lon, alt, mtype):
    return (seq, frame, cmd, p, int(round(lat * 1e7)), int(round(lon * 1e7)), alt, mtype)


def upload(items, mtype):
    gcs.mav.mission_count_send(1, 1, len(items), mtype)
    sent = 0
    deadline = time.time() + 5
    while time.time() < deadline:
        m = recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], 0.5)
        if m is None:
            continue
        if m.get_type() == "MISSION_ACK":
            return m.type
        seq, frame, cmd, p, x, y, z, t = items[m.seq]
        gcs.mav.mission_item_int_send(1, 1, seq, frame, cmd, 0, 1, p[0], p[1], p[2], p[3], x, y, z, t)
        sent += 1
    fail(f"upload of type {mtype} not acknowledged")


wp1, wp2 = offset(lat0, lon0, 12, 0), offset(lat0, lon0, 12, 12)
mission = [item(0, M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, [0, 1, 0, NAN], *wp1, 4.0, 0),
           item(1, M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, [0, 1, 0, NAN], *wp2, 4.0, 0)]
corners = [offset(lat0, lon0, n, e) for n, e in [(-50, -50), (50, -50), (50, 50), (-50, 50)]]
fence = [item(i, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, M.MAV_FRAME_GLOBAL, [4, 0, 0, 0], la, lo, 0.0, 1)
         for i, (la, lo) in enumerate(corners)]
rally = [item(0, M.MAV_CMD_NAV_RALLY_POINT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, [0, 0, 0, 0], *offset(lat0, lon0, -5, 5), 3.0, 2)]
for lst, t in ((mission, 0), (fence, 1), (rally, 2)):
    r = upload(lst, t)
    if r != M.MAV_MISSION_ACCEPTED:
        fail(f"upload of type {t}: {r}")
    back = download(t)
    if [(b.command, b.frame, b.x, b.y) for b in back] != [(i[2], i[1], i[4], i[5]) for i in lst]:
        fail(f"type {t} read back differs")
print("plan: mission (2), fence (4 vertices), rally (1) uploaded and read back", flush=True)

# Take-off asked before arming (QGC arms after the ACK), to 3 m above home (AMSL in param 7).
r = command(M.MAV_CMD_NAV_TAKEOFF, -1, 0, 0, NAN, NAN, NAN, amsl0 + 3.0)
if r != M.MAV_RESULT_ACCEPTED:
    fail(f"takeoff while disarmed: {r}")
if command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) != M.MAV_RESULT_ACCEPTED:
    fail("arm refused")


def position():
    return recv("GLOBAL_POSITION_INT", 1)


def wait(pred, timeout, what):
    """Until `pred` holds. `timeout` is wall time at the simulator's speed: it is measured on the
    vehicle's clock (timeout x speed s of simulated time), so a loaded machine that runs the
    simulator slower gives the flight as long; a wall cap of ten times it for a stopped one."""
    t0 = gcs.vehicle_time()
    wall_deadline = time.time() + 10 * timeout + 30
    while time.time() < wall_deadline:
        v = pred()
        if v:
            return v
        now = gcs.vehicle_time()
        if t0 is None:
            t0 = now
        elif now is not None and now - t0 > timeout * speed:
            break
    fail("timed out: " + what)


wait(lambda: (lambda p: p is not None and p.relative_alt > 2700)(position()), 30 / speed + 10, "3 m")
print("take-off before arming: climbed to 3 m", flush=True)

# Goto (DO_REPOSITION, COMMAND_INT, frame GLOBAL, AMSL), then pause.
glat, glon = offset(lat0, lon0, 8, -6)
r = command_int(M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL, -1, 1, 0, NAN,
                int(round(glat * 1e7)), int(round(glon * 1e7)), amsl0 + 3.0)
if r != M.MAV_RESULT_ACCEPTED:
    fail(f"DO_REPOSITION: {r}")


def near_goal():
    p = position()
    if p is None:
        return False
    n = math.radians(p.lat * 1e-7 - glat) * R
    e = math.radians(p.lon * 1e-7 - glon) * R * math.cos(math.radians(glat))
    return math.hypot(n, e) < 0.5


wait(near_goal, 40 / speed + 10, "goto arrival")
r = command_int(M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL, -1, 1, 0, NAN, 0x7FFFFFFF, 0x7FFFFFFF, NAN)
if r != M.MAV_RESULT_ACCEPTED:
    fail(f"pause: {r}")
print("goto: arrived within 0.5 m; pause accepted", flush=True)

# The mission by SET_MODE (heartbeat within 1.3 s), to MISSION_STATE_COMPLETE.
gcs.mav.set_mode_send(1, 157, PX4["mission"])
t0 = time.time()
reached = set()


def mission_heartbeat():
    # The heartbeat comes on its 1 Hz schedule (as PX4's); the vehicle flies meanwhile, so what
    # it reaches in that second is kept, not dropped while waiting.
    m = recv(["HEARTBEAT", "MISSION_ITEM_REACHED"], 1.3)
    if m is not None and m.get_type() == "MISSION_ITEM_REACHED":
        reached.add(m.seq)
        return False
    return m is not None and m.get_srcComponent() == 1 and m.custom_mode == PX4["mission"]


wait(mission_heartbeat, 1.3, "Mission in the heartbeat")
print("SET_MODE Mission in the heartbeat after %.2f s" % (time.time() - t0), flush=True)


def complete():
    m = recv(["MISSION_ITEM_REACHED", "MISSION_CURRENT"], 1)
    if m is None:
        return False
    if m.get_type() == "MISSION_ITEM_REACHED":
        reached.add(m.seq)
        return False
    return m.mission_state == M.MISSION_STATE_COMPLETE and reached == {0, 1}


wait(complete, 80 / speed + 10, "mission complete")
print("mission: items 0 and 1 reached, MISSION_STATE_COMPLETE", flush=True)

# Return (SET_MODE), land at home, auto-disarm.
gcs.mav.set_mode_send(1, 157, PX4["rtl"])
wait(lambda: (lambda h: h is not None and h.get_srcComponent() == 1 and h.custom_mode == PX4["rtl"])(recv("HEARTBEAT", 1.3)),
     1.3, "Return in the heartbeat")
wait(lambda: (lambda h: h is not None and h.get_srcComponent() == 1
              and not h.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)(recv("HEARTBEAT", 1.5)), 120 / speed + 20, "disarm")
p = position()
d = math.hypot(math.radians(p.lat * 1e-7 - lat0) * R, math.radians(p.lon * 1e-7 - lon0) * R * math.cos(math.radians(lat0)))
if d > 1.5:
    fail(f"returned {d:.2f} m from home")
print("return: landed %.2f m from home and disarmed" % d, flush=True)
print("1 passed, 0 failed", flush=True)
