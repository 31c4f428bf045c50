"""A controller's state as bytes (:meth:`adaptcomp.Controller.state_bytes`), so that its estimate
survives a power cycle: versioned, tied to the controller's structure and checksummed.

The image is, little-endian: the magic ``ACST``, the version (u32), the payload's length (u32), 16 bytes
of the SHA-256 of the controller's structure (its law, its modifications, its sensors and actuator:
what its state means), the payload (the samples done as i64, the time of the last sample as f64, then
the controller's state vector as f64: the law's state and the memories, as the run has them) and the
CRC-32 of everything before it (u32).  Reading refuses, naming what is wrong, an image that is not one,
of another version or structure, cut short or damaged.
"""

from __future__ import annotations

import hashlib
import struct
import zlib
from typing import TYPE_CHECKING

import numpy as np

from .. import _validate as check
from ..errors import InputError

if TYPE_CHECKING:
    from .controller import Controller

__all__ = ["encode", "decode", "MAGIC", "VERSION"]

MAGIC = b"ACST"
VERSION = 1
_HEAD = struct.Struct("<4sII16s")


def _digest(ctl: Controller) -> bytes:
    return hashlib.sha256(repr(ctl.loop.structure).encode()).digest()[:16]


def encode(ctl: Controller) -> bytes:
    payload = struct.pack("<qd", ctl._k, ctl._t_prev) + ctl._y.astype("<f8").tobytes()
    head = _HEAD.pack(MAGIC, VERSION, len(payload), _digest(ctl))
    return head + payload + struct.pack("<I", zlib.crc32(head + payload))


def decode(ctl: Controller, data) -> None:
    """The state of the image into ``ctl`` (a controller of the same structure); nothing changes if it is refused."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise InputError(f"state must be the bytes of Controller.state_bytes(), got {check.show(data)}", field="state")
    data = bytes(data)
    if len(data) < _HEAD.size + 4 or data[:4] != MAGIC:
        raise InputError(f"state is not a controller state image (it has {len(data)} bytes and starts "
                         f"{data[:4]!r}, not {MAGIC!r})", field="state")  # fmt: skip
    magic, version, size, digest = _HEAD.unpack_from(data)
    if version != VERSION:
        raise InputError(f"state is an image of version {version}; this adaptcomp reads version {VERSION}",
                         field="state")  # fmt: skip
    if len(data) != _HEAD.size + size + 4:
        raise InputError(f"state is cut short or too long: {len(data)} bytes where its header says "
                         f"{_HEAD.size + size + 4}", field="state")  # fmt: skip
    (crc,) = struct.unpack_from("<I", data, _HEAD.size + size)
    if zlib.crc32(data[: _HEAD.size + size]) != crc:
        raise InputError("state is damaged: its CRC-32 does not match its bytes", field="state")
    if digest != _digest(ctl):
        raise InputError("state is the image of a controller of another structure (another law, modification, "
                         "estimator or actuator): build the controller it was saved from", field="state")  # fmt: skip
    if size != 16 + 8 * ctl._y.size:
        raise InputError("state holds another number of states than this controller", field="state")
    k, t_prev = struct.unpack_from("<qd", data, _HEAD.size)
    ctl._y[:] = np.frombuffer(data, dtype="<f8", count=ctl._y.size, offset=_HEAD.size + 16)
    ctl._k, ctl._t_prev = int(k), float(t_prev)
