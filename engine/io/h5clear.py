"""Clear the "file open for write" flags a killed HDF5 writer leaves in the superblock.

The in-Python equivalent of ``h5clear -s``: HDF5 superblock versions 2 and 3 keep the file
consistency flags in byte 11, protected by a Jenkins lookup3 checksum over the superblock.
A SWMR writer killed mid-run leaves them set, and HDF5 then refuses to reopen the file
for writing; `clear_status_flags` resets them (after checking the stored checksum, so a
damaged superblock is never rewritten).
"""

from __future__ import annotations

import struct
from pathlib import Path

SIGNATURE = b"\x89HDF\r\n\x1a\n"
_M = 0xFFFFFFFF


def _rot(x: int, k: int) -> int:
    return ((x << k) | (x >> (32 - k))) & _M


def _word(b: bytes, k: int) -> int:
    return b[k] | b[k + 1] << 8 | b[k + 2] << 16 | b[k + 3] << 24


def lookup3(data: bytes, initval: int = 0) -> int:
    """Bob Jenkins' lookup3 ``hashlittle``, as ``H5_checksum_lookup3``."""
    length = len(data)
    a = b = c = (0xDEADBEEF + length + initval) & _M
    k = 0
    while length > 12:
        a = (a + _word(data, k)) & _M
        b = (b + _word(data, k + 4)) & _M
        c = (c + _word(data, k + 8)) & _M
        a = (a - c) & _M; a ^= _rot(c, 4); c = (c + b) & _M  # noqa: E702
        b = (b - a) & _M; b ^= _rot(a, 6); a = (a + c) & _M  # noqa: E702
        c = (c - b) & _M; c ^= _rot(b, 8); b = (b + a) & _M  # noqa: E702
        a = (a - c) & _M; a ^= _rot(c, 16); c = (c + b) & _M  # noqa: E702
        b = (b - a) & _M; b ^= _rot(a, 19); a = (a + c) & _M  # noqa: E702
        c = (c - b) & _M; c ^= _rot(b, 4); b = (b + a) & _M  # noqa: E702
        length -= 12
        k += 12
    if length == 0:
        return c
    tail = data[k:] + bytes(12 - length)
    a = (a + _word(tail, 0)) & _M
    b = (b + _word(tail, 4)) & _M
    c = (c + _word(tail, 8)) & _M
    c ^= b; c = (c - _rot(b, 14)) & _M  # noqa: E702
    a ^= c; a = (a - _rot(c, 11)) & _M  # noqa: E702
    b ^= a; b = (b - _rot(a, 25)) & _M  # noqa: E702
    c ^= b; c = (c - _rot(b, 16)) & _M  # noqa: E702
    a ^= c; a = (a - _rot(c, 4)) & _M  # noqa: E702
    b ^= a; b = (b - _rot(a, 14)) & _M  # noqa: E702
    c ^= b; c = (c - _rot(b, 24)) & _M  # noqa: E702
    return c


def stored_eof(path: str | Path) -> int:
    """The end-of-file address the superblock records (v2/v3), in bytes.

    A file shorter than this was cut: HDF5 refuses it in normal mode, but in SWMR mode a
    reader retries the missing metadata without end, so callers check first.
    """
    with open(path, "rb") as fh:
        raw = fh.read(64)
    _check(raw)
    size = raw[9]  # size of offsets; layout: base, extension, end-of-file, root addresses
    return int.from_bytes(raw[12 + 2 * size : 12 + 3 * size], "little")


def clear_status_flags(path: str | Path) -> bool:
    """Reset the flags if set; returns True when it changed the file."""
    with open(path, "r+b") as fh:
        raw = bytearray(fh.read(64))
        end = _check(bytes(raw))
        if raw[11] == 0:
            return False
        raw[11] = 0
        raw[end : end + 4] = struct.pack("<I", lookup3(bytes(raw[:end])))
        fh.seek(0)
        fh.write(raw[: end + 4])
    return True


def _check(raw: bytes) -> int:
    """Validate signature, version and checksum; return the checksum's offset."""
    if raw[:8] != SIGNATURE:
        raise ValueError("no HDF5 superblock at offset 0")
    if raw[8] not in (2, 3):
        raise ValueError(f"superblock version {raw[8]} has no status flags to clear")
    end = 12 + 4 * raw[9]
    if len(raw) < end + 4:
        raise ValueError("truncated superblock")
    if struct.unpack("<I", raw[end : end + 4])[0] != lookup3(raw[:end]):
        raise ValueError("superblock checksum mismatch (damaged file)")
    return end
