"""Reading the YAML files users write (vehicle, gains, vehicle maps, ROS 2 bag metadata) with
one-line errors and bounded cost.

Files come from strangers (forum uploads, fleet uploads), so the parser has limits that no
hand-written file comes near: :data:`MAX_BYTES` of text, :data:`MAX_DEPTH` levels of nesting,
:data:`MAX_ALIASES` aliases (``*name``: an alias bomb expands a few lines into billions of
nodes), :data:`MAX_NODES` nodes in all, and integers of at most :data:`MAX_INT_DIGITS` digits.
The file is parsed by libyaml (part of PyYAML's wheels), which counts the nodes, aliases and
depth on its event stream before any tree is built: a file at the byte limit is refused or read
in seconds (PyYAML's pure-Python parser, the fallback, reads about 70 kB/s).
A file over a limit is one error naming the file, the line and the limit; the limits can be
raised through the environment variables of the same names with a ``WRENCHID_YAML_`` prefix
(``WRENCHID_YAML_MAX_BYTES=...``).
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import yaml

from wrenchid.errors import WrenchidError

__all__ = ["MAX_ALIASES", "MAX_BYTES", "MAX_DEPTH", "MAX_INT_DIGITS", "MAX_NODES", "read_yaml"]


def _limit(name: str, default: int) -> int:
    raw = os.environ.get(f"WRENCHID_YAML_{name}")
    try:
        return max(1, int(raw)) if raw else default
    except ValueError:
        return default


MAX_BYTES = _limit("MAX_BYTES", 16 << 20)
"""Largest YAML file read (bytes): vehicle and gains files are a few kB."""
MAX_DEPTH = _limit("MAX_DEPTH", 64)
"""Deepest nesting of mappings and lists."""
MAX_ALIASES = _limit("MAX_ALIASES", 512)
"""Most ``*alias`` references in one file."""
MAX_NODES = _limit("MAX_NODES", 1_000_000)
"""Most nodes (scalars, lists, mappings) in one file, counting each alias as the nodes it
stands for."""
MAX_INT_DIGITS = _limit("MAX_INT_DIGITS", 30)
"""Longest integer literal (digits); longer ones are not a physical quantity."""


class _LimitError(yaml.YAMLError):
    def __init__(self, problem: str, mark: Any) -> None:
        super().__init__(problem)
        self.problem = problem
        self.problem_mark = mark


class _Constructor(yaml.constructor.SafeConstructor):
    """PyYAML's safe constructor, stricter for hand-written files: a key given twice in one
    mapping is an error (PyYAML keeps the last silently), and integers have at most
    :data:`MAX_INT_DIGITS` digits."""

    def construct_yaml_int(self, node: yaml.ScalarNode) -> int:
        digits = sum(c.isdigit() for c in str(node.value))
        if digits > MAX_INT_DIGITS:
            raise _LimitError(f"an integer of {digits} digits (at most {MAX_INT_DIGITS})",
                              node.start_mark)
        value: int = super().construct_yaml_int(node)
        return value

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                duplicate = key in seen
            except TypeError:  # an unhashable key: PyYAML's own error follows
                continue
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} appears twice", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


class _Resolver(yaml.resolver.Resolver):
    """YAML 1.1 tags, and numbers in exponent form without a decimal point (``55e-2``,
    ``1e5``, YAML 1.2 floats) as numbers, not text."""


class _Loader(yaml.reader.Reader, yaml.scanner.Scanner, yaml.parser.Parser,
              yaml.composer.Composer, _Constructor, _Resolver):
    """The pure-Python loader (when PyYAML was built without libyaml): the limits are counted
    as the nodes are composed."""

    def __init__(self, stream: str) -> None:
        yaml.reader.Reader.__init__(self, stream)
        yaml.scanner.Scanner.__init__(self)
        yaml.parser.Parser.__init__(self)
        yaml.composer.Composer.__init__(self)
        _Constructor.__init__(self)
        _Resolver.__init__(self)
        self._depth = 0
        self._aliases = 0
        self._nodes = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_ALIASES:
                raise _LimitError(f"more than {MAX_ALIASES} aliases (an alias bomb?)",
                                  self._mark())
        self._nodes += 1
        if self._nodes > MAX_NODES:
            raise _LimitError(f"more than {MAX_NODES} nodes", self._mark())
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _LimitError(f"nested more than {MAX_DEPTH} levels deep",
                                  self._mark())
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def _mark(self) -> Any:
        return self.peek_event().start_mark  # type: ignore[no-untyped-call]


_CParser: Any
try:  # libyaml, in PyYAML's wheels
    from yaml._yaml import CParser as _CParser
except ImportError:  # pragma: no cover - a PyYAML built without it
    _CParser = None


def _check_events(text: str) -> None:
    """The limits on aliases, nodes and depth, counted on libyaml's event stream (no tree is
    built, no recursion), before the document is composed."""
    parser = _CParser(text)
    depth = aliases = nodes = 0
    try:
        while True:
            event = parser.get_event()
            if isinstance(event, yaml.StreamEndEvent):
                return
            if isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
                depth -= 1
                continue
            if not isinstance(event, yaml.NodeEvent):
                continue
            nodes += 1
            if nodes > MAX_NODES:
                raise _LimitError(f"more than {MAX_NODES} nodes", event.start_mark)
            if isinstance(event, yaml.AliasEvent):
                aliases += 1
                if aliases > MAX_ALIASES:
                    raise _LimitError(f"more than {MAX_ALIASES} aliases (an alias bomb?)",
                                      event.start_mark)
            elif isinstance(event, yaml.CollectionStartEvent):
                depth += 1
                if depth > MAX_DEPTH:
                    raise _LimitError(f"nested more than {MAX_DEPTH} levels deep",
                                      event.start_mark)
    except yaml.MarkedYAMLError as err:  # libyaml's own limit, met while scanning ahead
        if "maximum nesting depth" not in str(err.problem):
            raise
        raise _LimitError(f"nested more than {MAX_DEPTH} levels deep",
                          err.problem_mark) from None
    finally:
        parser.dispose()


def _check_expanded(node: Any) -> None:
    if node is None:
        return
    expanded = _expanded_size(node, {})
    if expanded > MAX_NODES:
        raise _LimitError(f"aliases expand it to {expanded} nodes, more than {MAX_NODES} "
                          "(an alias bomb?)", node.start_mark)


if _CParser is not None:
    class _CLoader(_CParser, _Constructor, _Resolver):  # type: ignore[misc]
        """libyaml's parser and composer with the constructor and resolver above."""

        def __init__(self, stream: str) -> None:
            _CParser.__init__(self, stream)
            _Constructor.__init__(self)
            _Resolver.__init__(self)


def _load(text: str) -> Any:
    """The document of ``text`` within the limits: parsed by libyaml when PyYAML has it (a
    hundred times faster than the pure-Python parser: a file at :data:`MAX_BYTES` takes
    seconds, not minutes), else by :class:`_Loader`."""
    if _CParser is None:
        loader: Any = _Loader(text)
        try:
            node = loader.get_single_node()
            _check_expanded(node)
            return None if node is None else loader.construct_document(node)
        finally:
            loader.dispose()
    _check_events(text)
    fast = _CLoader(text)
    try:
        node = fast.get_single_node()
        _check_expanded(node)
        return None if node is None else fast.construct_document(node)
    finally:
        fast.dispose()


def _expanded_size(node: Any, memo: dict[int, int]) -> int:
    """Nodes of ``node`` with every alias expanded, counted once per distinct node (the
    composed graph shares aliased nodes; depth is bounded by :data:`MAX_DEPTH`)."""
    key = id(node)
    if key in memo:
        return memo[key]
    memo[key] = 1  # a recursive alias counts once
    total = 1
    if isinstance(node, yaml.SequenceNode):
        total += sum(_expanded_size(c, memo) for c in node.value)
    elif isinstance(node, yaml.MappingNode):
        total += sum(_expanded_size(k, memo) + _expanded_size(v, memo) for k, v in node.value)
    total = min(total, 1 << 62)
    memo[key] = total
    return total


_Constructor.add_constructor("tag:yaml.org,2002:int",  # type: ignore[type-var]
                             _Constructor.construct_yaml_int)
_Resolver.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def read_yaml(path: Path, error: type[WrenchidError], what: str, label: str = "") -> Any:
    """Parse a YAML file; any failure is one ``error`` naming the file (and line).

    Args:
        path: the file.
        error: the WrenchidError subclass to raise (VehicleError, ConfigError...).
        what: what the file is, for messages ("the vehicle file").
        label: a prefix before the path in messages (e.g. ``--vehicle``), or ''.

    Returns:
        The parsed document (None for an empty file).
    """
    where = f"{label} {path}" if label else str(path)
    if path.exists() and not path.is_file():  # a folder, pipe or device would block or fail
        raise error(f"{where}: expected a regular file for {what}, got a folder, pipe or device")
    try:
        size = path.stat().st_size
        if size > MAX_BYTES:
            raise error(f"{where}: {size} bytes, more than the {MAX_BYTES} a YAML file may have "
                        f"(WRENCHID_YAML_MAX_BYTES raises the limit)")
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"{where}: no such file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise error(f"{where}: cannot read {what} ({err})") from None
    try:
        return _load(text)
    except RecursionError:
        raise error(f"{path}: YAML: nested too deeply to read") from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        at = f"line {mark.line + 1}" if mark is not None else "YAML"
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        if isinstance(err, _LimitError):
            raise error(f"{path}: {at}: refused: {problem}; the limits are in "
                        "wrenchid.yamlfile (WRENCHID_YAML_MAX_* environment variables)") from None
        raise error(f"{path}: {at}: not valid YAML ({problem})") from None
