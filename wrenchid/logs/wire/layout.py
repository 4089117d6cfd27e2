"""Wire layouts of a message type: where each numeric leaf sits, for each set of lengths.

A message's variable-length parts (string lengths, sequence counts) decide where everything
after them sits. :class:`Layouts` walks the definition once up to the first variable part (a
:class:`Var` node: the offset of its uint32 length) and, for each value of that length met in
the data, on to the next one; a :class:`Terminal` holds the leaves of one complete layout and
the message size it implies. The nodes form a trie keyed by the lengths, built lazily and cached
(:data:`MAX_CHILDREN` values per variable part). Offsets are relative to the start of the
message body, aligned as CDR (``min(k, 8)``) or packed as ROS 1.
"""

from __future__ import annotations

from typing import Any

from wrenchid.errors import LogError
from wrenchid.logs.wire.msgdef import PRIMITIVE_SIZES, FieldDef, MsgRegistry
from wrenchid.logs.wire.selectors import Selector

__all__ = ["EMPTY_STRUCT_MEMBER", "Layouts", "Leaf", "Node", "Op", "Terminal", "Var",
           "match_leaf"]

EMPTY_STRUCT_MEMBER = "structure_needs_at_least_one_member"  # CDR: an empty struct holds a uint8
MAX_CHILDREN = 256  # distinct lengths cached per variable part; beyond, layouts are rebuilt


class Leaf:
    """A numeric (or string) leaf of a layout: its path, primitive, offset and element count."""

    __slots__ = ("count", "offset", "path", "prim")

    def __init__(self, path: tuple[str | int, ...], prim: str, offset: int, count: int | None):
        self.path = path
        self.prim = prim
        self.offset = offset
        self.count = count


class Op:
    """Gather ``count`` consecutive values of one type (or element ``index`` of an array)."""

    __slots__ = ("code", "count", "offset", "size")

    def __init__(self, offset: int, code: str, size: int, count: int) -> None:
        self.offset = offset
        self.code = code
        self.size = size
        self.count = count


class Terminal:
    """A complete layout: its leaves, the body size it implies, the cached gather plan."""

    __slots__ = ("end", "leaves", "plan")

    def __init__(self, end: int, leaves: tuple[Leaf, ...]) -> None:
        self.end = end
        self.leaves = leaves
        self.plan: list[tuple[list[Op], str, int]] | None = None


Stack = tuple[Any, Any] | None


class Var:
    """A variable part (string ``s`` or sequence ``q``) whose length decides what follows."""

    __slots__ = ("children", "field", "kind", "leaves", "offset", "path", "stack")

    def __init__(self, offset: int, kind: str, path: tuple[str | int, ...], field: FieldDef,
                 stack: Stack, leaves: list[Leaf]) -> None:
        self.offset = offset  # of the uint32 length, relative to the start of the body
        self.kind = kind  # "s" string, "q" sequence
        self.path = path
        self.field = field
        self.stack = stack
        self.leaves = leaves
        self.children: dict[int, Var | Terminal] = {}


Node = Var | Terminal


class Layouts:
    """The trie of layouts of one message type, keyed by the values of its variable parts."""

    def __init__(self, reg: MsgRegistry, cdr: bool) -> None:
        self.reg = reg
        self.cdr = cdr
        self.root = self._run(0, self._push_struct((), reg.root, None), [])

    def _align(self, offset: int, k: int) -> int:
        if self.cdr and k > 1:
            k = min(k, 8)
            return (offset + k - 1) // k * k
        return offset

    def _push_struct(self, path: tuple[str | int, ...], name: str, stack: Stack) -> Stack:
        md = self.reg.get(name)
        if not md.fields and self.cdr:
            return (("f", (*path, EMPTY_STRUCT_MEMBER),
                     FieldDef(EMPTY_STRUCT_MEMBER, "uint8")), stack)
        for f in reversed(md.fields):
            stack = (("f", (*path, f.name), f), stack)
        return stack

    def _run(self, offset: int, stack: Stack, leaves: list[Leaf]) -> Node:
        depth = 0
        while stack is not None:
            item, stack = stack
            if item[0] == "f":
                _, path, f = item
                if f.array is None:
                    if f.complex:
                        depth += 1
                        if depth > 100_000:
                            raise LogError(f"message type {self.reg.root} is too large to lay out")
                        stack = self._push_struct(path, f.type, stack)
                    elif f.is_string:
                        if f.type == "wstring":
                            raise LogError(
                                f"message type {self.reg.root}: wstring fields are not decodable")
                        return Var(self._align(offset, 4), "s", path, f, stack, leaves)
                    else:
                        k = PRIMITIVE_SIZES[f.type]
                        offset = self._align(offset, k)
                        leaves.append(Leaf(path, f.type, offset, None))
                        offset += k
                elif f.array >= 0:
                    if f.complex or f.is_string:
                        stack = (("e", path, f.element(), f.array, 0), stack)
                    elif f.array:
                        k = PRIMITIVE_SIZES[f.type]
                        offset = self._align(offset, k)
                        leaves.append(Leaf(path, f.type, offset, f.array))
                        offset += k * f.array
                else:
                    return Var(self._align(offset, 4), "q", path, f, stack, leaves)
            else:
                _, path, elem, n, i = item
                if i < n:
                    stack = (("f", (*path, i), elem), (("e", path, elem, n, i + 1), stack))
        return Terminal(offset, tuple(leaves))

    def child(self, node: Var, value: int) -> Node:
        cached = node.children.get(value)
        if cached is not None:
            return cached
        leaves = list(node.leaves)
        offset = node.offset + 4
        stack = node.stack
        f = node.field
        if node.kind == "s":
            leaves.append(Leaf(node.path, "string", offset, value))
            offset += value
        elif f.complex or f.is_string:
            stack = (("e", node.path, f.element(), value, 0), stack)
        elif value:
            k = PRIMITIVE_SIZES[f.type]
            offset = self._align(offset, k)
            leaves.append(Leaf(node.path, f.type, offset, value))
            offset += k * value
        out = self._run(offset, stack, leaves)
        if len(node.children) < MAX_CHILDREN:
            node.children[value] = out
        return out


def match_leaf(sel: Selector, leaf: Leaf) -> int | bool:
    """Whether ``sel`` takes ``leaf``: False, True (all of it) or an element index."""
    path = leaf.path
    i = j = 0
    while i < len(sel) and j < len(path):
        s, p = sel[i], path[j]
        if isinstance(p, int):
            if isinstance(s, int):
                if s != p:
                    return False
                i += 1
            j += 1
        elif isinstance(s, int) or s != p:
            return False
        else:
            i += 1
            j += 1
    if i == len(sel):
        return True
    if j == len(path) and len(sel) - i == 1 and isinstance(sel[i], int) and leaf.count:
        idx = int(sel[i])
        return idx if idx < leaf.count else False
    return False
