"""QGroundControl's MAVLink FTP client (src/Vehicle/FTPManager.cc), message for message, over a
`gcs.Gcs`: each request's sequence number is the last reply's, and a reply is taken only with the
sequence number expected; a download is OpenFileRO (the path without its NUL, as QGC's strnlen
sizes it), burst reads (a new burst from the offset reached when one ends with burst_complete),
ReadFile for the holes a lost packet leaves, until the EOF NAK of the expected number, then
ResetSessions; a listing asks from the entry count reached until the EOF NAK."""
import struct
import time

from gcs import M, fail

ACK, NAK = 128, 129
OPEN_RO, READ, BURST, LIST, RESET, CRC32 = 4, 5, 15, 3, 2, 14
EOF = 6


class QgcFtp:
    def __init__(self, gcs, comp=1):
        self.gcs, self.comp = gcs, comp
        self.expected = 0  # QGC's _expectedIncomingSeqNumber
        self.sent = 0      # requests sent (for the figures)

    def _send(self, opcode, session=0, offset=0, size=0, data=b"", retry=False):
        seq = self.expected if not retry else (self.expected - 2) & 0xFFFF
        # QGC's _sendRequestExpectAck: the request carries the expected number, the reply one more.
        payload = struct.pack("<HBBBBBBI", seq, session, opcode, size, 0, 0, 0, offset)
        payload += data + bytes(239 - len(data))
        self.gcs.mav.file_transfer_protocol_send(0, 1, self.comp, list(payload))
        self.expected = (seq + 1) & 0xFFFF
        self.sent += 1

    def _recv(self, timeout=1.0):
        m = self.gcs.recv("FILE_TRANSFER_PROTOCOL", timeout)
        if m is None:
            return None
        if m.target_system != 255:
            fail(f"FTP reply for system {m.target_system}")
        b = bytes(m.payload)
        seq, session, opcode, size, req_opcode, burst_complete, _, offset = struct.unpack("<HBBBBBBI", b[:12])
        return dict(seq=seq, session=session, opcode=opcode, size=size, req=req_opcode,
                    burst_complete=burst_complete, offset=offset, data=b[12:12 + size])

    def _expect(self, req_opcode, timeout=1.0):
        """The reply to the request just sent: QGC drops any other (old numbers, other opcodes)."""
        deadline = time.time() + timeout
        while time.time() < deadline:
            r = self._recv(0.2)
            if r is None or r["req"] != req_opcode or r["seq"] != self.expected:
                continue
            return r
        return None

    def list_directory(self, path):
        entries, offset = [], 0
        while True:
            self._send(LIST, offset=offset, size=len(path), data=path.encode())
            r = self._expect(LIST)
            if r is None:
                fail(f"list {path}: no reply at entry {offset}")
            if r["opcode"] == NAK:
                if r["data"][0] == EOF:
                    return entries
                fail(f"list {path}: NAK {r['data'][0]}")
            for e in r["data"].split(b"\0"):
                if e:
                    entries.append(e.decode())
                    offset += 1

    def download(self, path):
        """The file's bytes and the number of requests sent."""
        self.sent = 0
        self._send(OPEN_RO, size=len(path), data=path.encode())
        r = self._expect(OPEN_RO)
        if r is None or r["opcode"] != ACK or r["size"] != 4:
            fail(f"open {path}: {r}")
        session, size = r["session"], struct.unpack("<I", r["data"][:4])[0]
        buf, expected_offset, missing = bytearray(size), 0, []
        self._send(BURST, session=session, offset=0, size=239)
        deadline = time.time() + 30
        while True:
            if time.time() > deadline:
                fail(f"download {path}: no end")
            r = self._recv(1.0)
            if r is None:
                fail(f"download {path}: burst timed out at {expected_offset}")
            if r["req"] != BURST or r["session"] != session:
                continue
            if r["opcode"] == ACK:
                if r["seq"] < self.expected:
                    continue
                if r["offset"] > expected_offset:
                    missing.append((expected_offset, r["offset"] - expected_offset))
                elif r["offset"] < expected_offset:
                    continue
                buf[r["offset"]:r["offset"] + r["size"]] = r["data"]
                expected_offset = r["offset"] + r["size"]
                if r["burst_complete"]:
                    self.expected = r["seq"]
                    self._send(BURST, session=session, offset=expected_offset, size=239)
                else:
                    self.expected = (r["seq"] + 1) & 0xFFFF
            else:
                if r["data"][0] != EOF:
                    fail(f"download {path}: NAK {r['data'][0]}")
                if r["seq"] != self.expected:
                    self.expected = r["seq"]
                    self._send(BURST, session=session, offset=expected_offset, size=239)
                    continue
                break
        if expected_offset < size:
            missing.append((expected_offset, size - expected_offset))
        # Fill the holes with ReadFile.
        for off, n in missing:
            while n > 0:
                self._send(READ, session=session, offset=off, size=min(n, 239))
                r = self._expect(READ)
                if r is None or r["opcode"] != ACK:
                    fail(f"read {path} at {off}: {r}")
                buf[off:off + r["size"]] = r["data"]
                off, n = off + r["size"], n - r["size"]
        self._send(RESET)
        r = self._expect(RESET)
        if r is None or r["opcode"] != ACK:
            fail(f"reset sessions: {r}")
        return bytes(buf), self.sent

    def crc32(self, path):
        self._send(CRC32, size=len(path), data=path.encode())
        r = self._expect(CRC32)
        if r is None or r["opcode"] != ACK:
            fail(f"crc32 {path}: {r}")
        return struct.unpack("<I", r["data"][:4])[0]

    def nak(self, opcode, path):
        """The NAK code a path gets (None for an ACK)."""
        self._send(opcode, size=len(path), data=path.encode())
        r = self._expect(opcode)
        if r is None:
            fail(f"{opcode} {path}: no reply")
        return r["data"][0] if r["opcode"] == NAK else None


def crc32(data, crc=0):
    """MAVLink FTP's CRC-32 (PX4's crc32part: no inversions)."""
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ 0xEDB88320 if crc & 1 else crc >> 1
    return crc
