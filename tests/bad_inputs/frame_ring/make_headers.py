#!/usr/bin/env python3
"""Writes the malformed frame-ring segments of tests/bad_inputs/frame_ring/ (layout in
nodes/devices/frame_ring.hpp): each is a whole segment the bad-input test puts into POSIX shared
memory for devices.FrameGrabberShm to open. Run: python3 tests/bad_inputs/frame_ring/make_headers.py"""
import os
import struct

HERE = os.path.dirname(os.path.abspath(__file__))


def r64(n):
    return (n + 63) // 64 * 64


def ring(width=4, height=4, fmt=1, slots=2, magic=b"CFRING\0\1", version=1, header_size=256,
         stride=None, slot_size=None, seg=None, size=None):
    stride = r64(width * fmt) if stride is None else stride
    slot_size = r64(64 + stride * height) if slot_size is None else slot_size
    seg = 256 + slot_size * slots if seg is None else seg
    h = magic + struct.pack("<IIIIIIII", version, header_size, width, height, fmt, stride, slots, 0)
    h += struct.pack("<QQQq", slot_size, seg, 0, 0)
    h += b"\0" * (256 - len(h))
    body = b"\0" * ((256 + slot_size * slots if size is None else size) - 256)
    return h + body


cases = {
    "bad_magic.bin": ring(magic=b"NOTARING"),
    "newer_version.bin": ring(version=2),
    "zero_width.bin": ring(width=0),
    "bad_pixel_format.bin": ring(fmt=3),
    "stride_too_small.bin": ring(width=64, stride=32),
    "no_slots.bin": ring(slots=0, seg=256),
    "segment_size_mismatch.bin": ring(seg=100000),
    "slots_beyond_segment.bin": ring(slots=8, size=256 + 320 * 2),
    "short_segment.bin": b"CFRING\0\1" + b"\0" * 56,
}
for name, data in cases.items():
    with open(os.path.join(HERE, name), "wb") as f:
        f.write(data)
