"""pymavlink's MAVLink 2 signing against t3d with signing required (run by tests/tests/signing.rs).

argv: the UDP port this ground station listens on (t3d's configured peer), t3d's own port, the
key (64 hex digits). Each attacker gets its own socket. Exits non-zero with a message on failure.
"""
import sys
import time

from pymavlink import mavutil
from pymavlink.dialects.v10 import common as mav1

from common import fail, wait_ack as ack

listen_port, daemon_port, key_hex = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
KEY = bytes.fromhex(key_hex)
ARM = mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM
PREARM = mavutil.mavlink.MAV_SYS_STATUS_PREARM_CHECK

# The watcher: no key; it sees the vehicle's (signed) telemetry, as a ground station without the
# key still does, and sends nothing but its heartbeat (allowed unsigned).
watch = mavutil.mavlink_connection(f"udpin:127.0.0.1:{listen_port}", source_system=254)
if watch.wait_heartbeat(timeout=5) is None:
    fail("no heartbeat")


def armed():
    hb = watch.recv_match(type="HEARTBEAT", blocking=True, timeout=2)
    if hb is None:
        fail("heartbeats stopped")
    return bool(hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


def sys_status():
    while True:
        s = watch.recv_match(type="SYS_STATUS", blocking=True, timeout=3)
        if s is None:
            fail("no SYS_STATUS")
        return s


deadline = time.time() + 30
while not (sys_status().onboard_control_sensors_health & PREARM):
    if time.time() > deadline:
        fail("never armable")
print("armable (pre-arm bit set)", flush=True)


def client(key=None, sysid=255):
    c = mavutil.mavlink_connection(f"udpout:127.0.0.1:{daemon_port}", source_system=sysid,
                                   source_component=190)
    if key is not None:
        c.setup_signing(key, sign_outgoing=True)
    return c


def arm_cmd(c, value=1.0):
    c.mav.command_long_send(1, 1, ARM, 0, value, 0, 0, 0, 0, 0, 0)


def refused(what, c, send):
    for _ in range(3):
        send()
        r = ack(c, ARM, timeout=0.7)
        if r is not None:
            fail(f"{what}: answered {r}")
    if armed():
        fail(f"{what}: the vehicle armed")
    print(f"{what}: no answer, not armed", flush=True)


# No key.
plain = client()
refused("unsigned", plain, lambda: arm_cmd(plain))

# A wrong key.
wrong = client(bytes(32 * [0x5A]))
refused("wrong key", wrong, lambda: arm_cmd(wrong))

# MAVLink 1 (CVE-2020-10283: a v1 frame carries no signature).
v1 = mav1.MAVLink(None, srcSystem=255, srcComponent=190)
frame = v1.command_long_encode(1, 1, ARM, 0, 1.0, 0, 0, 0, 0, 0, 0).pack(v1)
refused("MAVLink 1", plain, lambda: plain.write(frame))

# A replay: an ARM signed with the right key, held back while a newer signed message goes
# first; then it is old.
right = client(KEY)
held = right.mav.command_long_encode(1, 1, ARM, 0, 1.0, 0, 0, 0, 0, 0, 0).pack(right.mav)
right.mav.param_request_read_send(1, 1, b"MPC_XY_P", -1)
p = right.recv_match(type="PARAM_VALUE", blocking=True, timeout=2)
if p is None:
    fail("the right key got no PARAM_VALUE")
print(f"right key: PARAM_VALUE {p.param_id} = {p.param_value} (signed both ways)", flush=True)
refused("replayed", right, lambda: right.write(held))

# The right key commands the vehicle.
arm_cmd(right)
r = ack(right, ARM)
if r != mavutil.mavlink.MAV_RESULT_ACCEPTED:
    fail(f"the right key: ARM answered {r}")
deadline = time.time() + 3
while not armed():
    if time.time() > deadline:
        fail("ARM accepted but not armed")
print("right key: armed", flush=True)
arm_cmd(right, 0.0)
if ack(right, ARM) != mavutil.mavlink.MAV_RESULT_ACCEPTED:
    fail("disarm refused")

# The counters of dropped frames in SYS_STATUS: total, unsigned, MAVLink 1, bad signature,
# replayed.
s = sys_status()
counts = (s.errors_comm, s.errors_count1, s.errors_count2, s.errors_count3, s.errors_count4)
print(f"SYS_STATUS dropped frames: total {counts[0]}, unsigned {counts[1]}, MAVLink 1 {counts[2]}, "
      f"bad signature {counts[3]}, replayed {counts[4]}", flush=True)
if min(counts[1:]) < 1 or counts[0] < sum(counts[1:]):
    fail(f"counters {counts}")
print("signing: right key commands, none of the others", flush=True)
