"""Recovery of HDF5 files whose writer died or whose tail was cut (disk full, copy
interrupted), so that ``squirm.io.read`` can still read their complete steps.

An HDF5 >= 1.10 file (``libver="latest"``) starts with a version-3 superblock::

    0  signature (8)  8 version  9 sizeof offsets  10 sizeof lengths  11 status flags
    12 base address   .. superblock extension   .. end-of-file address   .. root
    then the lookup3 checksum of everything before it.

A file whose writer was killed keeps its status flags set (HDF5 then refuses a
normal open; a SWMR read still works); a truncated file is shorter than its
end-of-file address (HDF5 refuses it; a SWMR read of it can spin in retries).
``repaired_copy`` writes a copy padded to the stored length with the flags
cleared: HDF5 opens it, the lost bytes read as zeros, and the per-step CRCs of
``squirm.io`` reject every step they touched.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

SIGNATURE = b"\x89HDF\r\n\x1a\n"
def _rot(x, k):
    return ((x << k) | (x >> (32 - k))) & 0xFFFFFFFF


def lookup3(data: bytes, initval: int = 0) -> int:
    """Bob Jenkins' lookup3 ``hashlittle`` (the checksum of HDF5 metadata)."""
    M = 0xFFFFFFFF
    n = len(data)
    a = b = c = (0xDEADBEEF + n + initval) & M
    i = 0
    while n > 12:
        a = (a + int.from_bytes(data[i:i + 4], "little")) & M
        b = (b + int.from_bytes(data[i + 4:i + 8], "little")) & M
        c = (c + int.from_bytes(data[i + 8:i + 12], "little")) & M
        a = (a - c) & M; a ^= _rot(c, 4); c = (c + b) & M
        b = (b - a) & M; b ^= _rot(a, 6); a = (a + c) & M
        c = (c - b) & M; c ^= _rot(b, 8); b = (b + a) & M
        a = (a - c) & M; a ^= _rot(c, 16); c = (c + b) & M
        b = (b - a) & M; b ^= _rot(a, 19); a = (a + c) & M
        c = (c - b) & M; c ^= _rot(b, 4); b = (b + a) & M
        n -= 12
        i += 12
    if n == 0:
        return c
    tail = data[i:] + bytes(12 - n)
    a = (a + int.from_bytes(tail[0:4], "little")) & M
    b = (b + int.from_bytes(tail[4:8], "little")) & M
    c = (c + int.from_bytes(tail[8:12], "little")) & M
    c ^= b; c = (c - _rot(b, 14)) & M
    a ^= c; a = (a - _rot(c, 11)) & M
    b ^= a; b = (b - _rot(a, 25)) & M
    c ^= b; c = (c - _rot(b, 16)) & M
    a ^= c; a = (a - _rot(c, 4)) & M
    b ^= a; b = (b - _rot(a, 14)) & M
    c ^= b; c = (c - _rot(b, 24)) & M
    return c


@dataclass
class Superblock:
    version: int
    flags: int
    eof: int
    size: int  # bytes up to the checksum
    intact: bool = True  # its lookup3 checksum holds


def superblock(path: str | Path) -> Superblock | None:
    """The version >= 2 superblock at offset 0, or None (older layouts, not HDF5)."""
    with open(path, "rb") as f:
        head = f.read(64)
    if not head.startswith(SIGNATURE) or len(head) < 12 or head[8] < 2:
        return None
    so = head[9]
    end = 12 + 4 * so
    eof = int.from_bytes(head[12 + 2 * so:12 + 3 * so], "little")
    stored = int.from_bytes(head[end:end + 4], "little") if len(head) >= end + 4 else None
    return Superblock(head[8], head[11], eof, end, stored == lookup3(head[:end]))


def needs_repair(path: str | Path) -> bool:
    """True if HDF5 would refuse the file as truncated."""
    sb = superblock(path)
    return sb is not None and os.path.getsize(path) < sb.eof


def repaired_copy(path: str | Path, dest: str | Path) -> Path:
    """Copy ``path`` to ``dest`` padded to its stored end of file, status flags cleared."""
    sb = superblock(path)
    if sb is None:
        raise OSError(f"{path}: no HDF5 superblock of version >= 2")
    shutil.copyfile(path, dest)
    with open(dest, "r+b") as f:
        f.truncate(max(sb.eof, os.path.getsize(dest)))
        f.seek(0)
        head = bytearray(f.read(sb.size))
        head[11] = 0
        f.seek(0)
        f.write(bytes(head) + lookup3(bytes(head)).to_bytes(4, "little"))
    return Path(dest)
