"""ArduPilot DataFlash (``.bin``) logs at the byte level: record boundaries and bulk decoding.

A DataFlash log is a sequence of records ``A3 95 id payload``. Record ``id`` 128 (``FMT``)
defines a message type: its id, the record length (header included), a 4-character name, a
format string of one character per field and the comma-separated field names. ``FMTU`` adds one
unit and one multiplier character per field, resolved through the ``UNIT`` and ``MULT`` records;
the unit ``#`` marks the instance field (``IMU.I``, ``ESC.Instance``, ``XKF1.C``).

Format characters (ArduPilot's logger, all little-endian, packed):

====  ==================  ====  =================================
b     int8                c     int16 × 0.01
B     uint8               C     uint16 × 0.01
h     int16               e     int32 × 0.01
H     uint16              E     uint32 × 0.01
i     int32               L     int32 × 1e-7 (latitude/longitude, degrees)
I     uint32              M     uint8 flight mode
q     int64               n     char[4]
Q     uint64              N     char[16]
f     float32             Z     char[64]
d     float64             a     int16[32]
g     float16
====  ==================  ====  =================================

:func:`scan` walks the records in one compiled pass (records of one id have one length, so the
walk jumps from header to header), learning lengths from the ``FMT`` records as it meets them.
Where the next bytes are not a record header it skips byte by byte to the next ``A3 95`` whose id
is known *and* whose record is followed by another header (or the end of the file), and notes the
skipped region; the record just before a skipped region is left out as well, since its end
may be where the damage starts (an FMT record there is kept: its definition stands). Records are
then grouped by id; a field is decoded for all records of its id at once, on first use: one
compiled pass gathers its bytes, read through the field's dtype at the offset the message's
packed structured dtype gives it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from wrenchid.errors import LogError

__all__ = [
    "FMT_ID",
    "FORMAT_CHARS",
    "MessageType",
    "Records",
    "Scan",
    "scan",
]

IntArray = NDArray[np.int64]
ByteArray = NDArray[np.uint8]

FMT_ID = 128
"""Record id of ``FMT``, the one message whose layout is fixed."""
_FMT_LENGTH = 89
_HEAD1, _HEAD2 = 0xA3, 0x95

FORMAT_CHARS: dict[str, tuple[str, float | None]] = {
    "b": ("i1", None), "B": ("u1", None), "h": ("<i2", None), "H": ("<u2", None),
    "i": ("<i4", None), "I": ("<u4", None), "q": ("<i8", None), "Q": ("<u8", None),
    "f": ("<f4", None), "d": ("<f8", None), "g": ("<f2", None),
    "c": ("<i2", 100.0), "C": ("<u2", 100.0), "e": ("<i4", 100.0), "E": ("<u4", 100.0),
    "L": ("<i4", 1e7), "M": ("u1", None),
    "n": ("S4", None), "N": ("S16", None), "Z": ("S64", None), "a": ("(32,)<i2", None),
}
"""Format character -> (numpy dtype, divisor applied on decoding or None). Dividing by 100 or
1e7 (rather than multiplying by 0.01 or 1e-7) gives the double nearest the decimal value."""

_TEXT_CHARS = frozenset("nNZ")
_INT_CHARS = frozenset("bBhHiIM")

_SIZES = np.full(256, -1, dtype=np.int64)
for _c, (_dt, _) in FORMAT_CHARS.items():
    _SIZES[ord(_c)] = np.dtype(_dt).itemsize


@dataclass(frozen=True)
class MessageType:
    """One ``FMT`` definition.

    Attributes:
        type_id: the record id (0..255).
        name: message name, e.g. ``IMU``.
        length: record length in bytes, the 3-byte header included.
        format: one format character per field.
        columns: field names, one per format character.
        offset: file offset of the defining ``FMT`` record.
        units: unit label per field from ``FMTU``/``UNIT`` ('' unknown), or None without FMTU.
        mults: multiplier per field from ``FMTU``/``MULT`` (None: none given), or None.
        instance_field: name of the instance field, or None.
    """

    type_id: int
    name: str
    length: int
    format: str
    columns: tuple[str, ...]
    offset: int
    units: tuple[str, ...] | None = None
    mults: tuple[float | None, ...] | None = None
    instance_field: str | None = None

    @property
    def decodable(self) -> bool:
        """Whether every format character is known."""
        return all(c in FORMAT_CHARS for c in self.format)

    def char(self, column: str) -> str:
        """The format character of a field."""
        return self.format[self.columns.index(column)]

    def dtype(self) -> np.dtype[np.void]:
        """The packed structured dtype of a record's payload (fields ``f0``, ``f1``...)."""
        return np.dtype([(f"f{i}", FORMAT_CHARS[c][0]) for i, c in enumerate(self.format)])


@dataclass
class Records:
    """All records of one message type, decoded column by column on first use.

    A field is gathered from every record in one compiled pass and read through its numpy
    dtype, at the offset the message's packed structured dtype gives it: no Python object per
    record, and the fields nobody asks for are never copied.

    Attributes:
        mtype: the definition.
        offsets: (n,) file offsets of the records, in file order.
        buf: the whole file.
    """

    mtype: MessageType
    offsets: IntArray
    buf: ByteArray = field(repr=False)
    _cache: dict[str, NDArray[Any]] = field(default_factory=dict, repr=False)
    _dtype: np.dtype[np.void] | None = field(default=None, repr=False)
    _heads: tuple[NDArray[np.uint64], ByteArray] | None = field(default=None, repr=False)

    def __len__(self) -> int:
        return int(self.offsets.shape[0])

    def has(self, column: str) -> bool:
        """Whether the message has a field ``column``."""
        return column in self.mtype.columns

    def numeric(self, column: str) -> bool:
        """Whether field ``column`` holds numbers (not text)."""
        return self.mtype.char(column) not in _TEXT_CHARS

    def raw(self, column: str) -> NDArray[Any]:
        """Field ``column`` as stored: (n,) of its dtype (``a``: (n, 32) int16; texts: bytes
        without their trailing NULs)."""
        key = "raw:" + column
        got = self._cache.get(key)
        if got is None:
            if self._dtype is None:
                self._dtype = self.mtype.dtype()
            fdt, off = self._dtype.fields[f"f{self.mtype.columns.index(column)}"][:2]  # type: ignore[index]
            got = self._from_heads(fdt, off)
            if got is None:
                rows = _gather(self.buf, self.offsets, 3 + off, fdt.itemsize)
                got = rows.reshape(-1).view(fdt.base).reshape(len(self), *fdt.shape)
            self._cache[key] = got
        return got

    def _from_heads(self, fdt: np.dtype[Any], off: int) -> NDArray[Any] | None:
        """A 64-bit integer at payload byte 0, or a byte at 8, from the all-records pass."""
        if self._heads is None or fdt.shape:
            return None
        if off == 0 and fdt.itemsize == 8 and fdt.kind in "iu":
            return self._heads[0].view(fdt)
        if off == 8 and fdt.itemsize == 1 and fdt.kind in "iu":
            return self._heads[1].view(fdt)
        return None

    def values(self, column: str) -> NDArray[Any]:
        """Field ``column`` of every record, with the format's scale applied.

        Scaled characters (``c C e E L``) come back as float64; the others in their own type
        (``a`` as (n, 32) int16).
        """
        got = self._cache.get(column)
        if got is None:
            raw = self.raw(column)
            div = FORMAT_CHARS[self.mtype.char(column)][1]
            got = raw / div if div is not None else raw
            self._cache[column] = got
        return got

    def floats(self, column: str) -> NDArray[np.float64]:
        """Field ``column`` as float64 (scaled)."""
        key = "f8:" + column
        got = self._cache.get(key)
        if got is None:
            got = self._cache[key] = np.asarray(self.values(column), dtype=np.float64)
        return got

    def texts(self, column: str) -> list[str]:
        """Text field ``column`` of every record: UTF-8 (else Latin-1), cut at the first NUL."""
        return [_text(b) for b in self.raw(column).tolist()]


@dataclass
class Scan:
    """What :func:`scan` found in a file.

    Attributes:
        path: the file.
        size: its size in bytes.
        n_records: records found (``FMT`` included).
        messages: decoded records by message name.
        skipped: (start, end) file offsets of the byte ranges that were not records.
        truncated_at: offset of a last record cut by the end of the file, or None.
        truncated_name: the name of that record's message ('' when only its header is there).
        notes: (kind, message) problems met while decoding (bad FMT records, unknown format
            characters, redefinitions).
        padding: (start, byte value) of a run of one 0x00 or 0xFF byte value that ends the
            file after the last record (block-based logs are padded so), else None.
        dropped: records left out because they end where a skipped range starts (their end
            may be damaged).
    """

    path: Path
    size: int
    n_records: int
    messages: dict[str, Records]
    skipped: list[tuple[int, int]]
    truncated_at: int | None
    truncated_name: str = ""
    notes: list[tuple[str, str]] = field(default_factory=list)
    padding: tuple[int, int] | None = None
    dropped: int = 0


def _text(b: bytes) -> str:
    """A text field: UTF-8, else Latin-1 (as pymavlink reads it), cut at the first NUL."""
    try:
        s = b.decode("utf-8")
    except UnicodeDecodeError:
        s = b.decode("latin-1")
    return s.split("\0", 1)[0]


# -------------------------------------------------------------------------------------------
# The compiled walk


@njit(cache=True)
def _fmt_implied(buf: ByteArray, pos: int, sizes: IntArray) -> int:  # pragma: no cover - jit
    """Record length implied by the format string of the FMT record at ``pos`` (-1: a format
    character this reader does not know)."""
    total = 3
    for j in range(16):
        c = buf[pos + 9 + j]
        if c == 0:
            break
        s = sizes[c]
        if s < 0:
            return -1
        total += s
    return total


@njit(cache=True)
def _grow(a: IntArray, used: int) -> IntArray:  # pragma: no cover - jit
    """A copy of ``a`` twice as long (its first ``used`` entries kept)."""
    out = np.empty(max(a.size * 2, used), dtype=np.int64)
    out[:used] = a[:used]
    return out


@njit(cache=True)
def _walk(buf: ByteArray, sizes: IntArray
          ) -> tuple[IntArray, IntArray, IntArray, int]:  # pragma: no cover - jit
    """Offsets of the records, (start, end) pairs of skipped ranges, offsets of inconsistent FMT
    records, and the offset of a record cut by the end of the file (-1: none)."""
    n = buf.size
    lengths = np.full(256, -1, dtype=np.int64)
    lengths[128] = 89
    offs = np.empty(max(n // 32, 16), dtype=np.int64)
    skips = np.empty(16, dtype=np.int64)
    bad_fmt = np.empty(16, dtype=np.int64)
    k = ns = nb = 0
    pos = 0
    bad = -1
    trunc = -1
    while pos + 3 <= n:
        size = -1
        if buf[pos] == 0xA3 and buf[pos + 1] == 0x95:
            size = lengths[buf[pos + 2]]
        if size > 0 and pos + size > n:
            trunc = pos
            break
        is_fmt = size > 0 and buf[pos + 2] == 128
        fmt_ok = False
        typ = ln = 0
        if is_fmt:
            typ, ln = buf[pos + 3], buf[pos + 4]
            implied = _fmt_implied(buf, pos, sizes)
            fmt_ok = ln >= 3 and (implied < 0 or implied == ln) and (typ != 128 or ln == 89)
            if not fmt_ok and bad >= 0:
                size = -1
        if size > 0 and bad >= 0:
            # resynchronising: the record must be followed by another header (or the end)
            nxt = pos + size
            if nxt + 3 <= n:
                nid = buf[nxt + 2]
                known = lengths[nid] > 0 or (fmt_ok and nid == typ)
                if not (buf[nxt] == 0xA3 and buf[nxt + 1] == 0x95 and known):
                    size = -1
        if size < 0:
            if bad < 0:
                bad = pos
            pos += 1
            continue
        if bad >= 0:
            if ns + 2 > skips.size:
                skips = _grow(skips, ns + 2)
            skips[ns] = bad
            skips[ns + 1] = pos
            ns += 2
            bad = -1
        if is_fmt:
            if fmt_ok:
                lengths[typ] = ln
            else:
                if nb + 1 > bad_fmt.size:
                    bad_fmt = _grow(bad_fmt, nb + 1)
                bad_fmt[nb] = pos
                nb += 1
        if k == offs.size:
            offs = _grow(offs, k + 1)
        offs[k] = pos
        k += 1
        pos += size
    if trunc < 0 and bad < 0 and pos < n:
        if buf[pos] == 0xA3 and (pos + 1 == n or buf[pos + 1] == 0x95):
            trunc = pos  # the file ends inside a record header
        else:
            bad = pos
    if bad >= 0:
        if ns + 2 > skips.size:
            skips = _grow(skips, ns + 2)
        skips[ns] = bad
        skips[ns + 1] = trunc if trunc >= 0 else n
        ns += 2
    return offs[:k], skips[:ns].copy(), bad_fmt[:nb].copy(), trunc


@njit(cache=True)
def _gather(buf: ByteArray, offsets: IntArray, start: int, width: int
            ) -> ByteArray:  # pragma: no cover - jit
    """Bytes ``start`` to ``start + width`` of the records at ``offsets``, one row each."""
    out = np.empty((offsets.size, width), dtype=np.uint8)
    for i in range(offsets.size):
        o = offsets[i] + start
        for j in range(width):
            out[i, j] = buf[o + j]
    return out


@njit(cache=True)
def _bucket(buf: ByteArray, offsets: IntArray
            ) -> tuple[IntArray, NDArray[np.uint64], ByteArray, IntArray]:  # pragma: no cover
    """The records grouped by id (a counting sort, file order kept within an id): their
    offsets, payload bytes 0-7 as uint64 and payload byte 8 (the ``TimeUS`` and the instance
    field of most ArduPilot messages, read here in one pass for all), and where each id's
    group starts (257 entries)."""
    n = buf.size
    counts = np.zeros(256, dtype=np.int64)
    for i in range(offsets.size):
        counts[buf[offsets[i] + 2]] += 1
    starts = np.zeros(257, dtype=np.int64)
    for t in range(256):
        starts[t + 1] = starts[t] + counts[t]
    ptr = starts[:256].copy()
    g_off = np.empty(offsets.size, dtype=np.int64)
    g_t = np.zeros(offsets.size, dtype=np.uint64)
    g_b = np.zeros(offsets.size, dtype=np.uint8)
    for i in range(offsets.size):
        o = offsets[i]
        p = ptr[buf[o + 2]]
        ptr[buf[o + 2]] = p + 1
        g_off[p] = o
        q = o + 3
        if q + 8 <= n:
            v = np.uint64(0)
            for j in range(8):
                v |= np.uint64(buf[q + j]) << np.uint64(8 * j)
            g_t[p] = v
        if q + 9 <= n:
            g_b[p] = buf[q + 8]
    return g_off, g_t, g_b, starts


# -------------------------------------------------------------------------------------------
# Definitions


_FMT_TYPE = MessageType(FMT_ID, "FMT", _FMT_LENGTH, "BBnNZ",
                        ("Type", "Length", "Name", "Format", "Columns"), -1)


def _column_names(name: str, fmt: str, text: str, notes: list[tuple[str, str]]
                  ) -> tuple[str, ...]:
    cols = [c.strip() for c in text.split(",")] if text else []
    if len(cols) != len(fmt):
        notes.append(("corrupt", f"message {name}: {len(fmt)} format characters but "
                      f"{len(cols)} field names; the names are padded or cut to match"))
        cols = (cols + [f"field{i}" for i in range(len(cols), len(fmt))])[:len(fmt)]
    out: list[str] = []
    for i, c in enumerate(cols):
        c = c or f"field{i}"
        while c in out:
            c += "_"
        out.append(c)
    return tuple(out)


def _definitions(buf: ByteArray, fmt_offs: IntArray, bad_fmt: IntArray,
                 notes: list[tuple[str, str]]) -> dict[int, list[MessageType]]:
    """Every consistent FMT definition, by type id, in file order."""
    recs = _gather(buf, fmt_offs, 3, _FMT_LENGTH - 3).reshape(-1).view(_FMT_TYPE.dtype())
    bad = set(bad_fmt.tolist())
    defs: dict[int, list[MessageType]] = {FMT_ID: [_FMT_TYPE]}
    for off, r in zip(fmt_offs.tolist(), recs.tolist(), strict=True):
        typ, length, name_b, fmt_b, cols_b = r[0], r[1], bytes(r[2]), bytes(r[3]), bytes(r[4])
        if off in bad:
            notes.append(("corrupt", f"FMT record at byte {off} defines message id {typ} with "
                          f"length {length}, which its format {_text(fmt_b)!r} contradicts; "
                          "that definition is ignored"))
            continue
        name = _text(name_b).strip() or f"TYPE{typ}"
        fmt = _text(fmt_b)
        if typ == FMT_ID:
            continue  # the FMT layout is fixed; its self-description changes nothing
        mt = MessageType(int(typ), name, int(length), fmt,
                         _column_names(name, fmt, _text(cols_b), notes), int(off))
        prev = defs.get(mt.type_id)
        if prev and (prev[-1].length, prev[-1].format, prev[-1].columns) == \
                (mt.length, mt.format, mt.columns):
            continue
        defs.setdefault(mt.type_id, []).append(mt)
    return defs


_INSTANCE_NAMES = ("I", "Instance", "Inst", "C")
"""Instance fields of logs without FMTU: one of these names right after ``TimeUS``, as uint8."""


def _apply_units(messages: dict[str, Records]) -> None:
    """Units, multipliers and the instance field from FMTU/UNIT/MULT, else by field name."""
    units: dict[str, str] = {}
    mults: dict[str, float] = {}
    u, m, fu = messages.get("UNIT"), messages.get("MULT"), messages.get("FMTU")
    if u is not None and u.has("Id") and u.has("Label") and u.numeric("Id"):
        for i, label in zip(u.values("Id").tolist(), u.texts("Label"), strict=True):
            units[chr(int(i) & 0xFF)] = label
    if m is not None and m.has("Id") and m.has("Mult") and m.numeric("Id") and m.numeric("Mult"):
        for i, v in zip(m.values("Id").tolist(), m.values("Mult").tolist(), strict=True):
            if np.isfinite(v):
                mults[chr(int(i) & 0xFF)] = float(f"{v:.7g}")
    by_id = {r.mtype.type_id: r for r in messages.values()}
    given: dict[int, tuple[str, str]] = {}
    if fu is not None and all(fu.has(c) for c in ("FmtType", "UnitIds", "MultIds")) \
            and fu.numeric("FmtType"):
        for t, ui, mi in zip(fu.values("FmtType").tolist(), fu.texts("UnitIds"),
                             fu.texts("MultIds"), strict=True):
            given.setdefault(int(t), (ui, mi))
    for tid, rec in by_id.items():
        mt = rec.mtype
        inst: str | None = None
        if tid in given:
            ui, mi = given[tid]
            lab = tuple("" if ch in "-" else units.get(ch, "") for ch in ui.ljust(len(mt.format)))
            mul = tuple(None if mults.get(ch, 0.0) == 0.0 else mults[ch]
                        for ch in mi.ljust(len(mt.format), "-"))
            k = ui.find("#")
            if 0 <= k < len(mt.format):
                inst = mt.columns[k]
            rec.mtype = replace(mt, units=lab[:len(mt.format)], mults=mul[:len(mt.format)])
        elif len(mt.columns) > 1 and mt.columns[1] in _INSTANCE_NAMES:
            inst = mt.columns[1]
        if inst is not None and rec.mtype.char(inst) in _INT_CHARS:
            rec.mtype = replace(rec.mtype, instance_field=inst)


# -------------------------------------------------------------------------------------------


def _read(path: Path) -> ByteArray:
    try:
        size = path.stat().st_size
        if size == 0:
            raise LogError(f"{path}: the file is empty")
        buf: ByteArray = np.fromfile(path, dtype=np.uint8)
    except OSError as err:
        raise LogError(f"{path}: cannot read ({err.strerror})") from None
    return buf


def _usable(buf: ByteArray, offs: IntArray, defs: dict[int, list[MessageType]],
            notes: list[tuple[str, str]]) -> IntArray:
    """The records that their id's first definition decodes (not those of an unknown format
    character, nor those under a later, different definition of the id)."""
    ids = buf[offs + 2]
    keep = np.ones(offs.size, dtype=bool)
    for tid, dl in defs.items():
        mt = dl[0]
        if len(dl) == 1 and mt.decodable:
            continue
        sel = np.flatnonzero(ids == tid)
        if not mt.decodable:
            odd = "".join(sorted({c for c in mt.format if c not in FORMAT_CHARS}))
            notes.append(("unsupported", f"message {mt.name}: format {mt.format!r} has "
                          f"characters this reader does not know ({odd!r}); its {sel.size} "
                          "records are skipped"))
            keep[sel] = False
            continue
        seg = np.searchsorted(np.array([d.offset for d in dl]), offs[sel], side="right") - 1
        later = sel[seg > 0]
        if later.size:
            notes.append(("unsupported", f"message id {tid} ({mt.name}, {mt.format!r}) is "
                          f"redefined at byte {dl[1].offset} as {dl[1].name} {dl[1].format!r};"
                          f" its {later.size} records under the later definition are skipped"))
            keep[later] = False
    return offs if keep.all() else offs[keep]


def _group(buf: ByteArray, offs: IntArray, defs: dict[int, list[MessageType]],
           notes: list[tuple[str, str]]) -> dict[str, Records]:
    """The records of every id, by message name."""
    offs = _usable(buf, offs, defs, notes)
    g_off, head8, byte8, starts = _bucket(buf, offs)
    out: dict[str, Records] = {}
    for tid in np.flatnonzero(np.diff(starts)).tolist():
        mt = defs[tid][0]
        name = mt.name
        if name in out:
            notes.append(("other", f"message name {name} is defined for ids "
                          f"{out[name].mtype.type_id} and {tid}; the second is read as "
                          f"{name}#{tid}"))
            name = f"{name}#{tid}"
        sel = slice(int(starts[tid]), int(starts[tid + 1]))
        out[name] = Records(mt, g_off[sel], buf, _heads=(head8[sel], byte8[sel]))
    return out


def _drop_before(buf: ByteArray, offs: IntArray, pairs: list[tuple[int, int]]
                 ) -> tuple[IntArray, int]:
    """Leave out the record just before each skipped range (its end may be the damage), unless
    it is an FMT record, whose definition the walk has used already."""
    if not pairs or not offs.size:
        return offs, 0
    before = np.searchsorted(offs, np.array([a for a, _ in pairs]), side="left") - 1
    before = before[before >= 0]
    before = before[buf[offs[before] + 2] != FMT_ID]
    if not before.size:
        return offs, 0
    return np.delete(offs, before), int(before.size)


def scan(path: Path) -> Scan:
    """Find and decode every record of a DataFlash log.

    Args:
        path: the ``.bin`` file.

    Returns:
        The decoded messages and what was skipped or cut.

    Raises:
        LogError: an unreadable or empty file, or one without a consistent FMT record.
    """
    p = Path(path)
    buf = _read(p)
    offs, skips, bad_fmt, trunc = _walk(buf, _SIZES)
    notes: list[tuple[str, str]] = []
    ids = buf[offs + 2]
    defs = _definitions(buf, offs[ids == FMT_ID], bad_fmt, notes)
    if len(defs) == 1:
        why = f" ({bad_fmt.size} inconsistent ones)" if bad_fmt.size else ""
        raise LogError(f"{p}: expected an ArduPilot DataFlash log starting with FMT records "
                       f"that define its messages, found no usable FMT record{why} (not a "
                       f"DataFlash log, or cut before its format definitions; starts with "
                       f"{bytes(buf[:8].tolist())!r})")
    pairs = [(int(a), int(b)) for a, b in skips.reshape(-1, 2).tolist()]
    padding = None
    if pairs and pairs[-1][1] == buf.size:
        tail = buf[pairs[-1][0]:]
        if int(tail[0]) in (0x00, 0xFF) and bool(np.all(tail == tail[0])):
            padding = (pairs.pop()[0], int(tail[0]))
    offs, dropped = _drop_before(buf, offs, pairs)
    messages = _group(buf, offs, defs, notes)
    _apply_units(messages)
    cut_name = ""
    if trunc >= 0 and trunc + 3 <= buf.size and int(buf[trunc + 2]) in defs:
        cut_name = defs[int(buf[trunc + 2])][-1].name
    return Scan(p, int(buf.size), int(offs.size), messages, pairs,
                None if trunc < 0 else int(trunc), cut_name, notes, padding, dropped)
