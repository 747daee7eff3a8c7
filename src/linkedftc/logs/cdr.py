"""Many messages of one fixed layout serialised at once (CDR, little-endian), exactly as
``rosbags`` serialises each.

A topic whose messages differ only in their numbers (the same frame ids, joint names and
array lengths) has the same bytes everywhere else.  One template is serialised by ``rosbags``
with a distinct sentinel in every numeric field; each sentinel is found once in its bytes, and
the n messages are the template repeated n times with the numbers written at those offsets.
The bag read-back test (tests/test_bag.py) deserialises every message with ``rosbags``.
"""

from __future__ import annotations

import struct
from collections.abc import Callable

import numpy as np

#: Per kind of field: (struct format, NumPy dtype, first sentinel); sentinels are unlikely bytes.
_KINDS = {"f8": ("<d", "<f8", 1.234567891234e-301), "i4": ("<i", "<i4", 0x5A3C1E01), "u4": ("<I", "<u4", 0x6B4D2F01)}


def _sentinel(kind: str, k: int):
    base = _KINDS[kind][2]
    return base * (1 + 0.0123 * k) if kind == "f8" else base + 7919 * k


def serialize_many(serialize: Callable[[object], bytes], build: Callable[[dict], object],
                   fields: dict[str, str], values: dict[str, np.ndarray]) -> list[bytes]:
    """The n messages ``build({field: value})`` with ``values[field][i]`` (each field of kind
    ``fields[field]``: ``f8``, ``i4`` or ``u4``), serialised by ``serialize`` once as a template."""
    names = list(fields)
    sentinels = {name: _sentinel(fields[name], k) for k, name in enumerate(names)}
    template = bytes(serialize(build(sentinels)))
    n = len(next(iter(values.values()))) if values else 0
    out = np.tile(np.frombuffer(template, dtype=np.uint8), (n, 1))
    for name in names:
        fmt, dtype, _ = _KINDS[fields[name]]
        key = struct.pack(fmt, sentinels[name])
        at = template.find(key)
        if at < 0 or template.find(key, at + 1) >= 0:
            raise RuntimeError(f"field {name}: its sentinel is not found exactly once in the template")
        col = np.ascontiguousarray(np.asarray(values[name]).astype(dtype))
        out[:, at:at + col.itemsize] = col.view(np.uint8).reshape(n, col.itemsize)
    return [row.tobytes() for row in out]


def field_value(msg, path: str):
    """``msg.a.b`` for ``"a.b"``, ``msg.effort[1]`` for ``"effort[1]"``."""
    for part in path.split("."):
        name, _, index = part.partition("[")
        msg = getattr(msg, name)
        if index:
            msg = msg[int(index[:-1])]
    return msg


def _set(msg, path: str, value) -> None:
    *head, last = path.split(".")
    for part in head:
        msg = getattr(msg, part)
    name, _, index = last.partition("[")
    if index:
        arr = np.array(getattr(msg, name), dtype=float)
        arr[int(index[:-1])] = value
        setattr(msg, name, arr)
    else:
        setattr(msg, name, value)


def decode_many(raws: list[bytes], first, serialize: Callable[[object], bytes], deserialize: Callable[[bytes], object],
                fields: dict[str, str], checks: int = 64) -> dict[str, np.ndarray] | None:
    """The numeric ``fields`` (dotted paths, kinds as :func:`serialize_many`) of every message of
    ``raws``, read at the offsets a sentinel copy of ``first`` (the first message, deserialised)
    puts them at; None where the messages do not share one layout (then deserialise each).  The
    offsets are checked on ``checks`` messages spread over the list, deserialised in full."""
    import copy

    n = len(raws)
    template_msg = copy.deepcopy(first)
    sentinels = {p: _sentinel(kind, k) for k, (p, kind) in enumerate(fields.items())}
    for p, v in sentinels.items():
        _set(template_msg, p, v)
    template = bytes(serialize(template_msg))
    if any(len(r) != len(template) for r in raws):
        return None
    buf = np.frombuffer(b"".join(raws), dtype=np.uint8).reshape(n, len(template))
    out = {}
    for p, kind in fields.items():
        fmt, dtype, _ = _KINDS[kind]
        key = struct.pack(fmt, sentinels[p])
        at = template.find(key)
        if at < 0 or template.find(key, at + 1) >= 0:
            return None
        size = struct.calcsize(fmt)
        out[p] = np.ascontiguousarray(buf[:, at:at + size]).view(dtype).reshape(n).astype(float)
    for i in np.unique(np.linspace(0, n - 1, min(checks, n)).astype(int)):
        m = deserialize(raws[i])
        if any(float(field_value(m, p)) != out[p][i] for p in fields):
            return None
    return out
