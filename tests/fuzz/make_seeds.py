#!/usr/bin/env python3
"""Writes the small committed seed corpora of the binary fuzz targets (tests/fuzz/<t>/corpus/):
frame-ring segments (nodes/devices/frame_ring.hpp layout), recorder stream files and indexes
(nodes/io/session.hpp layout) and WFDB header+signal inputs (header text, NUL, signal bytes).
Made from the documented formats, not copied from ../shared/data (scripts/fuzz.sh adds seeds
read from there at run time). Run from anywhere: python3 tests/fuzz/make_seeds.py"""
import json
import os
import struct
import zlib

HERE = os.path.dirname(os.path.abspath(__file__))


def out(target, name, data):
    d = os.path.join(HERE, target, "corpus")
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


def r64(n):
    return (n + 63) // 64 * 64


# Frame ring: header (256 bytes) then slots of SlotHeader (64 bytes) + pixels.
def ring(width, height, fmt, slots, published, pid=0):
    stride = r64(width * fmt)
    slot_size = r64(64 + stride * height)
    seg = 256 + slot_size * slots
    h = b"CFRING\0\1" + struct.pack("<IIIIIIII", 1, 256, width, height, fmt, stride, slots, pid)
    h += struct.pack("<QQQq", slot_size, seg, published, 0)
    h += b"\0" * (256 - len(h))
    body = bytearray(slot_size * slots)
    for n in range(max(0, published - slots), published):
        off = (n % slots) * slot_size
        body[off:off + 24] = struct.pack("<QQq", 2 * n + 2, n, 1000 * n)
        for i in range(stride * height):
            body[off + 64 + i] = (i + n) & 0xFF
    return h + bytes(body)


out("frame_ring", "gray8_4x4_2slots", ring(4, 4, 1, 2, 3))
out("frame_ring", "gray16_8x2_3slots", ring(8, 2, 2, 3, 5))
out("frame_ring", "empty_ring", ring(2, 2, 1, 1, 0))


# Recorder stream: "CFSTREAM" u32 version u32 crc, then records "CFR1" len crc body.
def stream(records):
    h = b"CFSTREAM" + struct.pack("<I", 1)
    h += struct.pack("<I", zlib.crc32(h))
    for ts, seq, typ, payload in records:
        t = typ.encode()
        body = struct.pack("<qQQiiII", ts, seq, 0, 0, 1, 1, len(t)) + t + payload
        ln = struct.pack("<I", len(body))
        h += b"CFR1" + ln + struct.pack("<I", zlib.crc32(body, zlib.crc32(ln))) + body
    return h


recs = [(1000, 0, "Int", struct.pack("<q", 42)), (2000, 1, "Float", struct.pack("<d", 1.5)),
        (3000, 2, "String", struct.pack("<I", 5) + b"hello")]
out("session", "int_float_string.cfstream", stream(recs))
out("session", "torn_tail.cfstream", stream(recs)[:-3])
out("session", "header_only.cfstream", stream([]))
out("session", "session.json", json.dumps({
    "format": "cathflow-session", "version": 1, "streams": {"a": {
        "file": "a.cfstream", "types": ["Int"], "records": 1, "bytes": 48, "corrupt": 0,
        "first_timestamp_ns": 1000, "last_timestamp_ns": 1000, "max_seq": 0, "max_set_id": 0}}},
    indent=2).encode())

# WFDB: header text, NUL, signal bytes.
def wfdb(header, data):
    return header.encode() + b"\0" + data


s16 = b"".join(struct.pack("<hh", 10 * i, -5 * i) for i in range(20))
out("wfdb", "fmt16_2sig", wfdb(
    "# seed\nrec 2 500 20\nrec.dat 16 200 12 0 0 0 0 I\nrec.dat 16 200 12 0 0 0 0 II\n", s16))
s80 = bytes((128 + i) & 0xFF for i in range(30))
out("wfdb", "fmt80_1sig", wfdb("rec 1 250/1000(0) 30 10:00:00 01/01/2000\nr.dat 80 100/mV 8 128\n",
                               s80))
s212 = bytes([0xE3, 0x33, 0xF3] * 10)
out("wfdb", "fmt212_2sig", wfdb(
    "rec 2 360 10\nrec.dat 212 200 11 1024 995 -22131 0 MLII\nrec.dat 212 200 11 1024 1011 20052 0 V5\n",
    s212))
out("wfdb", "annotations", wfdb("rec 1\n", bytes([0x12, 0x04, 0x05, 0x04, 0x00, 0x00])))
