"""MCAP bags the way rosbag2 writes them: profile ``ros2``, ``ros2msg`` schemas (the type's .msg
text followed by every nested type's, each after a line of 80 ``=`` and ``MSG: pkg/Type``), CDR
payloads (``rclpy.serialization``). Any rosbag2 MCAP file can be read back, not only ours.

A writer flushes a chunk every ``flush_period`` seconds of wall time, so what was written up to
the last flush survives a ``kill -9``; a reader refuses a truncated file with a clear error
unless asked to read what it holds (``allow_truncated=True``).
"""
from __future__ import annotations

import importlib
import os
import struct
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap.writer import CompressionType, Writer
from mcap_ros2.decoder import DecoderFactory

PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
              "int32", "uint32", "int64", "uint64", "string", "wstring"}


class BagError(ValueError):
    """An unreadable, truncated or malformed bag, or a message type that cannot be found."""


def message_class(type_name: str):
    """``sensor_msgs/msg/JointState`` (or ``sensor_msgs/JointState``) -> the rclpy message class."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3:
        raise BagError(f"not a ROS message type name: {type_name!r}")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])
    except (ImportError, AttributeError):
        raise BagError(f"message type {type_name} is not installed") from None


def type_name_of(msg_or_class) -> str:
    cls = msg_or_class if isinstance(msg_or_class, type) else type(msg_or_class)
    pkg = cls.__module__.split(".")[0]
    return f"{pkg}/msg/{cls.__name__}"


def _share_dirs() -> list[Path]:
    dirs = [Path(sys.prefix) / "share"]
    dirs += [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return dirs


def _msg_text(pkg: str, name: str) -> str:
    for d in _share_dirs():
        f = d / pkg / "msg" / f"{name}.msg"
        if f.is_file():
            return f.read_text()
    raise BagError(f"cannot find the definition {pkg}/msg/{name}.msg for its ros2msg schema")


def _dependencies(pkg: str, text: str) -> list[tuple[str, str]]:
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        field_type = line.split()[0]
        if "=" in line.split(None, 1)[-1] and field_type in PRIMITIVES:
            continue                                         # a constant
        base = field_type.split("[", 1)[0].split("<=", 1)[0]
        if base in PRIMITIVES:
            continue
        if base == "Header":
            out.append(("std_msgs", "Header"))
        elif "/" in base:
            p, n = base.split("/")[0], base.split("/")[-1]
            out.append((p, n))
        else:
            out.append((pkg, base))
    return out


def ros2msg_schema(type_name: str) -> str:
    """The ros2msg schema text rosbag2 writes for ``type_name`` (its nested types appended)."""
    pkg, name = type_name.split("/")[0], type_name.split("/")[-1]
    text = _msg_text(pkg, name)
    seen, order, stack = set(), [], _dependencies(pkg, text)[::-1]
    while stack:
        dep = stack.pop()
        if dep in seen:
            continue
        seen.add(dep)
        order.append(dep)
        stack.extend(_dependencies(dep[0], _msg_text(*dep))[::-1])
    parts = [text.rstrip("\n")]
    for p, n in order:
        parts.append("=" * 80 + f"\nMSG: {p}/{n}\n" + _msg_text(p, n).rstrip("\n"))
    return "\n".join(parts) + "\n"


_SIZES = {"boolean": 1, "octet": 1, "char": 1, "uint8": 1, "int8": 1, "byte": 1, "bool": 1,
          "int16": 2, "uint16": 2, "int32": 4, "uint32": 4, "float": 4, "int64": 8, "uint64": 8, "double": 8,
          "long double": 8}


def _align(pos: int, n: int) -> int:
    return pos + (-pos % n)


def _cdr_field(pos: int, type_str: str, value) -> int:
    if type_str.startswith("sequence<"):
        inner = type_str[len("sequence<"):].rsplit(">", 1)[0].split(",")[0].strip()
        pos = _align(pos, 4) + 4
        for v in value:
            pos = _cdr_field(pos, inner, v)
        return pos
    if type_str.endswith("]"):
        inner = type_str[:type_str.index("[")]
        for v in value:
            pos = _cdr_field(pos, inner, v)
        return pos
    if type_str in ("string", "wstring") or type_str.startswith("string<"):
        return _align(pos, 4) + 4 + len(value.encode()) + 1
    if type_str in _SIZES:
        n = _SIZES[type_str]
        return _align(pos, n) + n
    return _cdr_message(pos, value)


def _cdr_message(pos: int, msg) -> int:
    fields = msg.get_fields_and_field_types()
    if not fields:
        return pos + 1                 # an empty message carries one structure_needs_at_least_one_member byte
    for name, type_str in fields.items():
        pos = _cdr_field(pos, type_str, getattr(msg, name))
    return pos


def serialize(msg) -> bytes:
    """CDR bytes of ``msg``, exactly as long as the encoding (rclpy's buffer can carry up to a few
    words of slack after JointState-like messages, which strict readers such as rosbags refuse)."""
    # lazy: rclpy is the optional ros extra; a bag reads without it (decoded from its own schema)
    from rclpy.serialization import serialize_message
    data = serialize_message(msg)
    return data[:4 + _cdr_message(0, msg)]


class BagWriter:
    """Write ROS messages (or already-serialized CDR bytes) to an MCAP file, rosbag2-style."""

    def __init__(self, path: str | Path, flush_period: float = 0.5, chunk_size: int = 256 * 1024):
        self.path = Path(path)
        self._file = open(self.path, "wb")
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.NONE)
        self._writer.start(profile="ros2", library="primlafd_ros")
        self._channels: dict[str, int] = {}
        self._types: dict[str, str] = {}
        self._sequence = 0
        self.flush_period = flush_period
        self._last_flush = time.monotonic()
        self.count = 0
        self.closed = False

    def add_topic(self, topic: str, type_name: str, schema_text: str | None = None) -> int:
        """``schema_text``: the type's ros2msg schema where its definition is not installed here
        (e.g. copied from another bag's schema record)."""
        if topic in self._channels:
            if self._types[topic] != type_name:
                raise BagError(f"topic {topic} is already {self._types[topic]}, not {type_name}")
            return self._channels[topic]
        schema = self._writer.register_schema(name=type_name, encoding="ros2msg",
                                              data=(schema_text or ros2msg_schema(type_name)).encode())
        ch = self._writer.register_channel(topic=topic, message_encoding="cdr", schema_id=schema,
                                           metadata={"offered_qos_profiles": ""})
        self._channels[topic], self._types[topic] = ch, type_name
        return ch

    def write(self, topic: str, msg, log_time_ns: int, type_name: str | None = None,
              publish_time_ns: int | None = None, schema_text: str | None = None) -> None:
        """``msg`` is a message object or CDR bytes (then ``type_name`` is required, and
        ``schema_text`` where the type is not installed here)."""
        if isinstance(msg, (bytes, bytearray, memoryview)):
            if type_name is None and topic not in self._types:
                raise BagError(f"serialized message on new topic {topic}: give its type_name")
            data = bytes(msg)
        else:
            type_name = type_name or type_name_of(msg)
            data = serialize(msg)
        ch = self.add_topic(topic, type_name or self._types[topic], schema_text)
        self._writer.add_message(channel_id=ch, log_time=int(log_time_ns), data=data,
                                 publish_time=int(publish_time_ns if publish_time_ns is not None else log_time_ns),
                                 sequence=self._sequence)
        self._sequence += 1
        self.count += 1
        if time.monotonic() - self._last_flush > self.flush_period:
            self.flush()

    def flush(self) -> None:
        """Close the open chunk and push it to disk: survives a kill -9 from here on."""
        self._writer.flush()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._last_flush = time.monotonic()

    def close(self) -> None:
        if not self.closed:
            self._writer.finish()
            self._file.close()
            self.closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


@dataclass
class BagMessage:
    topic: str
    type_name: str
    log_time_ns: int
    data: bytes
    schema: object = None       # the bag's own schema record (mcap), for types not installed here

    def decode(self):
        """The message: an rclpy message where its type is installed, else decoded from the bag's
        own ros2msg schema (a ``SimpleNamespace`` with the same field names), as a rosbag2 player
        without the type's package would need to. ``tf2_msgs/msg/TFMessage`` is one such here."""
        try:
            cls = message_class(self.type_name)
        except BagError:
            if self.schema is None or self.schema.encoding != "ros2msg":
                raise
            return _dynamic_decoder(self.schema)(self.data)
        # lazy, as in serialize(): reading a bag needs no ROS
        from rclpy.serialization import deserialize_message
        return deserialize_message(self.data, cls)


_DECODERS = None


def _dynamic_decoder(schema):
    """A CDR decoder built from the bag's ros2msg schema text (``mcap-ros2-support``)."""
    global _DECODERS
    if _DECODERS is None:
        _DECODERS = DecoderFactory()
    try:
        return _DECODERS.decoder_for("cdr", schema)
    except Exception as exc:  # noqa: BLE001 - a schema that does not parse is the bag's fault
        raise BagError(f"message type {schema.name}: not installed, and the bag's schema for it does not "
                       f"parse ({exc})") from None


class BagReader:
    """Read a rosbag2 MCAP file; ``topics()`` and ``messages(topics)`` in log-time order."""

    def __init__(self, path: str | Path, allow_truncated: bool = False):
        self.path = Path(path)
        self.truncated = False
        self.unread_bytes = 0
        if not self.path.is_file():
            raise BagError(f"bag {self.path} does not exist")
        try:
            with open(self.path, "rb") as f:
                if f.read(8)[:5] != b"\x89MCAP":
                    raise BagError(f"{self.path} is not an MCAP file")
                f.seek(0)
                summary = make_reader(f).get_summary()
        except BagError:
            raise
        except (McapError, ValueError, EOFError, OSError, AssertionError, KeyError, struct.error) as exc:
            summary = None
            self._why = str(exc) or type(exc).__name__
        if summary is None:
            self.truncated = True
            if not allow_truncated:
                n = sum(1 for _ in self._stream())
                raise BagError(f"bag {self.path} is truncated or incomplete (no summary: was the recorder "
                               f"killed?); {n} complete messages can be read with allow_truncated=True")

    def _stream(self) -> Iterator[BagMessage]:
        """Records in file order, up to the first damaged one (``unread_bytes``: what lies after
        the last record read whole)."""
        with open(self.path, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            good = 0
            try:
                for schema, channel, message in NonSeekingReader(f).iter_messages(log_time_order=False):
                    good = f.tell()
                    yield BagMessage(channel.topic, schema.name if schema else "", message.log_time, message.data,
                                     schema)
            except Exception:  # noqa: BLE001 - any damaged record is the truncation point
                pass              # everything before it was yielded
            self.unread_bytes = size - good

    def messages(self, topics=None) -> Iterator[BagMessage]:
        wanted = set(topics) if topics else None
        if self.truncated:
            msgs = sorted((m for m in self._stream() if wanted is None or m.topic in wanted), key=lambda m: m.log_time_ns)
            yield from msgs
            return
        with open(self.path, "rb") as f:
            for schema, channel, message in make_reader(f).iter_messages(topics=list(wanted) if wanted else None,
                                                                         log_time_order=True):
                yield BagMessage(channel.topic, schema.name if schema else "", message.log_time, message.data, schema)

    def topics(self) -> dict[str, str]:
        if self.truncated:
            return {m.topic: m.type_name for m in self._stream()}
        with open(self.path, "rb") as f:
            s = make_reader(f).get_summary()
        return {c.topic: s.schemas[c.schema_id].name for c in s.channels.values()}

    def count(self) -> int:
        return sum(1 for _ in self.messages())
