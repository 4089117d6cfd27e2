"""CSV logs: the wrenchid layout (one wide file or a directory of per-stream files) and
thrust-stand exports (RCbenchmark / Tyto, plain whitespace-separated sweeps).

The text is decoded tolerantly: UTF-8 with or without BOM, else Windows-1252 / latin-1;
``\\n``, ``\\r\\n`` and old-Mac ``\\r`` line endings; ``,``, ``;``, tab or whitespace separators
(a ``;`` file with decimal commas is understood); a trailing separator on every line; comment
lines starting with ``#`` before the header. The layouts themselves are in
:mod:`wrenchid.logs.tabular`; :func:`write_csv` writes the wrenchid layout.
"""

from __future__ import annotations

import io
import os
import re
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.csv as pa_csv

from wrenchid.errors import LogError
from wrenchid.logs.tabular import read_table
from wrenchid.logs.tabular.stand import STAND_HEADERLESS, read_stand
from wrenchid.logs.tabular.table import Table
from wrenchid.logs.tabular.units import split_unit
from wrenchid.logs.tabular.wrenchid_layout import finish_wrenchid, read_wrenchid
from wrenchid.recording import CANONICAL_STREAMS, Issue, ReadOptions, Recording, Series

__all__ = ["read", "read_table_file", "write_csv"]

_TIME_BASES = {"t", "time", "t_s", "t_ms", "t_us", "t_ns"}
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$|^[+-]?(inf|nan)$", re.IGNORECASE)


def read(path: Path, options: ReadOptions) -> Recording:
    """Read a CSV file or a directory of per-stream CSV files.

    Args:
        path: a ``.csv`` / ``.txt`` / ``.tsv`` file, or a directory of ``<stream>.csv`` files.
        options: read options (a ``topics`` override ``NAME=COLUMN[,COLUMN...][unit]`` picks
            columns).

    Returns:
        The Recording; ``format`` is ``csv`` for the wrenchid layout and ``rcbenchmark`` for
        thrust-stand exports.

    Raises:
        LogError: empty file, no header or time column, unknown units, ragged rows.
    """
    p = Path(path)
    if p.is_dir():
        return _read_dir(p, options)
    table = read_table_file(p)
    if table.notes.get("headerless"):
        return read_stand(table, options, layout="stand-sweep")
    return read_table(table, options, "csv")


def _read_dir(path: Path, options: ReadOptions) -> Recording:
    files = sorted(f for f in path.iterdir() if f.suffix.lower() == ".csv" and f.is_file())
    if not files:
        raise LogError(f"{path}: expected <stream>.csv files in the directory, got none")
    build = None
    for f in files:
        table = read_table_file(f)
        if table.n_rows == 0:
            raise LogError(f"{f}: expected data rows after the header, got none")
        _prefix_headers(table, f.stem)
        build = read_wrenchid(table, options, "csv", build=build, topic_name=f.name,
                              one_of_several=True)
    assert build is not None
    build.path = path
    return finish_wrenchid(build)


def _prefix_headers(table: Table, stem: str) -> None:
    """Name the columns of ``<stream>.csv`` as ``<stream>.<column>`` (the wide-file names)."""
    rename: dict[str, str] = {}
    for h in table.headers:
        name, unit = split_unit(h)
        if name.lower() in _TIME_BASES or "." in name:
            continue
        if name == stem and stem in ("thrust", "torque", "esc_signal", "voltage"):
            continue  # thrust.csv with a 'thrust' column: already the scalar stream
        rename[h] = f"{stem}.{name}" + (f"[{unit}]" if unit else "")
    if not rename:
        return
    table.headers = [rename.get(h, h) for h in table.headers]
    table.numeric = {rename.get(h, h): v for h, v in table.numeric.items()}
    table.raw_time = {rename.get(h, h): v for h, v in table.raw_time.items()}
    table.text = {rename.get(h, h): v for h, v in table.text.items()}


def _decode(path: Path) -> tuple[bytes, str, dict[str, Any]]:
    """The bytes after any BOM, their encoding, and notes (encoding, line endings)."""
    try:
        data = path.read_bytes()
    except OSError as err:
        raise LogError(f"{path}: cannot read ({err.strerror})") from None
    if not data.strip():
        raise LogError(f"{path}: the file is empty")
    notes: dict[str, Any] = {}
    if data.startswith(b"\xef\xbb\xbf"):
        data, enc = data[3:], "utf-8"
        notes["encoding"] = "utf-8-sig"
    else:
        try:
            data.decode("utf-8")
            enc = "utf-8"
        except UnicodeDecodeError:
            enc = "cp1252" if _cp1252_ok(data) else "latin-1"
        notes["encoding"] = enc
    m = re.search(rb"\r\n|\r|\n", data)
    notes["line_endings"] = {b"\r\n": "crlf", b"\r": "cr", b"\n": "lf"}[m.group()] if m else "lf"
    return data, enc, notes


_LINE = re.compile(rb"([^\r\n]*)(\r\n|\r|\n|$)")


def _cp1252_ok(data: bytes) -> bool:
    try:
        data.decode("cp1252")
    except UnicodeDecodeError:
        return False
    return True


def _sniff(header: str) -> str:
    counts = {sep: header.count(sep) for sep in (",", ";", "\t")}
    best = max(counts, key=lambda k: counts[k])
    return best if counts[best] > 0 else r"\s+"


def _cells(line: str, sep: str) -> list[str]:
    parts = line.strip().split() if sep == r"\s+" else line.split(sep)
    return [c.strip().strip('"') for c in parts]


def read_table_file(path: Path) -> Table:
    """Decode one CSV file into a :class:`~wrenchid.logs.tabular.table.Table`.

    A file whose first line is all numbers is a headerless stand sweep: it must have the five
    columns of :data:`~wrenchid.logs.tabular.stand.STAND_HEADERLESS`.

    Raises:
        LogError: empty file, duplicate column names, ragged rows, a headerless file of another
            width.
    """
    data, enc, notes = _decode(path)
    pos, lineno = 0, 1
    while True:  # skip blank lines and '#' comments before the header
        m = _LINE.match(data, pos)
        assert m is not None  # the pattern matches the empty string
        line = m.group(1).decode(enc, errors="replace")
        if line.strip() and not line.lstrip().startswith("#"):
            break
        if not m.group(2):
            raise LogError(f"{path}: the file holds no header or data (only comments)")
        pos, lineno = m.end(), lineno + 1
    line_start, line_end = pos, m.end()
    sep = _sniff(line)
    cells = _cells(line, sep)
    if sep != r"\s+" and cells and cells[-1] == "":
        cells = cells[:-1]
    headerless = all(_NUMBER.match(c) for c in cells if c) and any(cells)
    if headerless:
        if len(cells) != len(STAND_HEADERLESS):
            raise LogError(
                f"{path}: line {lineno}: no header line; expected a header with a time column "
                "(t, t_ns, t_us) or the headerless 5-column stand sweep (ESC µs, torque N·m, "
                f"thrust N, speed RPM, current A), got {len(cells)} numeric columns")
        headers = list(STAND_HEADERLESS)
        body, first_row = memoryview(data)[line_start:], lineno
        notes["headerless"] = True
    else:
        headers = cells
        body, first_row = memoryview(data)[line_end:], lineno + 1
    dup = sorted({h for h in headers if headers.count(h) > 1 and h})
    if dup:
        raise LogError(f"{path}: line {lineno}: column {dup[0]!r} appears twice")
    headers = [h if h else f"column{k}" for k, h in enumerate(headers)]
    notes["separator"] = {",": "comma", ";": "semicolon", "\t": "tab"}.get(sep, "whitespace")
    sample = [ln for ln in bytes(body[:65536]).decode(enc, errors="replace").splitlines()[:50]
              if ln.strip()]
    decimal = "."
    if sep == ";" and sample and re.search(r"\d,\d", sample[0]) and "." not in sample[0]:
        decimal = ","
        notes["decimal"] = "comma"
    names = list(headers)
    if sep != r"\s+" and any(ln.rstrip(" ").endswith(sep) for ln in sample):
        names.append("\x00trailing")  # every row ends with a separator: an empty last field
    time_cols = [h for h in headers if _is_time_header(h)]
    int_cols = [h for h in time_cols if _integer_time(h)]
    df = _parse(path, body, enc, sep, names, decimal, time_cols, int_cols, first_row,
                len(headers))
    issues = []
    fields = _last_row_cut_short(data, enc, sep, len(headers))
    if fields is not None and len(df):
        df = df.iloc[:-1]
        issues.append(Issue("truncated", "", f"{path}: the last row has {fields} of "
                            f"{len(headers)} fields and no line end (the file looks cut short); "
                            "dropped"))
    table = _to_table(path, df, headers, time_cols, notes, "csv")
    table.issues.extend(issues)
    return table


def _last_row_cut_short(data: bytes, enc: str, sep: str, width: int) -> int | None:
    """The field count of a last row that ends without a line end and has fewer fields than
    the header (a file cut short while being written or copied), else None."""
    if not data or data.endswith((b"\n", b"\r")):
        return None
    last = data[max(data.rfind(b"\n"), data.rfind(b"\r")) + 1:].decode(enc, errors="replace")
    if not last.strip():
        return None
    n = len(_cells(last, sep))
    return n if n < width else None


def _parse(path: Path, body: memoryview, enc: str, sep: str, names: list[str], decimal: str,
           time_cols: list[str], int_cols: list[str], first_row: int, width: int
           ) -> pd.DataFrame:
    """pandas' C parser on the data rows; integer time columns parsed exactly (nullable)."""
    dtype: dict[str, Any] = dict.fromkeys(int_cols, "Int64")
    for attempt in (0, 1):
        try:
            return pd.read_csv(
                io.BytesIO(body), sep=sep, header=None, names=names, index_col=False,
                dtype=dtype, decimal=decimal, skip_blank_lines=True, engine="c",
                low_memory=False, quotechar='"', encoding=enc, encoding_errors="replace",
            )
        except pd.errors.ParserError as err:
            m = re.search(r"Expected (\d+) fields in line (\d+), saw (\d+)", str(err))
            if m:
                line = first_row + int(m.group(2)) - 1
                raise LogError(f"{path}: line {line}: expected {width} fields as in the "
                               f"header, got {m.group(3)}") from None
            raise LogError(f"{path}: cannot parse the rows ({err})") from None
        except (ValueError, TypeError) as err:
            if attempt == 0 and int_cols:
                dtype = dict.fromkeys(time_cols, str)  # not integers after all: exact text
                continue
            raise LogError(f"{path}: cannot parse the rows ({err})") from None
        except pd.errors.EmptyDataError:
            return pd.DataFrame({n: pd.Series(dtype=float) for n in names})
    raise AssertionError("unreachable")


def _integer_time(h: str) -> bool:
    name, unit = split_unit(h)
    base = name.strip().lower()
    u = unit.strip().lower().replace("µ", "u").replace("μ", "u")
    return base in ("t_ns", "t_us") or u in ("ns", "us")


def _is_time_header(h: str) -> bool:
    name, _ = split_unit(h)
    base = re.sub(r"\s*\(.*\)\s*$", "", name).strip().lower()
    return base in _TIME_BASES


def _to_table(path: Path, df: pd.DataFrame, headers: list[str], time_cols: list[str],
              notes: dict[str, Any], container: str) -> Table:
    numeric: dict[str, np.ndarray[Any, np.dtype[np.float64]]] = {}
    raw_time: dict[str, np.ndarray[Any, Any]] = {}
    text: dict[str, int] = {}
    issues: list[Issue] = []
    for h in headers:
        col = df[h]
        if h in time_cols:
            if isinstance(col.dtype, pd.Int64Dtype):
                if col.hasnans:
                    raw_time[h] = np.array([None if v is pd.NA else int(v) for v in col],
                                           dtype=object)
                else:
                    raw_time[h] = col.to_numpy(dtype=np.int64)
                continue
            raw = col.to_numpy()
            if raw.dtype == object:
                comma = notes.get("decimal") == "comma"
                filled = np.array(["" if (v is None or v != v) else
                                   (str(v).replace(",", ".") if comma else str(v))
                                   for v in raw], dtype=object)
                raw_time[h] = filled
            else:
                raw_time[h] = raw
            continue
        if col.dtype.kind in "fiub":
            numeric[h] = col.to_numpy(dtype=np.float64, na_value=np.nan)
            continue
        conv = pd.to_numeric(col, errors="coerce")
        nonempty = int(col.notna().sum())
        ok = int(conv.notna().sum())
        if nonempty and ok == 0:
            text[h] = nonempty
            continue
        if ok < nonempty:
            bad = np.flatnonzero((col.notna() & conv.isna()).to_numpy())
            issues.append(Issue(
                "nonfinite", h, f"{path}: column {h!r}: {bad.size} cell(s) are not numbers "
                f"(first {str(col.iloc[bad[0]])!r} in data row {int(bad[0]) + 1}); read as "
                "missing"))
        numeric[h] = conv.to_numpy(dtype=np.float64, na_value=np.nan)
    return Table(path=path, headers=headers, numeric=numeric, raw_time=raw_time, text=text,
                 n_rows=len(df), container=container, notes=notes, issues=issues)


# -------------------------------------------------------------------------------------------
# Writing


def write_csv(path: str | Path, streams: Mapping[str, Series], *, wide: bool = True) -> None:
    """Write streams in the wrenchid CSV layout, atomically.

    Args:
        path: the file (``wide=True``) or directory (``wide=False``) to write.
        streams: ``{name: Series}`` in canonical units and frames (e.g. ``Recording.streams``).
        wide: one file with a ``t_ns`` column and ``<stream>.<column>`` columns (cells are empty
            where a stream has no sample at that stamp); else a directory of ``<stream>.csv``
            files, each with ``t_ns`` and the stream's columns.

    The output is written under a temporary name next to ``path`` and renamed at the end, so a
    failure leaves no half-written file. Floats are written with round-trip precision and stamps
    as integer nanoseconds, so reading the output back gives the same arrays.

    Raises:
        LogError: no streams, or a stream name that is not a valid file/column name.
    """
    out = Path(path)
    if not streams:
        raise LogError(f"{out}: expected at least one stream to write, got none")
    for name in streams:
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_-]*", name):
            raise LogError(f"{out}: stream name {name!r} cannot be a CSV column prefix; expected "
                           "letters, digits, '_' or '-'")
    out.parent.mkdir(parents=True, exist_ok=True)
    if wide:
        fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent)
        os.close(fd)
        try:
            _write_table(Path(tmp), *_wide_columns(streams))
            os.replace(tmp, out)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return
    tmpdir = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    try:
        for name, s in streams.items():
            headers = ["t_ns", *(_column_header(name, c, s, prefix=False) for c in s.columns)]
            _write_table(tmpdir / f"{name}.csv", headers,
                         [s.t_ns, *(s.values[:, j] for j in range(s.values.shape[1]))])
        if out.exists():
            old = out.parent / f".{out.name}.old-{os.getpid()}"
            os.replace(out, old)
            os.replace(tmpdir, out)
            if old.is_dir():
                shutil.rmtree(old, ignore_errors=True)
            else:
                old.unlink(missing_ok=True)
        else:
            os.replace(tmpdir, out)
    except BaseException:
        shutil.rmtree(tmpdir, ignore_errors=True)
        raise


def _write_table(path: Path, headers: list[str], columns: list[np.ndarray[Any, Any]]) -> None:
    """Header line, then the rows by pyarrow's CSV writer: shortest round-trip floats, NaN as
    an empty cell, integer stamps as integers."""
    arrays = [pa.array(c, from_pandas=True) for c in columns]
    table = pa.table(arrays, names=[f"c{i}" for i in range(len(arrays))])
    with path.open("wb") as fh:
        fh.write((",".join(headers) + "\n").encode("utf-8"))
        pa_csv.write_csv(table, fh, write_options=pa_csv.WriteOptions(
            include_header=False, quoting_style="none"))


def _column_header(stream: str, column: str, s: Series, *, prefix: bool) -> str:
    """``stream.column`` (or ``column``) with a unit suffix where the unit is not the default."""
    unit = ""
    if stream not in CANONICAL_STREAMS:
        unit = s.unit
    elif stream == "actuator_command" and s.unit == "rad/s":
        unit = "rad/s"
    unit = unit.replace("[", "(").replace("]", ")").replace(",", ";")
    if stream in ("thrust", "torque", "esc_signal", "voltage") and column == stream and prefix:
        name = stream
    else:
        name = f"{stream}.{column}" if prefix else column
    return name + (f"[{unit}]" if unit else "")


def _wide_columns(streams: Mapping[str, Series]
                  ) -> tuple[list[str], list[np.ndarray[Any, Any]]]:
    stamps = np.unique(np.concatenate([s.t_ns for s in streams.values()]))
    headers = ["t_ns"]
    cols: list[np.ndarray[Any, Any]] = [stamps]
    for name, s in streams.items():
        idx = np.searchsorted(stamps, s.t_ns)
        for j, c in enumerate(s.columns):
            col = np.full(stamps.shape[0], np.nan)
            col[idx] = s.values[:, j]
            headers.append(_column_header(name, c, s, prefix=True))
            cols.append(col)
    return headers, cols
