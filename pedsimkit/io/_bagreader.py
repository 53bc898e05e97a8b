"""Open ROS1 / ROS2 recordings with rosbags and decode their messages, tolerant of missing definitions.

Like rosbags' ``AnyReader`` this takes a list of ROS1 ``.bag`` files or one ROS2 bag (a directory
with ``metadata.yaml``, or a bare ``.db3`` / ``.mcap`` file) and decodes every message from the
definition its connection carries, so custom types need no registration. Unlike ``AnyReader`` it
decides per connection: a connection whose definition is missing or empty is decoded with
pedsimkit's built-in definitions (ROS Noetic / Humble plus SPENCER, pedsim and people_msgs) when its
hash matches them, and one undecodable connection does not make the whole bag unreadable. Every
failure of the underlying readers becomes a one-line :class:`~pedsimkit.errors.DataError` naming
the bag.
"""

from __future__ import annotations

import contextlib
import heapq
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

from rosbags.interfaces import Connection, MessageDefinitionFormat, Nodetype
from rosbags.rosbag1 import Reader as Reader1
from rosbags.rosbag2 import Reader as Reader2
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from pedsimkit.errors import DataError
from pedsimkit.io._dataset import sniff_recording
from pedsimkit.io._fastdecode import spencer_tracks_cdr, spencer_tracks_ros1
from pedsimkit.io._msgdefs import TRACKED_PERSONS, builtin_typestore

__all__ = ["Bag", "TopicInfo", "bag_label"]

_QUOTED_STRING_CONSTANT = re.compile(r"^\s*string\s+\w+\s*=\s*[\"']", re.MULTILINE)


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a recording.

    Attributes:
        name: topic name.
        msgtype: ``pkg/msg/Name``.
        count: number of messages.
        decodable: whether pedsimkit can decode its messages.
        source: where the definition comes from: ``"bag"``, ``"pedsimkit"`` (built-in fallback) or
            the reason it cannot be decoded.
    """

    name: str
    msgtype: str
    count: int
    decodable: bool
    source: str


def bag_label(paths: Sequence[Path]) -> str:
    """The name used for a recording in messages: its file names, comma separated."""
    return ", ".join(str(p) for p in paths)


_SPENCER_LAYOUT = (TRACKED_PERSONS, "pedsim_msgs/msg/TrackedPersons")  # pedsim's copy has the same fields


@dataclass
class _Decoder:
    """Decodes one connection; SPENCER tracks take the vectorised path when the layout is exact."""

    store: Typestore
    msgtype: str
    ros2: bool
    fast: bool = False

    def __post_init__(self) -> None:
        if self.msgtype in _SPENCER_LAYOUT:
            # Same md5 text as pedsimkit's SPENCER definition (ROS1 md5 rules, so names do not matter).
            spencer = builtin_typestore(self.ros2).generate_msgdef(TRACKED_PERSONS)[1]
            self.fast = self.store.generate_msgdef(self.msgtype)[1] == spencer

    def __call__(self, raw: bytes) -> Any:
        if self.fast:
            try:
                return spencer_tracks_cdr(raw) if self.ros2 else spencer_tracks_ros1(raw)
            except ValueError:
                pass  # the generic deserialiser decides (and reports) what is wrong
        if self.ros2:
            return self.store.deserialize_cdr(raw, self.msgtype)
        return self.store.deserialize_ros1(raw, self.msgtype)


@dataclass
class _ConnectionPlan:
    decoder: _Decoder | None
    source: str
    warning: str = ""


def _named_types(desc: tuple[Any, Any]) -> Iterator[str]:
    """Message type names referenced by one field descriptor (nested arrays included)."""
    kind, detail = desc
    if kind == Nodetype.NAME:
        yield detail
    elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        yield from _named_types(detail[0])


def _complete(typs: dict[str, Any], builtin: Typestore) -> dict[str, Any]:
    """Add the builtin definitions of types a definition refers to but does not contain."""
    pending = list(typs)
    while pending:
        consts_fields = typs[pending.pop()]
        for _, desc in consts_fields[1]:
            for name in _named_types(desc):
                if name not in typs and name in builtin.fielddefs:
                    typs[name] = builtin.fielddefs[name]
                    pending.append(name)
    return typs


def _parse_definition(conn: Connection) -> dict[str, Any]:
    """The types a connection's embedded definition declares (rosbags' own parsers)."""
    data = conn.msgdef.data
    if conn.msgdef.format == MessageDefinitionFormat.MSG:
        return dict(get_types_from_msg(data, conn.msgtype))
    sep = "=" * 80 + "\n"
    typs: dict[str, Any] = {}
    if data.startswith(f"{sep}IDL: "):
        for part in data.split(sep)[1:]:
            typs.update(get_types_from_idl(part.split("\n", 1)[1]))
    else:
        typs.update(get_types_from_idl(data))
    return typs


class Bag:
    """A recording opened for reading: ``with Bag(paths) as bag: ...``.

    Attributes:
        paths: the files given.
        label: their names, for messages.
        ros2: whether this is a ROS2 bag (CDR serialisation).
        skipped: topic -> number of messages that could not be decoded (after :meth:`messages`).
        warnings: one line per problem that did not stop reading (definition fallbacks, hash notes).
    """

    def __init__(self, paths: Sequence[str | Path]) -> None:
        self.paths = [Path(p) for p in paths]
        if not self.paths:
            raise DataError("no bag given")
        self.label = bag_label(self.paths)
        for path in self.paths:
            if not path.exists():
                raise DataError(f"{path}: no such file or directory")
            if sniff_recording(path) == "dataset":
                raise DataError(
                    f"{path}: this is a pedsimkit dataset (.npz), not a bag: it is already imported "
                    "(give it to `pedsimkit validate` or `pedsimkit view`)"
                )
        self.ros2 = any(p.suffix != ".bag" for p in self.paths)
        if self.ros2 and len(self.paths) > 1:
            raise DataError(f"{self.label}: give a list of ROS1 .bag files or one ROS2 bag (directory, .db3 or .mcap)")
        self._readers: list[Reader1 | Reader2] = []
        self._plans: dict[int, _ConnectionPlan] = {}
        self._stores: dict[tuple[int, str], Typestore] = {}
        self.connections: list[Connection] = []
        self.skipped: dict[str, int] = {}
        self.warnings: list[str] = []

    # -- opening -------------------------------------------------------------------------------
    def __enter__(self) -> Bag:
        self.open()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def open(self) -> None:
        """Open every file and plan the decoding of every connection.

        Raises:
            DataError: a file is not a readable bag (truncated, corrupted, wrong format).
        """
        for path in self.paths:
            try:
                reader: Reader1 | Reader2 = Reader2(path) if self.ros2 else Reader1(path)
                reader.open()
            except Exception as exc:  # rosbags raises ReaderError, apsw, OSError, yaml errors...
                self.close()
                raise DataError(
                    f"{path}: not a readable {'ROS2' if self.ros2 else 'ROS1'} bag: {_reason(exc)}"
                ) from None
            self._readers.append(reader)
            self.connections.extend(reader.connections)
        for conn in self.connections:
            self._plans[id(conn)] = self._plan(conn)

    def close(self) -> None:
        """Close every file (idempotent)."""
        for reader in self._readers:
            with contextlib.suppress(Exception):  # closing a broken file must not hide the first error
                reader.close()
        self._readers = []

    def _store_for(self, conn: Connection) -> Typestore:
        key = (int(conn.msgdef.format.value), conn.msgdef.data)
        if key not in self._stores:
            store = get_typestore(Stores.EMPTY)
            store.register(_complete(_parse_definition(conn), builtin_typestore(self.ros2)))
            self._stores[key] = store
        return self._stores[key]

    def _digest(self, store: Typestore, msgtype: str) -> str:
        return store.hash_rihs01(msgtype) if self.ros2 else store.generate_msgdef(msgtype)[1]

    def _plan(self, conn: Connection) -> _ConnectionPlan:
        """Choose how one connection is decoded: its own definition, the built-in one, or not at all."""
        where = f"{self.label}: {conn.topic} ({conn.msgtype})"
        has_def = conn.msgdef.format != MessageDefinitionFormat.NONE and conn.msgdef.data.strip() != ""
        note = ""
        if has_def:
            try:
                store = self._store_for(conn)
                looping = _contains_itself(store, conn.msgtype)
                if looping is not None:  # rosbags would recurse until Python's stack runs out
                    raise ValueError(f"{looping} contains itself")
                digest = self._digest(store, conn.msgtype)
            except Exception as exc:
                note = f"its embedded definition does not parse ({_reason(exc)})"
            else:
                warning = ""
                if conn.digest and digest != conn.digest and not _QUOTED_STRING_CONSTANT.search(conn.msgdef.data):
                    # genmsg hashes quoted string constants differently from rosbags; anything
                    # else is a real difference, still decoded from what the recorder wrote.
                    warning = (
                        f"{where}: definition hash {digest} differs from the bag's {conn.digest}; "
                        "decoding with the embedded definition"
                    )
                return _ConnectionPlan(_Decoder(store, conn.msgtype, self.ros2), "bag", warning)
        builtin = builtin_typestore(self.ros2)
        if conn.msgtype not in builtin.fielddefs:
            why = note or "the bag carries no definition"
            return _ConnectionPlan(None, f"unknown type: {why} and pedsimkit knows none")
        digest = self._digest(builtin, conn.msgtype)
        if conn.digest and digest != conn.digest:
            return _ConnectionPlan(
                None,
                f"{note or 'no definition in the bag'}; built-in hash {digest} differs from the bag's {conn.digest}",
            )
        reason = note or "definition missing or empty in the bag"
        return _ConnectionPlan(
            _Decoder(builtin, conn.msgtype, self.ros2),
            "pedsimkit",
            f"{where}: {reason}; decoding with pedsimkit's built-in definition",
        )

    # -- queries -------------------------------------------------------------------------------
    @property
    def topics(self) -> dict[str, TopicInfo]:
        """topic name -> :class:`TopicInfo`, sorted by name."""
        grouped: dict[str, list[Connection]] = {}
        for conn in self.connections:
            grouped.setdefault(conn.topic, []).append(conn)
        out: dict[str, TopicInfo] = {}
        for name in sorted(grouped):
            conns = grouped[name]
            plans = [self._plans[id(c)] for c in conns]
            types = sorted({c.msgtype for c in conns})
            decodable = all(p.decoder is not None for p in plans)
            source = next((p.source for p in plans if p.decoder is None), plans[0].source)
            out[name] = TopicInfo(name, "|".join(types), sum(c.msgcount for c in conns), decodable, source)
        return out

    def describe_topics(self) -> str:
        """``name (type, count)`` of every topic, comma separated, for error messages."""
        items = [f"{t.name} ({t.msgtype}, {t.count})" for t in self.topics.values()]
        return ", ".join(items) if items else "none"

    def require_decodable(self, topic: str) -> None:
        """Raise DataError when a topic's messages cannot be decoded (unknown type, no definition)."""
        for conn in self.connections:
            plan = self._plans[id(conn)]
            if conn.topic == topic and plan.decoder is None:
                raise DataError(f"{self.label}: {topic}: cannot decode {conn.msgtype}: {plan.source}")

    def collect_warnings(self, topics: Sequence[str]) -> None:
        """Append the definition warnings of the given topics to :attr:`warnings` (once each)."""
        for conn in self.connections:
            warning = self._plans[id(conn)].warning
            if conn.topic in topics and warning and warning not in self.warnings:
                self.warnings.append(warning)

    def messages(self, topics: Sequence[str]) -> Iterator[tuple[str, int, Any]]:
        """Decoded messages of ``topics`` in record-time order.

        Yields:
            (topic, record time ns, message). Messages that fail to decode are skipped and counted
            in :attr:`skipped`.

        Raises:
            DataError: reading fails part-way (truncated or corrupted file).
        """
        wanted = set(topics)
        for name in topics:
            self.require_decodable(name)
        self.collect_warnings(topics)
        streams = []
        for reader in self._readers:
            conns = [c for c in reader.connections if c.topic in wanted]
            if conns:
                streams.append(reader.messages(connections=conns))
        merged = heapq.merge(*streams, key=lambda item: item[1])
        count = 0
        while True:
            try:
                conn, t_ns, raw = next(merged)
            except StopIteration:
                return
            except Exception as exc:
                raise DataError(
                    f"{self.label}: unreadable after {count} messages of {', '.join(sorted(wanted))} "
                    f"({_reason(exc)}); the file is truncated or corrupted"
                ) from None
            count += 1
            decoder = self._plans[id(conn)].decoder
            assert decoder is not None  # require_decodable checked every wanted topic
            try:
                msg = decoder(raw)
            except (SerdeError, KeyError, IndexError, ValueError, TypeError):
                self.skipped[conn.topic] = self.skipped.get(conn.topic, 0) + 1
                continue
            yield conn.topic, t_ns, msg


def _field_types(store: Typestore, msgtype: str) -> list[str]:
    """The message types ``msgtype``'s fields refer to (through arrays and sequences too)."""
    found = []
    for _, desc in store.fielddefs[msgtype][1]:
        while desc[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            desc = desc[1][0]
        if desc[0] == Nodetype.NAME:
            found.append(desc[1])
    return found


def _contains_itself(store: Typestore, msgtype: str) -> str | None:
    """A type on a cycle reachable from ``msgtype`` (a crafted definition; ROS types cannot nest
    themselves), or None. Iterative: the check itself cannot overflow the stack."""
    visiting, done = {msgtype}, set()
    stack = [(msgtype, iter(_field_types(store, msgtype)))]
    while stack:
        name, children = stack[-1]
        child = next(children, None)
        if child is None:
            stack.pop()
            visiting.discard(name)
            done.add(name)
        elif child in visiting:
            return child
        elif child not in done and child in store.fielddefs:
            visiting.add(child)
            stack.append((child, iter(_field_types(store, child))))
    return None


def _reason(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
