"""What the test scripts share: a failure that ends the script with a message, waiting on an
async condition or a COMMAND_ACK, and flat-earth offsets and distances (fine within a
kilometre)."""
import asyncio
import math
import sys
import time

R = 6378137.0


def fail(msg):
    print("FAIL:", msg, flush=True)
    sys.exit(1)


async def wait_for(pred, timeout, what):
    """Polls the async predicate every 0.1 s until it gives something truthy, which it returns."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = await pred()
        if v:
            return v
        await asyncio.sleep(0.1)
    fail("timed out waiting for " + what)


def wait_ack(conn, cmd, timeout=1.5):
    """The result of the COMMAND_ACK for `cmd` on a pymavlink connection, or None."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
        if ack is not None and ack.command == cmd:
            return ack.result
    return None


def offset(lat, lon, north, east):
    """Latitude and longitude `north` and `east` metres away."""
    return (lat + math.degrees(north / R),
            lon + math.degrees(east / (R * math.cos(math.radians(lat)))))


def distance(lat1, lon1, lat2, lon2):
    """Horizontal distance, m."""
    n = math.radians(lat2 - lat1) * R
    e = math.radians(lon2 - lon1) * R * math.cos(math.radians(lat1))
    return math.hypot(n, e)
