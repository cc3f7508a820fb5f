"""A pymavlink ground station for the test scripts: MAVLink 2 with the common dialect (as
QGroundControl speaks it), system 255 / component 190, listening where t3d sends.

It reads what queued up before each command (a socket left unread drops what arrives when its
buffer is full — an ACK among it), and can send its own heartbeat at 1 Hz while it waits, as
QGroundControl does."""
import os
import time

os.environ["MAVLINK20"] = "1"
os.environ["MAVLINK_DIALECT"] = "common"
from pymavlink import mavutil  # noqa: E402

from common import fail  # noqa: E402,F401 (the scripts import it from here)

M = mavutil.mavlink
NAN = float("nan")


class Gcs:
    def __init__(self, listen_port, heartbeat=False):
        self.m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{listen_port}", source_system=255,
                                            source_component=190)
        self.mav = self.m.mav
        self.heartbeat = heartbeat
        self.last_hb = 0.0

    def tick(self):
        if self.heartbeat and time.time() - self.last_hb > 1.0:
            self.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
            self.last_hb = time.time()

    def recv(self, types, timeout):
        deadline = time.time() + timeout
        while time.time() < deadline:
            self.tick()
            m = self.m.recv_match(type=types, blocking=True, timeout=0.1)
            if m is not None:
                return m
        return None

    def vehicle_time(self):
        """The vehicle's clock as last heard (ATTITUDE's time_boot_ms: simulated time), s."""
        a = self.m.messages.get("ATTITUDE")
        return a.time_boot_ms / 1000.0 if a is not None else None

    def drain(self):
        while self.m.recv_match(blocking=False) is not None:
            pass

    def write(self, data):
        self.m.write(data)

    def command(self, cmd, *p, target=(1, 1), timeout=1.5):
        """COMMAND_LONG; the result of its ACK, or None."""
        self.drain()
        p = list(p) + [NAN] * (7 - len(p))
        self.mav.command_long_send(target[0], target[1], cmd, 0, *p)
        return self._ack(cmd, timeout)

    def command_int(self, cmd, frame, p1, p2, p3, p4, x, y, z, timeout=1.5):
        self.drain()
        self.mav.command_int_send(1, 1, frame, cmd, 0, 0, p1, p2, p3, p4, x, y, z)
        return self._ack(cmd, timeout)

    def _ack(self, cmd, timeout):
        deadline = time.time() + timeout
        while time.time() < deadline:
            ack = self.recv("COMMAND_ACK", 0.1)
            if ack is not None and ack.command == cmd:
                return ack.result
        return None
