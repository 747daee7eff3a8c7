"""A fast read of the messages of some topics of an uncompressed MCAP file (what rosbags writes
by default): the records walked with ``struct`` on one memory map, no per-message objects.

rosbags' reader, pure Python, takes about 10-30 us a message here; this walk about 1 us.  Any
record it does not expect — a compressed chunk, a message before its channel — makes it
return None, and the caller reads the bag with rosbags instead.  Format: mcap.dev/spec
(magic, then records: opcode u8, length u64, body; a Chunk holds records of its own).
"""

from __future__ import annotations

import mmap
import struct
from pathlib import Path
from typing import Any

MAGIC = b"\x89MCAP0\r\n"
SCHEMA, CHANNEL, MESSAGE, CHUNK, FOOTER = 0x03, 0x04, 0x05, 0x06, 0x02
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")


def _string(buf, at: int) -> tuple[str, int]:
    n = _U32.unpack_from(buf, at)[0]
    return bytes(buf[at + 4:at + 4 + n]).decode("utf-8"), at + 4 + n


class _Scan:
    def __init__(self, topics: set[str]):
        self.topics = topics
        self.schemas: dict[Any, Any] = {}
        self.channels: dict[Any, Any] = {}
        self.types: dict[str, str] = {}
        self.out: dict[str, list[bytes]] = {}

    def records(self, buf, at: int, end: int) -> bool:
        """Walk the records in buf[at:end]; False where one is not understood."""
        unpack = _U64.unpack_from
        channels, out = self.channels, self.out
        while at < end:
            op, length = buf[at], unpack(buf, at + 1)[0]
            body, at = at + 9, at + 9 + length
            if op == MESSAGE:
                ch = _U16.unpack_from(buf, body)[0]
                topic = channels.get(ch)
                if topic is None:
                    return False
                if topic:
                    out[topic].append(bytes(buf[body + 22:at]))
            elif op == CHANNEL:
                ch, schema = _U16.unpack_from(buf, body)[0], _U16.unpack_from(buf, body + 2)[0]
                topic, _ = _string(buf, body + 4)
                wanted = topic in self.topics
                channels[ch] = topic if wanted else ""
                self.types[topic] = self.schemas.get(schema, "")
                if wanted:
                    out.setdefault(topic, [])
            elif op == SCHEMA:
                sid = _U16.unpack_from(buf, body)[0]
                self.schemas[sid], _ = _string(buf, body + 2)
            elif op == CHUNK:
                compression, rec = _string(buf, body + 28)
                if compression:
                    return False
                n = unpack(buf, rec)[0]
                if not self.records(buf, rec + 8, rec + 8 + n):
                    return False
            elif op == FOOTER:
                return True
        return True


def scan_topics(path: Path, topics: set[str]) -> tuple[dict[str, list[bytes]], dict[str, str]] | None:
    """({topic: raw CDR messages in file order} of the wanted topics present, {topic: message
    type} of every topic) of the MCAP file ``path``; None where the fast walk does not apply."""
    with open(path, "rb") as fh:
        try:
            mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        except ValueError:  # an empty file
            return None
    with mm:
        if mm[:8] != MAGIC:
            return None
        scan = _Scan(topics)
        try:
            ok = scan.records(memoryview(mm), 8, len(mm) - 8)
        except (struct.error, IndexError, UnicodeDecodeError):
            return None
    return (scan.out, scan.types) if ok else None
