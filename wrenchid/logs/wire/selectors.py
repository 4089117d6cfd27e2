"""Selectors: which numbers of a ROS message to extract, checked against its definition.

A *selector* names what to extract, as parsed by :class:`~wrenchid.recording.TopicSpec`: a tuple
of field names and integer indices, e.g. ``("linear_acceleration",)``, ``("esc", 0, "esc_rpm")``
or ``("esc_status", "rpm")``. A selector that stops at a message type takes all of its numeric
leaves in declaration order; an array without an index takes all of its elements. Each selector
yields an ``(n, k)`` column block (see :class:`~wrenchid.logs.wire.cdr.BulkDecoder`);
:func:`extract` takes the same numbers out of one decoded message.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from wrenchid.errors import LogError
from wrenchid.logs.wire.msgdef import FieldDef, MsgRegistry

__all__ = ["Resolved", "Selector", "extract", "fixed_width", "resolve_selector"]

Selector = tuple[str | int, ...]



@dataclass(frozen=True)
class Resolved:
    """What a selector designates in the message type.

    Attributes:
        type: primitive name or normalised message type of the selected element.
        complex: whether ``type`` is a message type (its numeric leaves are expanded).
        array: whether the selection is an array (several columns of one field).
    """

    type: str
    complex: bool
    array: bool


def _path_text(sel: Selector) -> str:
    out = ""
    for p in sel:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out


def resolve_selector(reg: MsgRegistry, sel: Selector, where: str = "") -> Resolved:
    """Check that ``sel`` names numeric data of the registry's root type.

    Raises:
        LogError: naming the path, the type and the fields it has.
    """
    prefix = f"{where}: " if where else ""
    text = _path_text(sel) or "(whole message)"
    cur = FieldDef("", reg.root, None, None, True)
    walked: list[str | int] = []
    for part in sel:
        if cur.array is not None:
            if isinstance(part, int):
                if cur.array >= 0 and part >= cur.array:
                    raise LogError(
                        f"{prefix}field path {text}: index {part} is out of range for "
                        f"{_path_text(tuple(walked))} ({cur.type_text()})"
                    )
                cur = cur.element()
                walked.append(part)
                continue
            cur = cur.element()  # no index: every element
        if isinstance(part, int):
            raise LogError(
                f"{prefix}field path {text}: {_path_text(tuple(walked)) or reg.root} is not an "
                f"array, it cannot take the index [{part}]"
            )
        if not cur.complex:
            raise LogError(
                f"{prefix}field path {text}: {_path_text(tuple(walked))} is a {cur.type}, "
                f"it has no field {part!r}"
            )
        f = reg.get(cur.type).field(part)
        if f is None:
            raise LogError(
                f"{prefix}field path {text} does not exist: {cur.type} has fields "
                f"{reg.describe(cur.type)}"
            )
        cur = f
        walked.append(part)
    if cur.is_string:
        raise LogError(f"{prefix}field path {text} is a string; expected a numeric field")
    if cur.complex and not _has_numeric(reg, cur.type, 0):
        raise LogError(f"{prefix}field path {text} ({cur.type}) holds no numeric field")
    return Resolved(cur.type, cur.complex, cur.array is not None)


def fixed_width(reg: MsgRegistry, sel: Selector) -> int | None:
    """The number of columns ``sel`` yields when every message gives the same number (no
    sequence on the way), else None. ``sel`` must be valid (see :func:`resolve_selector`)."""
    cur = FieldDef("", reg.root, None, None, True)
    mult = 1
    for part in sel:
        count = cur.array
        if count is not None:
            if isinstance(part, int):
                cur = cur.element()
                continue
            if count < 0:
                return None
            mult *= count
            cur = cur.element()
        if isinstance(part, int) or not cur.complex:
            return None
        f = reg.get(cur.type).field(part)
        if f is None:
            return None
        cur = f
    n = _leaf_count(reg, cur, 0)
    return None if n is None else n * mult


def _leaf_count(reg: MsgRegistry, f: FieldDef, depth: int) -> int | None:
    if f.array == -1 or depth > 64:
        return None
    n = 1 if f.array is None else f.array
    if f.is_string:
        return 0
    if not f.complex:
        return n
    total = 0
    for sub in reg.get(f.type).fields:
        c = _leaf_count(reg, sub, depth + 1)
        if c is None:
            return None
        total += c
    return total * n


def _has_numeric(reg: MsgRegistry, name: str, depth: int) -> bool:
    if depth > 64:
        return False
    for f in reg.get(name).fields:
        if f.complex:
            if _has_numeric(reg, f.type, depth + 1):
                return True
        elif not f.is_string:
            return True
    return False


def extract(value: Any, sel: Selector) -> list[float]:
    """The numbers ``sel`` designates in a decoded message (dicts, lists, arrays, numbers).

    Works on the output of :class:`MessageDecoder` and on JSON-decoded messages alike; the
    columns come in the same order as :class:`BulkDecoder` produces them.

    Raises:
        KeyError: a field of the path is missing from the message.
    """
    out: list[float] = []
    _extract(value, sel, 0, out)
    return out


def _extract(value: Any, sel: Selector, i: int, out: list[float]) -> None:
    if i == len(sel):
        _flatten(value, out)
        return
    part = sel[i]
    if isinstance(value, dict):
        if isinstance(part, int):
            raise KeyError(part)
        _extract(value[part], sel, i + 1, out)
    elif isinstance(value, (list, tuple, np.ndarray)):
        if isinstance(part, int):
            if part < len(value):
                _extract(value[part], sel, i + 1, out)
        else:
            for v in value:
                _extract(v, sel, i, out)
    else:
        raise KeyError(part)


def _flatten(value: Any, out: list[float]) -> None:
    if isinstance(value, dict):
        for v in value.values():
            _flatten(v, out)
    elif isinstance(value, np.ndarray):
        if value.dtype.kind in "biuf":
            out.extend(value.astype(np.float64).ravel().tolist())
        else:
            for v in value.ravel():
                _flatten(v, out)
    elif isinstance(value, (list, tuple)):
        for v in value:
            _flatten(v, out)
    elif isinstance(value, (bool, int, float, np.number)):
        out.append(float(value))
    elif value is None:
        out.append(float("nan"))
    # strings and bytes are not numeric: skipped
