"""Reading what a user hands pedsimkit: regular files only, bounded sizes, bounded nesting.

Every reader here checks before it reads: a FIFO would block forever, ``/dev/urandom`` never
ends, a 5 MB YAML file keeps PyYAML busy for a minute, and nesting a few thousand levels deep
exhausts Python's recursion limit. Each refusal is one line naming the file and what is wrong.
"""

from __future__ import annotations

import json
import math
import os
import re
import stat
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from pedsimkit.errors import ConfigError, DataError, PedsimkitError

__all__ = [
    "MAX_CONFIG_BYTES",
    "MAX_JSON_DEPTH",
    "MAX_METRICS_BYTES",
    "MAX_NPZ_RATIO",
    "MAX_SCENARIO_BYTES",
    "MAX_YAML_DEPTH",
    "check_input_file",
    "check_npz",
    "format_bytes",
    "load_json_text",
    "load_yaml_file",
    "load_yaml_text",
    "read_input_bytes",
    "read_input_text",
]

MAX_CONFIG_BYTES = 1 << 20
"""Largest training config (1 MiB; the shipped ones are under 4 KiB)."""
MAX_SCENARIO_BYTES = 4 << 20
"""Largest scenario file (4 MiB: about 60 000 pedestrians written one per line; bigger crowds go in a
pedestrian table, ``pedestrians: crowd.csv``). Parsing 4 MiB of YAML takes seconds, 5 MB took 89 s
with PyYAML's pure-Python loader."""
MAX_NPZ_RATIO = 500
"""An ``.npz`` above 64 MiB unpacked may not unpack to more than this many times its size: a zip
bomb of zeros reaches 1000; real datasets (sparse maps) stay below 100."""
MAX_METRICS_BYTES = 256 << 20
"""Largest metrics.csv read (a row is about 50 bytes: millions of iterations)."""
MAX_YAML_DEPTH = 64
"""Deepest nesting of mappings and sequences in a YAML file (scenarios need 5)."""
MAX_JSON_DEPTH = 64
"""Deepest nesting of objects and arrays in JSON metadata."""

ErrorType = type[PedsimkitError]


def format_bytes(count: float) -> str:
    """``17.5 TiB``, ``3.0 MiB``, ``512 B``: a byte count for a message."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(count) < 1024 or unit == "PiB":
            return f"{count:.0f} {unit}" if unit == "B" else f"{count:.1f} {unit}"
        count /= 1024
    raise AssertionError("unreachable")


def check_input_file(path: str | Path, what: str, max_bytes: int | None = None, error: ErrorType = DataError) -> int:
    """Refuse anything but an existing regular file of at most ``max_bytes``; return its size in bytes.

    Raises:
        ``error`` (default :class:`DataError`): missing, a directory, a FIFO/device/socket, too large.
    """
    path = Path(path)
    try:
        info = os.stat(path)  # stat never blocks, even on a FIFO
    except OSError as exc:
        raise error(f"{path}: cannot read {what}: {exc.strerror or exc}") from None
    if stat.S_ISDIR(info.st_mode):
        raise error(f"{path}: is a directory, not a {what}")
    if not stat.S_ISREG(info.st_mode):
        raise error(f"{path}: not a regular file (a FIFO, device or socket); a {what} must be one")
    if max_bytes is not None and info.st_size > max_bytes:
        raise error(f"{path}: {format_bytes(info.st_size)} is larger than a {what} may be ({format_bytes(max_bytes)})")
    return info.st_size


def read_input_bytes(path: str | Path, what: str, max_bytes: int, error: ErrorType = DataError) -> bytes:
    """The whole content of a regular file of at most ``max_bytes`` (checked before and while reading)."""
    path = Path(path)
    check_input_file(path, what, max_bytes, error)
    try:
        # O_NONBLOCK: if the path was swapped for a FIFO since the check, open must not wait for a writer.
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as handle:
            if not stat.S_ISREG(os.fstat(handle.fileno()).st_mode):
                raise error(f"{path}: not a regular file (a FIFO, device or socket); a {what} must be one")
            data = handle.read(max_bytes + 1)
    except OSError as exc:
        raise error(f"{path}: cannot read {what}: {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        raise error(f"{path}: larger than a {what} may be ({format_bytes(max_bytes)})")
    return data


def read_input_text(path: str | Path, what: str, max_bytes: int, error: ErrorType = DataError) -> str:
    """:func:`read_input_bytes` decoded as UTF-8."""
    try:
        return read_input_bytes(path, what, max_bytes, error).decode("utf-8")
    except UnicodeDecodeError:
        raise error(f"{path}: not a text (UTF-8) file") from None


_BaseLoader: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _NoDuplicateKeys:
    """Mixed into a safe loader: a mapping with a key twice is an error, not "the last one wins"."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)  # type: ignore[attr-defined]  # from the loader this mixes into
            try:
                duplicate = key in seen
                seen.add(key)
            except TypeError:  # an unhashable key; the base class reports it
                continue
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r} (the last would win silently)", key_node.start_mark
                )
        mapping: dict[Any, Any] = super().construct_mapping(node, deep=deep)  # type: ignore[misc]  # the base comes from the loader mixed with
        return mapping


class _StrictLoader(_NoDuplicateKeys, _BaseLoader):  # type: ignore[misc]  # CSafeLoader or SafeLoader: Any to mypy
    """``yaml.safe_load``'s loader (libyaml when installed) that refuses duplicate keys."""


class _PureStrictLoader(_NoDuplicateKeys, yaml.SafeLoader):
    """The same with PyYAML's own parser, whose error messages the documentation quotes."""


def _yaml_error(source: str, exc: yaml.YAMLError, error: ErrorType) -> PedsimkitError:
    mark = getattr(exc, "problem_mark", None)
    where = f" at line {mark.line + 1}" if mark is not None else ""
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    return error(f"{source}: invalid YAML{where}: {problem}")


def load_yaml_text(text: str, source: str, error: ErrorType = ConfigError, max_depth: int = MAX_YAML_DEPTH) -> Any:
    """``yaml.safe_load`` with nesting at most ``max_depth`` deep and no duplicate keys.

    The nesting is measured on libyaml's event stream first (iterative, no recursion), so a
    crafted file fails with a message rather than a ``RecursionError``. A document of plain
    mappings, sequences and scalars is built from that same event stream in one pass
    (:func:`_build_plain`: the values PyYAML's safe constructor gives, several times faster for a
    long pedestrian list); anything else, an error included, takes PyYAML's own constructor.
    """
    where = ""  # the line of a scalar that no constructor reads, found by the one-pass builder
    try:
        return _build_plain(text, max_depth)
    except _NotPlain as exc:
        where = exc.where
    except yaml.YAMLError:
        pass  # PyYAML's constructor below: the same value, or the error with its message
    try:
        depth = 0
        for event in yaml.parse(text, Loader=_BaseLoader):
            if isinstance(event, yaml.CollectionStartEvent):
                depth += 1
                if depth > max_depth:
                    line = event.start_mark.line + 1 if event.start_mark is not None else "?"
                    raise error(f"{source}: nested deeper than {max_depth} levels at line {line}")
            elif isinstance(event, yaml.CollectionEndEvent):
                depth -= 1
        return yaml.load(text, Loader=_StrictLoader)  # a SafeLoader subclass: no arbitrary objects
    except yaml.YAMLError as exc:
        problem = exc
    except RecursionError:
        raise error(f"{source}: nested too deeply") from None
    except (ValueError, TypeError, OverflowError) as exc:  # a scalar constructor's own error: 2001-13-45, !!int x
        raise error(f"{source}: invalid YAML{where}: {(str(exc).splitlines() or [type(exc).__name__])[0]}") from None
    if _BaseLoader is not yaml.SafeLoader:
        # libyaml words its errors differently; PyYAML's parser gives the documented message.
        try:
            yaml.load(text, Loader=_PureStrictLoader)
        except yaml.YAMLError as exc:
            problem = exc
        except RecursionError:
            pass
    raise _yaml_error(source, problem, error)


class _NotPlain(Exception):
    """The document needs PyYAML's constructor (anchors, tags, merge keys, several documents...)."""

    def __init__(self, reason: str, where: str = "") -> None:
        super().__init__(reason)
        self.where = where
        """`` at line N: 'value'`` of a scalar whose constructor failed, else empty."""


_TAG = "tag:yaml.org,2002:"
_SIMPLE_FLOAT = re.compile(r"[-+]?(?:[0-9]+\.[0-9]*|\.[0-9]+)(?:[eE][-+][0-9]+)?")
"""Floats that ``SafeConstructor.construct_yaml_float`` reads as ``float(value)`` (no ``_``, ``:``, inf or nan)."""
_SIMPLE_INT = re.compile(r"[-+]?(?:0|[1-9][0-9]*)")
"""Decimal integers that ``construct_yaml_int`` reads as ``int(value)`` (no ``_``, base prefix, octal or ``:``)."""
_SCALAR_TAGS = frozenset(_TAG + t for t in ("null", "bool", "int", "float", "binary", "timestamp", "str"))
_scalar_constructor: list[Any] = []  # one loader instance, made on first use, for construct_yaml_int & co.


def _build_plain(text: str, max_depth: int) -> Any:
    """What ``yaml.load(text, Loader=_StrictLoader)`` returns, built from the parser's events.

    PyYAML's composer and constructor spend some 20 us of Python per scalar (node objects, the
    resolver's path bookkeeping, the constructor's generators); here each event is turned into
    its value directly, with the resolver's own implicit-tag table and the safe constructor's
    own functions for every scalar but plain decimal floats, ints and strings.

    Raises:
        _NotPlain: the document has something this builder does not reproduce: an anchor or alias,
            a tag other than the safe loader's own scalar ones, a merge key, a mapping or sequence
            used as a key, a duplicate key, nesting deeper than ``max_depth``, several documents,
            or a scalar whose constructor fails. The caller then uses PyYAML's loader, which
            gives the same value or the error with its documented message.
        yaml.YAMLError: the parser's own errors (the caller re-parses for the message).
    """
    loader = _StrictLoader
    resolvers: dict[Any, Any] = loader.yaml_implicit_resolvers
    constructors: dict[Any, Any] = loader.yaml_constructors
    if loader.yaml_path_resolvers or not all(
        constructors.get(tag) is yaml.SafeLoader.yaml_constructors.get(tag)
        for tag in (*_SCALAR_TAGS, _TAG + "seq", _TAG + "map")
    ):
        raise _NotPlain("the loader's tables are not the safe loader's")
    wildcard = resolvers.get(None, [])
    str_tag, float_tag, int_tag = _TAG + "str", _TAG + "float", _TAG + "int"
    tags: dict[str, str] = {}  # plain scalar -> resolved tag (keys and repeated values)
    no_key = object()
    stack: list[Any] = []  # the open collections, innermost last: a list or a dict
    keys: list[Any] = []  # for each, the key waiting for its value (``no_key``: none, or a list)
    root: Any = None
    documents = 0
    events: Any = yaml.parse(text, Loader=_BaseLoader)  # dispatched on type() below, which mypy cannot narrow
    for event in events:
        kind = type(event)
        if kind is yaml.ScalarEvent:
            if event.anchor is not None or event.tag not in (None, "!"):
                raise _NotPlain("anchor or tag")
            value = event.value
            if event.implicit[0]:
                tag = tags.get(value)
                if tag is None:
                    tag = str_tag
                    for candidate, regexp in resolvers.get(value[0] if value else "", []) + wildcard:
                        if regexp.match(value):
                            tag = candidate
                            break
                    tags[value] = tag
            else:
                tag = str_tag
            if tag == str_tag:
                item: Any = value
            elif tag == float_tag and _SIMPLE_FLOAT.fullmatch(value):
                item = float(value)
            elif tag == int_tag and _SIMPLE_INT.fullmatch(value):
                item = int(value)
            elif tag in _SCALAR_TAGS:
                if not _scalar_constructor:
                    _scalar_constructor.append(loader(""))
                try:
                    item = constructors[tag](_scalar_constructor[0], yaml.ScalarNode(tag, value))
                except Exception as exc:  # a bad timestamp or binary: PyYAML's loader words it
                    line = f" at line {event.start_mark.line + 1}" if event.start_mark is not None else ""
                    raise _NotPlain("scalar", f"{line}: {value!r}") from exc
            else:
                raise _NotPlain(f"tag {tag}")  # a merge key, '=' or another resolved tag
        elif kind is yaml.MappingStartEvent or kind is yaml.SequenceStartEvent:
            if event.anchor is not None or event.tag not in (None, "!"):
                raise _NotPlain("anchor or tag")
            if len(stack) >= max_depth:
                raise _NotPlain("nested too deeply")
            stack.append({} if kind is yaml.MappingStartEvent else [])
            keys.append(no_key)
            continue
        elif kind is yaml.MappingEndEvent or kind is yaml.SequenceEndEvent:
            item = stack.pop()
            keys.pop()
        elif kind is yaml.DocumentStartEvent:
            documents += 1
            if documents > 1:
                raise _NotPlain("several documents")
            continue
        elif kind is yaml.AliasEvent:
            raise _NotPlain("alias")
        else:  # stream start and end, document end
            continue
        # ``item`` is complete: it goes into the innermost open collection, or is the document.
        if not stack:
            root = item
        elif type(stack[-1]) is list:
            stack[-1].append(item)
        elif keys[-1] is no_key:
            if kind is not yaml.ScalarEvent or item in stack[-1]:
                raise _NotPlain("a collection or a duplicate as a key")
            keys[-1] = item
        else:
            stack[-1][keys[-1]] = item
            keys[-1] = no_key
    return root


def load_yaml_file(path: str | Path, what: str, max_bytes: int, error: ErrorType = ConfigError) -> Any:
    """Read a YAML file (regular, at most ``max_bytes``) with :func:`load_yaml_text`."""
    return load_yaml_text(read_input_text(path, what, max_bytes, error), str(path), error)


def _depth(value: Any) -> int:
    """Nesting depth of decoded JSON, iteratively (a list of lists is 2)."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        node, level = stack.pop()
        if isinstance(node, dict):
            node = list(node.values())
        if isinstance(node, list):
            deepest = max(deepest, level)
            stack.extend((child, level + 1) for child in node)
    return deepest


def load_json_text(
    text: str | bytes, source: str, error: ErrorType = DataError, max_depth: int = MAX_JSON_DEPTH
) -> Any:
    """``json.loads`` that reports bad syntax, non-standard numbers and deep nesting in one line."""

    def refuse_constant(name: str) -> Any:
        raise ValueError(f"{name} is not JSON")

    try:
        value = json.loads(text, parse_constant=refuse_constant)
    except RecursionError:
        raise error(f"{source}: JSON nested too deeply") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise error(f"{source}: invalid JSON: {str(exc).splitlines()[0]}") from None
    if _depth(value) > max_depth:
        raise error(f"{source}: JSON nested deeper than {max_depth} levels")
    return value


def check_npz(path: str | Path, what: str, max_bytes: int, error: ErrorType = DataError) -> dict[str, tuple[int, ...]]:
    """Check an ``.npz`` from its zip directory and array headers alone, before numpy inflates it.

    Every member must be an ``.npy`` whose header (shape x dtype) accounts for exactly the bytes the
    zip says it holds, and all of them together must fit in ``max_bytes``: a 3 MB file cannot make
    pedsimkit allocate 7 TiB (a crafted header) or inflate 4 GB (a zip bomb) before it is refused.

    Returns:
        {array name: shape}.
    """
    path = Path(path)
    check_input_file(path, what, None, error)
    shapes: dict[str, tuple[int, ...]] = {}
    total = packed = 0
    try:
        with zipfile.ZipFile(path) as archive:
            for member in archive.infolist():
                name = member.filename.removesuffix(".npy")
                if not member.filename.endswith(".npy"):
                    raise error(f"{path}: {member.filename!r} is not an array (.npy) member of a {what}")
                with archive.open(member) as handle:
                    version = np.lib.format.read_magic(handle)
                    if version == (1, 0):
                        shape, _, dtype = np.lib.format.read_array_header_1_0(handle)
                    else:
                        shape, _, dtype = np.lib.format.read_array_header_2_0(handle)
                    header = handle.tell() if hasattr(handle, "tell") else 0
                if dtype.hasobject:
                    raise error(f"{path}: {name}: holds Python objects; a {what} holds plain arrays only")
                payload = math.prod(shape) * dtype.itemsize
                if payload + header != member.file_size:
                    raise error(
                        f"{path}: {name}: the header claims {format_bytes(payload)} ({shape} {dtype}) but the "
                        f"file holds {format_bytes(max(member.file_size - header, 0))}: damaged or crafted"
                    )
                total += member.file_size
                packed += member.compress_size
                shapes[name] = tuple(shape)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, EOFError, OSError, ValueError) as exc:
        first = (str(exc).splitlines() or [""])[0]
        raise error(f"{path}: not a readable .npz {what} ({type(exc).__name__}: {first})") from None
    if total > max_bytes:
        limit = format_bytes(max_bytes)
        raise error(f"{path}: the arrays unpack to {format_bytes(total)}, more than a {what} may hold ({limit})")
    if total > 64 << 20 and total > MAX_NPZ_RATIO * max(packed, 1):
        raise error(
            f"{path}: {format_bytes(packed)} unpack to {format_bytes(total)} ({total / max(packed, 1):.0f} times): "
            f"a zip bomb, not a {what}"
        )
    return shapes
