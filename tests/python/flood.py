"""Floods t3d's UDP port with random and mutated-valid MAVLink (run by tests/tests/soak.rs).

argv: t3d's port, seconds, frames per second. A second process, as a hostile or broken peer
would be: system ids 100-199, never targeting system 1 (the flight must go on), a mix of
  - random bytes,
  - frames of the dialect's messages with random payloads and the right CRC (so they reach the
    handlers and the router), to systems other than ours,
  - those frames with a byte flipped (a bad CRC) or cut short,
  - MAVLink 1 frames.
Prints what it sent.
"""
import random
import signal
import socket
import sys
import time

from pymavlink import mavutil
from pymavlink.generator.mavcrc import x25crc

port, seconds, rate = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
rng = random.Random(7)
sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
dest = ("127.0.0.1", port)
mav = mavutil.mavlink
# Messages whose payload has no target (telemetry a vehicle hears from others).
def target_field(m):
    return next((f for f in ("target_system", "target") if f in m.fieldnames), None)


untargeted = [m for m in mav.mavlink_map.values() if target_field(m) is None and m.id < 256]
targeted = [m for m in mav.mavlink_map.values() if target_field(m) is not None and m.id != 256]


def frame_v2(msgid, sysid, payload, seq):
    cls = mav.mavlink_map[msgid]
    hdr = bytes([0xFD, len(payload), 0, 0, seq & 0xFF, sysid, rng.randrange(256)]) + msgid.to_bytes(3, "little")
    crc = x25crc(hdr[1:] + payload)
    crc.accumulate(bytes([cls.crc_extra]))
    return hdr + payload + crc.crc.to_bytes(2, "little")


def targeted_frame(seq):
    cls = rng.choice(targeted)
    # A random payload, with the target system set to one that is not ours.
    # Where the target lies: pymavlink packs in wire order; find its offset.
    field = target_field(cls)
    off = 0
    for name in cls.ordered_fieldnames:
        i = cls.fieldnames.index(name)
        t = cls.fieldtypes[i]
        n = {"uint64_t": 8, "int64_t": 8, "double": 8, "uint32_t": 4, "int32_t": 4, "float": 4,
             "uint16_t": 2, "int16_t": 2}.get(t, 1) * max(1, cls.array_lengths[i])
        if name == field:
            break
        off += n
    # Long enough to hold the target (a truncated payload reads zeros: broadcast).
    payload = bytearray(rng.randbytes(rng.randrange(off + 1, max(off + 2, 64))))
    payload[off] = rng.choice([2, 3, 42, 200])  # never ours (1), never broadcast (0)
    return frame_v2(cls.id, rng.randrange(100, 200), bytes(payload), seq)


def untargeted_frame(seq):
    cls = rng.choice(untargeted)
    return frame_v2(cls.id, rng.randrange(100, 200), rng.randbytes(rng.randrange(0, 80)), seq)


sent = {"random": 0, "valid": 0, "flipped": 0, "cut": 0, "v1": 0}
start = time.time()


def report(*_):
    print(f"flood: {sum(sent.values())} datagrams in {time.time() - start:.1f} s: {sent}", flush=True)
    sys.exit(0)


signal.signal(signal.SIGTERM, report)
seq = 0
next_t = start
while time.time() - start < seconds:
    kind = rng.choice(["random", "valid", "valid", "flipped", "cut", "v1"])
    seq += 1
    if kind == "random":
        data = rng.randbytes(rng.randrange(1, 300))
    elif kind == "v1":
        data = bytes([0xFE, 9, seq & 0xFF, 150, 1, 0]) + rng.randbytes(11)
    else:
        data = bytearray(targeted_frame(seq) if rng.random() < 0.5 else untargeted_frame(seq))
        if kind == "flipped":
            i = rng.randrange(len(data))
            data[i] ^= 1 << rng.randrange(8)
        elif kind == "cut":
            data = data[: rng.randrange(1, len(data))]
        data = bytes(data)
    sock.sendto(data, dest)
    sent[kind] += 1
    next_t += 1.0 / rate
    delay = next_t - time.time()
    if delay > 0:
        time.sleep(delay)
report()
