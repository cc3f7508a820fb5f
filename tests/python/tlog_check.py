"""Reads a t3d telemetry log with pymavlink (run by tests/tests/tlog.rs).

argv: the .tlog file. Prints `records N` and what it found; exits non-zero on failure.
"""
import collections
import sys
import time

from pymavlink import mavutil

from common import fail

log = mavutil.mavlink_connection(sys.argv[1])
count = 0
seen = collections.Counter()
last_t = 0.0
first_t = None
while True:
    m = log.recv_msg()
    if m is None:
        break
    count += 1
    t = m._timestamp
    if first_t is None:
        first_t = t
    if t < last_t:
        fail(f"time goes back at record {count}: {t} < {last_t}")
    last_t = t
    seen[(m.get_type(), m.get_srcSystem())] += 1

print(f"records {count}", flush=True)
print(sorted(seen.items()), flush=True)
now = time.time()
if first_t is None or not (now - 3600 < first_t <= last_t <= now + 1):
    fail(f"timestamps {first_t}..{last_t} are not the last hour's (now {now})")
# Sent by the vehicle (system 1) and received from the ground stations (254, 255).
for want in [("HEARTBEAT", 1), ("HEARTBEAT", 254), ("COMMAND_LONG", 255), ("COMMAND_ACK", 1),
             ("GLOBAL_POSITION_INT", 1), ("PARAM_SET", 255), ("PARAM_VALUE", 1)]:
    if seen[want] == 0:
        fail(f"no {want[0]} from system {want[1]} in the log")
# (Messages newer than pymavlink's dialect, e.g. CURRENT_MODE, read as UNKNOWN_<id>: fine.)
if seen[("BAD_DATA", 0)] > 0:
    fail(f"{seen[('BAD_DATA', 0)]} records pymavlink could not read")
print(f"tlog: {count} records over {last_t - first_t:.1f} s, both directions", flush=True)
