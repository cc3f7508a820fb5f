"""Hostile and malformed input against a hovering t3d (run by tests/tests/bad_input.rs): garbage,
truncated frames, bad CRCs, unknown message ids, oversized lengths, messages for other systems,
out-of-range parameters and command arguments, a mission upload abandoned halfway. Each gets
the NACK the protocol asks for, or silence; nothing panics and the vehicle keeps hovering.

argv: the UDP port this ground station listens on, t3d's port, the simulator's speed factor.
"""
import random
import struct
import sys
import time

from gcs import Gcs, M, NAN, fail

listen_port, daemon_port, speed = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
rng = random.Random(7)
gcs = Gcs(listen_port)
recv, drain = gcs.recv, gcs.drain


def command(cmd, *p, target=(1, 1), timeout=1.0):
    return gcs.command(cmd, *p, target=target, timeout=timeout)


def rel_alt():
    p = recv("GLOBAL_POSITION_INT", 1)
    return None if p is None else p.relative_alt / 1000.0


if recv("HEARTBEAT", 5) is None:
    fail("no heartbeat")
deadline = time.time() + 30
while time.time() < deadline:
    s = recv("SYS_STATUS", 1)
    if s is not None and s.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK:
        break
else:
    fail("never armable")
gcs.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 3.0, M.MAV_PARAM_TYPE_REAL32)
if recv("PARAM_VALUE", 1) is None:
    fail("MIS_TAKEOFF_ALT not set")
if command(M.MAV_CMD_NAV_TAKEOFF, NAN, NAN, NAN, NAN, NAN, NAN, NAN) != M.MAV_RESULT_ACCEPTED:
    fail("takeoff")
if command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) != M.MAV_RESULT_ACCEPTED:
    fail("arm")
deadline = time.time() + 40 / speed + 10
while time.time() < deadline:
    a = rel_alt()
    if a is not None and a > 2.8:
        break
else:
    fail("no climb")
deadline = time.time() + 8 / speed
while time.time() < deadline:
    drain()
    time.sleep(0.02)
alt0 = rel_alt()
print(f"hovering at {alt0:.2f} m", flush=True)

# A valid frame to mangle: a PARAM_REQUEST_READ of MPC_XY_P.
good = gcs.mav.param_request_read_encode(1, 1, b"MPC_XY_P", -1).pack(gcs.mav)
sent = 0
for _ in range(200):
    gcs.write(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))))
    sent += 1
for cut in range(1, len(good)):
    gcs.write(good[:cut])
    sent += 1
bad_crc = bytearray(good)
bad_crc[-1] ^= 0xFF
gcs.write(bytes(bad_crc))
# An unknown message id (9999) with a random CRC, and a frame whose length runs past the datagram.
unknown = bytes([0xFD, 4, 0, 0, 0, 255, 190, 0x0F, 0x27, 0x00, 1, 2, 3, 4, 0x12, 0x34])
gcs.write(unknown)
gcs.write(bytes([0xFD, 255, 0, 0, 0, 255, 190, 20, 0, 0]) + bytes(10))
# MAVLink 1 framing of garbage and a start byte at the very end.
gcs.write(bytes([0xFE, 9, 0, 255, 190, 0]) + bytes(3) + bytes([0xFD]))
sent += 4
print(f"garbage: {sent} malformed datagrams sent", flush=True)

# Messages for another system: silence, and nothing happens.
if command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196, target=(7, 1)) is not None:
    fail("answered a command for system 7")
if command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196, target=(1, 42)) is not None:
    fail("answered a command for component 42")
gcs.mav.param_set_send(9, 1, b"MPC_XY_P", 0.1, M.MAV_PARAM_TYPE_REAL32)
gcs.mav.set_mode_send(9, 157, 0)
print("other targets: silence", flush=True)

# Parameters out of range, NaN, the wrong type, unknown: refused, the standing value re-sent.
for name, value, ptype in [(b"MPC_XY_P", 1e9, M.MAV_PARAM_TYPE_REAL32), (b"MPC_XY_P", NAN, M.MAV_PARAM_TYPE_REAL32),
                           (b"MPC_XY_P", 2.0, M.MAV_PARAM_TYPE_INT32), (b"SYS_AUTOSTART", struct.unpack("<f", struct.pack("<i", 1))[0], M.MAV_PARAM_TYPE_INT32)]:
    gcs.mav.param_set_send(1, 1, name, value, ptype)
    deadline = time.time() + 1
    got = None
    while time.time() < deadline:
        m = recv(["PARAM_VALUE", "PARAM_ERROR"], 0.2)
        if m is not None and m.get_type() == "PARAM_VALUE" and m.param_id == name.decode():
            got = m
            break
    if got is None:
        fail(f"no standing value after refusing {name} = {value}")
    if name == b"MPC_XY_P" and abs(got.param_value - 1.5) > 1e-6:
        fail(f"MPC_XY_P changed to {got.param_value}")
gcs.mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)
# pymavlink 2.4.49 predates PARAM_ERROR (345): it shows as UNKNOWN_345.
e = recv(["PARAM_ERROR", "UNKNOWN_345"], 1)
if e is None:
    fail("unknown parameter: no PARAM_ERROR")
if e.get_type() == "UNKNOWN_345":
    payload = bytes(e.data)[10:]
    if b"NO_SUCH_PARAM" not in payload:
        fail(f"PARAM_ERROR about another parameter: {payload}")
print("parameters: out of range, NaN, wrong type, read-only refused; unknown -> PARAM_ERROR", flush=True)

# Command arguments.
cases = [
    ("takeoff to 1e6 m AMSL", (M.MAV_CMD_NAV_TAKEOFF, NAN, NAN, NAN, NAN, NAN, NAN, 1e6), M.MAV_RESULT_DENIED),
    ("DO_SET_MODE NaN", (M.MAV_CMD_DO_SET_MODE, 1, NAN, NAN), M.MAV_RESULT_DENIED),
    ("DO_SET_MODE 99/0", (M.MAV_CMD_DO_SET_MODE, 1, 99, 0), M.MAV_RESULT_DENIED),
    ("SET_MESSAGE_INTERVAL NaN", (M.MAV_CMD_SET_MESSAGE_INTERVAL, 30, NAN), M.MAV_RESULT_DENIED),
    ("SET_MESSAGE_INTERVAL unknown id", (M.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1000), M.MAV_RESULT_UNSUPPORTED),
    ("DO_CHANGE_SPEED 1000", (M.MAV_CMD_DO_CHANGE_SPEED, 1, 1000.0, -1), M.MAV_RESULT_DENIED),
    ("DO_SET_MISSION_CURRENT 500", (M.MAV_CMD_DO_SET_MISSION_CURRENT, 500), M.MAV_RESULT_DENIED),
    ("DO_SET_STANDARD_MODE 77", (262, 77), M.MAV_RESULT_DENIED),
    ("REQUEST_MESSAGE 9999", (M.MAV_CMD_REQUEST_MESSAGE, 9999), M.MAV_RESULT_UNSUPPORTED),
    ("REQUEST_MESSAGE NaN", (M.MAV_CMD_REQUEST_MESSAGE, NAN), M.MAV_RESULT_UNSUPPORTED),
    ("MAV_CMD_USER_1", (M.MAV_CMD_USER_1, 1), M.MAV_RESULT_UNSUPPORTED),
    ("a command id no dialect has (45000)", (45000, 1), M.MAV_RESULT_UNSUPPORTED),
    ("gimbal device 5", (M.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, -2, -2, -1, -1, NAN, NAN, 5), M.MAV_RESULT_DENIED),
    ("disarm in the air", (M.MAV_CMD_COMPONENT_ARM_DISARM, 0), M.MAV_RESULT_DENIED),
]
for what, args, want in cases:
    r = command(*args)
    if r != want:
        fail(f"{what}: {r}, expected {want}")
print(f"command arguments: {len(cases)} refused with the right result", flush=True)

# A mission upload abandoned after 2 of 5 items: re-requested, then cancelled; the old list stays.
gcs.mav.mission_count_send(1, 1, 0, 0)
recv("MISSION_ACK", 1)
gcs.mav.mission_count_send(1, 1, 5, 0)
served = 0
requests = []
deadline = time.time() + 6
result = None
while time.time() < deadline:
    m = recv(["MISSION_REQUEST_INT", "MISSION_ACK"], 0.5)
    if m is None:
        continue
    if m.get_type() == "MISSION_ACK":
        result = m.type
        break
    requests.append(m.seq)
    if served < 2 and m.seq == served:
        gcs.mav.mission_item_int_send(1, 1, m.seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT,
                                      0, 1, 0, 1, 0, NAN, 473977420, 85455940, 5.0, 0)
        served += 1
if result != M.MAV_MISSION_OPERATION_CANCELLED:
    fail(f"abandoned upload ended with {result}, requests {requests}")
repeats = requests.count(2)
gcs.mav.mission_request_list_send(1, 1, 0)
c = recv("MISSION_COUNT", 1)
if c is None or c.count != 0:
    fail(f"the old (empty) mission did not stay: {c}")
print(f"abandoned upload: item 2 requested {repeats} times, then OPERATION_CANCELLED; old mission kept", flush=True)

# Still flying, still answering.
deadline = time.time() + 1.0
while time.time() < deadline:
    drain()
    time.sleep(0.02)
alt1 = rel_alt()
hb = recv("HEARTBEAT", 2)
if hb is None or not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED:
    fail("no longer armed")
if alt1 is None or abs(alt1 - alt0) > 0.3:
    fail(f"altitude {alt0:.2f} -> {alt1}")
if command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) != M.MAV_RESULT_ACCEPTED:
    fail("no longer answering")
print(f"still hovering: {alt0:.2f} -> {alt1:.2f} m, armed, answering", flush=True)
if command(M.MAV_CMD_NAV_LAND) != M.MAV_RESULT_ACCEPTED:
    fail("land")
deadline = time.time() + 60 / speed + 10
while time.time() < deadline:
    hb = recv("HEARTBEAT", 1.5)
    if hb is not None and hb.get_srcComponent() == 1 and not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED:
        break
else:
    fail("no auto-disarm")
print("landed and disarmed", flush=True)
print("1 passed, 0 failed", flush=True)
