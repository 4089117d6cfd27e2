"""Schema-driven decoding of ROS messages: CDR (ROS 2) and the ROS 1 wire format.

Two decoders share one message definition (:class:`~wrenchid.logs.wire.msgdef.MsgRegistry`):

* :class:`MessageDecoder` decodes one message into nested dicts (arrays of numbers as numpy
  arrays, strings as ``str``). It handles every type a ``.msg`` file can describe (``wstring``
  excepted) and is the reference and the fallback.
* :class:`BulkDecoder` decodes whole columns at once. A topic's messages are grouped by the
  values of their variable-length parts (string lengths, sequence counts): within a group every
  message has the same layout, so each requested field sits at one known offset from the start
  of the message and is gathered for the whole group with one numpy fancy index. A
  ``sensor_msgs/Imu`` topic whose ``frame_id`` never changes is one group. Layouts
  (:mod:`wrenchid.logs.wire.layout`) are built lazily and cached in a trie keyed by those
  lengths; the size of every message is checked against its layout, and messages that do not
  fit go to :class:`MessageDecoder`.

Wire rules. CDR (XCDR1, what ROS 2 writes): little- or big-endian after a 4-byte encapsulation
header; a primitive of size k is aligned to ``min(k, 8)`` bytes relative to the byte after that
header; strings are a uint32 length that counts a terminating NUL, then the bytes; sequences are
a uint32 count then the elements (aligned only when there are elements); an empty struct holds
one uint8. ROS 1: packed little-endian, no alignment, strings are a uint32 length without NUL.

What to extract is given by selectors (:mod:`wrenchid.logs.wire.selectors`); each yields an
``(n, k)`` column block.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from wrenchid.errors import LogError
from wrenchid.logs.wire.layout import (
    EMPTY_STRUCT_MEMBER,
    Layouts,
    Node,
    Op,
    Terminal,
    Var,
    match_leaf,
)
from wrenchid.logs.wire.msgdef import PRIMITIVE_SIZES, FieldDef, MsgRegistry
from wrenchid.logs.wire.selectors import Selector, extract

__all__ = [
    "Batch",
    "BulkDecoder",
    "MessageDecoder",
    "Wire",
    "byte_view",
    "stack_columns",
]

Wire = Literal["cdr", "ros1"]
IntArray = NDArray[np.int64]



class _Overrun(Exception):
    pass


_STRUCT_CODES = {
    "bool": "?", "byte": "B", "char": "B", "int8": "b", "uint8": "B", "int16": "h",
    "uint16": "H", "int32": "i", "uint32": "I", "int64": "q", "uint64": "Q", "float32": "f",
    "float64": "d",
}


class MessageDecoder:
    """Decode single messages into nested dicts.

    Args:
        reg: the message definitions.
        wire: ``cdr`` or ``ros1``.
        big_endian: CDR encapsulation kind 0 (big-endian).
    """

    def __init__(self, reg: MsgRegistry, wire: Wire, big_endian: bool = False) -> None:
        self.reg = reg
        self.cdr = wire == "cdr"
        order = ">" if big_endian else "<"
        self._order = order
        self._struct = {p: struct.Struct(order + c) for p, c in _STRUCT_CODES.items()}
        if reg.dialect == "ros1":
            self._struct["byte"] = struct.Struct(order + "b")
        self._u32 = struct.Struct(order + "I")

    def decode(self, buf: Any, start: int = 0, size: int | None = None) -> dict[str, Any]:
        """Decode the message whose body is ``buf[start:start + size]``.

        For CDR, ``start`` is the first byte after the 4-byte encapsulation header.

        Raises:
            LogError: the message is shorter than its type needs.
        """
        end = len(buf) if size is None else start + size
        try:
            value, _ = self._struct_value(buf, start, start, end, self.reg.root, 0)
        except _Overrun:
            raise LogError(f"message of {self.reg.root} is shorter than its type needs "
                           f"({end - start} bytes)") from None
        except (UnicodeDecodeError, struct.error, ValueError) as err:
            raise LogError(f"message of {self.reg.root} is corrupt ({err})") from None
        return value

    def _align(self, pos: int, base: int, k: int) -> int:
        if self.cdr and k > 1:
            k = min(k, 8)
            return base + (pos - base + k - 1) // k * k
        return pos

    def _struct_value(
        self, buf: Any, pos: int, base: int, end: int, name: str, depth: int
    ) -> tuple[dict[str, Any], int]:
        if depth > 64:
            raise LogError(f"message of {self.reg.root} nests types too deeply")
        md = self.reg.get(name)
        out: dict[str, Any] = {}
        if not md.fields and self.cdr:
            if pos + 1 > end:
                raise _Overrun
            return out, pos + 1
        for f in md.fields:
            out[f.name], pos = self._field(buf, pos, base, end, f, depth)
        return out, pos

    def _count(self, buf: Any, pos: int, base: int, end: int) -> tuple[int, int]:
        pos = self._align(pos, base, 4)
        if pos + 4 > end:
            raise _Overrun
        return int(self._u32.unpack_from(buf, pos)[0]), pos + 4

    def _field(
        self, buf: Any, pos: int, base: int, end: int, f: FieldDef, depth: int
    ) -> tuple[Any, int]:
        if f.array is None:
            return self._one(buf, pos, base, end, f, depth)
        if f.array >= 0:
            n = f.array
        else:
            n, pos = self._count(buf, pos, base, end)
        if f.complex or f.is_string:
            if n * self.reg.min_size(f) > end - pos:
                raise _Overrun
            elem = f.element()
            items = []
            for _ in range(n):
                v, pos = self._one(buf, pos, base, end, elem, depth)
                items.append(v)
            return items, pos
        k = PRIMITIVE_SIZES[f.type]
        if n:
            pos = self._align(pos, base, k)
        if pos + k * n > end:
            raise _Overrun
        code = self._order + self.reg.numpy_code(f.type)
        arr = np.frombuffer(buf, dtype=code, count=n, offset=pos).copy() if n else np.empty(
            0, dtype=code)
        if f.type == "bool":
            arr = arr.astype(bool)
        return arr, pos + k * n

    def _one(
        self, buf: Any, pos: int, base: int, end: int, f: FieldDef, depth: int
    ) -> tuple[Any, int]:
        if f.complex:
            return self._struct_value(buf, pos, base, end, f.type, depth + 1)
        if f.is_string:
            if f.type == "wstring":
                raise LogError(f"message of {self.reg.root}: wstring fields are not decodable")
            n, pos = self._count(buf, pos, base, end)
            if pos + n > end:
                raise _Overrun
            raw = bytes(buf[pos:pos + n])
            if self.cdr and raw.endswith(b"\x00"):
                raw = raw[:-1]
            return raw.decode("utf-8", errors="replace"), pos + n
        st = self._struct[f.type]
        pos = self._align(pos, base, st.size)
        if pos + st.size > end:
            raise _Overrun
        return st.unpack_from(buf, pos)[0], pos + st.size


# --------------------------------------------------------------------------------------------
# the bulk decoder


def byte_view(buf: Any, code: str | np.dtype[Any]) -> NDArray[Any]:
    """A read-only view of ``buf`` where element ``i`` is the value of type ``code`` at byte ``i``.

    Element strides of one byte let one fancy index gather values at any (unaligned) offsets.
    """
    dt = np.dtype(code)
    n = len(buf) - dt.itemsize + 1
    if n <= 0:
        return np.empty(0, dtype=dt)
    return np.ndarray((n,), dtype=dt, buffer=buf, offset=0, strides=(1,))


class _Views:
    def __init__(self, buf: Any) -> None:
        self.buf = buf
        self.cache: dict[str, NDArray[Any]] = {}

    def __call__(self, code: str) -> NDArray[Any]:
        v = self.cache.get(code)
        if v is None:
            v = byte_view(self.buf, code)
            self.cache[code] = v
        return v

    def take(self, code: str, pos: NDArray[np.int64]) -> NDArray[Any]:
        """Values of type ``code`` at byte offsets ``pos`` (copied as opaque bytes: fast)."""
        dt = np.dtype(code)
        return self(f"V{dt.itemsize}")[pos].view(dt)


@dataclass
class Batch:
    """The columns decoded from one batch of messages.

    Attributes:
        rows: (m,) indices, into the batch, of the messages that were decoded (sorted).
        columns: one ``(m, k)`` array per selector; native dtype when uniform, else float64
            with NaN where a message had fewer elements.
        fallback: messages decoded one by one (their layout did not fit a group).
        failed: messages that could not be decoded at all.
        error: the first decoding error, for the issue message.
    """

    rows: IntArray
    columns: list[NDArray[Any]]
    fallback: int = 0
    failed: int = 0
    error: str | None = None


def stack_columns(pieces: Sequence[NDArray[Any]]) -> NDArray[Any]:
    """Concatenate ``(n_i, k_i)`` blocks; a common dtype and width, else float64 NaN-padded."""
    if not pieces:
        return np.empty((0, 0), dtype=np.float64)
    if len(pieces) == 1:
        return pieces[0]
    widths = {p.shape[1] for p in pieces}
    dtypes = {p.dtype for p in pieces}
    if len(widths) == 1 and len(dtypes) == 1:
        return np.concatenate(pieces, axis=0)
    w = max(widths)
    out = np.full((sum(p.shape[0] for p in pieces), w), np.nan)
    r = 0
    for p in pieces:
        out[r:r + p.shape[0], :p.shape[1]] = p
        r += p.shape[0]
    return out


_Group = tuple[Node, IntArray, IntArray, IntArray, IntArray]
"""Messages sharing a layout node: (node, rows, body starts, ends, sizes)."""


class BulkDecoder:
    """Decode the selected fields of many messages of one type at once.

    Args:
        reg: the message definitions.
        wire: ``cdr`` or ``ros1``.
        selectors: what to extract (see :mod:`~wrenchid.logs.wire.selectors`); checked with
            :func:`~wrenchid.logs.wire.selectors.resolve_selector` by the caller.
        big_endian: CDR encapsulation kind 0.
    """

    def __init__(self, reg: MsgRegistry, wire: Wire, selectors: Sequence[Selector],
                 big_endian: bool = False) -> None:
        self.reg = reg
        self.wire: Wire = wire
        self.selectors = tuple(selectors)
        self.big_endian = big_endian
        self._order = ">" if big_endian else "<"
        self._layouts = Layouts(reg, wire == "cdr")
        self._general = MessageDecoder(reg, wire, big_endian)
        self._pad = 3 if wire == "cdr" else 0
        self._u4 = self._order + "u4"

    def decode(self, buf: Any, starts: NDArray[np.int64], sizes: NDArray[np.int64]) -> Batch:
        """Decode the messages whose bodies are ``buf[starts[i]:starts[i] + sizes[i]]``.

        For CDR the bodies start after the 4-byte encapsulation header.

        Args:
            buf: a bytes-like object holding the messages (e.g. one decompressed chunk).
            starts: (n,) int64 body offsets into ``buf``.
            sizes: (n,) int64 body sizes (bytes).

        Returns:
            The decoded columns; messages that fit no layout are decoded one by one.
        """
        starts = np.asarray(starts, dtype=np.int64)
        sizes = np.asarray(sizes, dtype=np.int64)
        views = _Views(buf)
        pieces: list[list[NDArray[Any]]] = [[] for _ in self.selectors]
        piece_rows: list[IntArray] = []
        slow: list[IntArray] = []
        for node, idx, st in self._groups(views, len(buf), starts, sizes, slow):
            for si, (ops, code, width) in enumerate(self._plan(node)):
                pieces[si].append(self._gather(views, st, ops, code, width))
            piece_rows.append(idx)
        fallback = failed = 0
        error: str | None = None
        if slow:
            fallback, failed, error = self._decode_slow(buf, starts, sizes,
                                                        np.sort(np.concatenate(slow)),
                                                        pieces, piece_rows)
        return self._batch(pieces, piece_rows, fallback, failed, error)

    def _groups(self, views: _Views, n_buf: int, starts: IntArray, sizes: IntArray,
                slow: list[IntArray]) -> Iterator[tuple[Terminal, IntArray, IntArray]]:
        """The messages split by layout: ``(layout, rows, body starts)`` per group whose sizes
        fit its layout; the rows that fit no layout are appended to ``slow``. Whole-array
        operations only: a group is ``(layout node, rows, their starts, ends, sizes)``."""
        ends = starts + sizes
        n = starts.shape[0]
        work: list[_Group]
        if n and (int(starts.min()) < 0 or int(sizes.min()) < 0 or int(ends.max()) > n_buf):
            inside = (starts >= 0) & (ends <= n_buf) & (sizes >= 0)
            slow.append(np.flatnonzero(~inside))
            sel = np.flatnonzero(inside)
            work = [(self._layouts.root, sel, starts[sel], ends[sel], sizes[sel])]
        else:
            work = [(self._layouts.root, np.arange(n), starts, ends, sizes)]
        while work:
            node, idx, st, sz = self._descend(views, work.pop(), work, slow)
            if not isinstance(node, Terminal) or not idx.size:
                continue
            extra = sz - node.end
            if int(extra.min()) < 0 or int(extra.max()) > self._pad:
                ok = (extra >= 0) & (extra <= self._pad)
                slow.append(idx[~ok])
                idx, st = idx[ok], st[ok]
                if not idx.size:
                    continue
            yield node, idx, st

    def _descend(self, views: _Views, group: _Group, work: list[_Group], slow: list[IntArray]
                 ) -> tuple[Node, IntArray, IntArray, IntArray]:
        """Follow a group down the layout trie while all its messages have the same lengths;
        where they differ, the group splits into ``work``. Messages whose lengths run past
        their size go to ``slow``. Returns the node reached, rows, starts and sizes."""
        node, idx, st, en, sz = group
        while isinstance(node, Var) and idx.size:
            pos = st + node.offset
            room = en - pos - 4  # bytes after the uint32 length
            if int(room.min()) < 0:
                keep = room >= 0
                slow.append(idx[~keep])
                idx, st, en, sz, pos, room = (a[keep] for a in (idx, st, en, sz, pos, room))
                if not idx.size:
                    break
            vals = views.take(self._u4, pos).astype(np.int64)
            per = 1 if node.kind == "s" else self.reg.min_size(node.field)
            if int((vals * per - room).max()) > 0:  # more elements than bytes left
                keep = vals * per <= room
                slow.append(idx[~keep])
                idx, st, en, sz, vals = (a[keep] for a in (idx, st, en, sz, vals))
                if not idx.size:
                    break
            lo, hi = int(vals.min()), int(vals.max())
            if lo == hi:
                node = self._layouts.child(node, lo)
                continue
            for v in np.unique(vals):
                m = vals == v
                work.append((self._layouts.child(node, int(v)), idx[m], st[m], en[m], sz[m]))
            idx = idx[:0]
        return node, idx, st, sz

    def _decode_slow(self, buf: Any, starts: IntArray, sizes: IntArray, rows: IntArray,
                     pieces: list[list[NDArray[Any]]], piece_rows: list[IntArray]
                     ) -> tuple[int, int, str | None]:
        """Decode ``rows`` one by one with :class:`MessageDecoder`, appending their columns
        (float64, NaN-padded) to ``pieces``; returns (decoded, failed, first error)."""
        nsel = len(self.selectors)
        failed = 0
        error: str | None = None
        good: list[int] = []
        values: list[list[list[float]]] = [[] for _ in range(nsel)]
        for r in rows.tolist():
            try:
                msg = self._general.decode(buf, int(starts[r]), int(sizes[r]))
                vals_r = [extract(msg, sel) for sel in self.selectors]
            except (LogError, KeyError, IndexError) as err:
                failed += 1
                error = error or str(err)
                continue
            good.append(r)
            for si in range(nsel):
                values[si].append(vals_r[si])
        if good:
            piece_rows.append(np.asarray(good, dtype=np.int64))
            for si in range(nsel):
                w = max(len(v) for v in values[si])
                arr = np.full((len(good), w), np.nan)
                for i, v in enumerate(values[si]):
                    arr[i, :len(v)] = v
                pieces[si].append(arr)
        return len(good), failed, error

    def _batch(self, pieces: list[list[NDArray[Any]]], piece_rows: list[IntArray],
               fallback: int, failed: int, error: str | None) -> Batch:
        """The decoded pieces joined, rows in ascending order."""
        nsel = len(self.selectors)
        if not piece_rows:
            return Batch(np.empty(0, dtype=np.int64),
                         [np.empty((0, 0)) for _ in range(nsel)], fallback, failed, error)
        rows = np.concatenate(piece_rows) if len(piece_rows) > 1 else piece_rows[0]
        order = None
        if len(piece_rows) > 1:
            order = np.argsort(rows, kind="stable")
            rows = rows[order]
        columns = []
        for si in range(nsel):
            col = stack_columns(pieces[si])
            columns.append(col[order] if order is not None else col)
        return Batch(rows, columns, fallback, failed, error)

    def _plan(self, term: Terminal) -> list[tuple[list[Op], str, int]]:
        if term.plan is not None:
            return term.plan
        plan: list[tuple[list[Op], str, int]] = []
        for sel in self.selectors:
            ops: list[Op] = []
            for leaf in term.leaves:
                if leaf.prim == "string" or leaf.path[-1] == EMPTY_STRUCT_MEMBER:
                    continue
                m = match_leaf(sel, leaf)
                if m is False:
                    continue
                code = self._order + self.reg.numpy_code(leaf.prim)
                k = PRIMITIVE_SIZES[leaf.prim]
                if m is True:
                    off, count = leaf.offset, (leaf.count or 1)
                else:
                    off, count = leaf.offset + k * int(m), 1
                last = ops[-1] if ops else None
                if (last is not None and last.code == code
                        and last.offset + last.size * last.count == off):
                    last.count += count
                else:
                    ops.append(Op(off, code, k, count))
            codes = {op.code for op in ops}
            code = codes.pop() if len(codes) == 1 else "f8"
            plan.append((ops, code, sum(op.count for op in ops)))
        term.plan = plan
        return plan

    @staticmethod
    def _gather(views: _Views, base: IntArray, ops: list[Op], code: str,
                width: int) -> NDArray[Any]:
        # each op copies its count * size contiguous bytes per message as one opaque element
        # (a "V" dtype with one-byte strides over the buffer), then reinterprets them
        n = base.shape[0]
        if len(ops) == 1:
            op = ops[0]
            block = views(f"V{op.count * op.size}")[base + op.offset]
            return block.view(op.code).reshape(n, op.count)
        out = np.empty((n, width), dtype=code)
        col = 0
        for op in ops:
            block = views(f"V{op.count * op.size}")[base + op.offset]
            out[:, col:col + op.count] = block.view(op.code).reshape(n, op.count)
            col += op.count
        return out


