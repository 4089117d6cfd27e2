"""The limits on what a file may make wrenchid allocate (wrenchid.limits), bounded
decompression (logs/wire/decompress), the JSON reading limits and the output/input overlap
check of wrenchid.fileio, the decoded-column budget.

Decompressed bytes are compared with the compression libraries' own output; bombs are built
from the formats' own run-length blocks (tests/fuzz/bombs.py), so a 3 GiB expansion costs the
test a few kB.
"""

from __future__ import annotations

import bz2
import io
import os
import sys
from pathlib import Path

import lz4.frame
import numpy as np
import pytest
import zstandard

sys.path.insert(0, str(Path(__file__).parent / "fuzz"))

from bombs import bz2_zeros, lz4_zeros, zstd_zeros

from wrenchid.errors import ConfigError, DataError, LogError
from wrenchid.fileio import check_apart, loads, read_json
from wrenchid.limits import (
    BUDGET_ENV,
    RATIO_ENV,
    Limits,
    MemoryBudget,
    format_size,
    parse_size,
)
from wrenchid.logs.column_store import PREALLOCATE, ColumnStore
from wrenchid.logs.wire.decompress import (
    DecompressError,
    copy_bounded,
    decompress,
)

GIB = 1 << 30
DATA = np.random.default_rng(7).integers(0, 40, 300_000, dtype=np.uint8).tobytes()
"""Compressible like sensor data (about 2-3 times), well under every cap."""


def _compressed(kind: str, data: bytes = DATA) -> bytes:
    if kind == "zstd":
        return zstandard.ZstdCompressor().compress(data)
    if kind == "lz4":
        return bytes(lz4.frame.compress(data))
    return bz2.compress(data)


def test_sizes_parse_in_binary_units() -> None:
    assert parse_size("4096") == 4096
    assert parse_size("512M") == 512 << 20
    assert parse_size("1.5G") == 3 << 29
    assert parse_size("2GiB") == 2 * GIB
    for bad in ("", "lots", "-1G", "0"):
        with pytest.raises(ConfigError, match=BUDGET_ENV):
            parse_size(bad)
    assert format_size(512) == "512 B"
    assert format_size(3 * GIB) == "3.0 GiB"


def test_limits_come_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(BUDGET_ENV, raising=False)
    monkeypatch.delenv(RATIO_ENV, raising=False)
    assert Limits.current() == Limits()
    monkeypatch.setenv(BUDGET_ENV, "4G")
    monkeypatch.setenv(RATIO_ENV, "50")
    lim = Limits.current()
    assert (lim.budget, lim.ratio, lim.json_bytes) == (4 * GIB, 50.0, GIB)
    monkeypatch.setenv(RATIO_ENV, "0.5")
    with pytest.raises(ConfigError, match=RATIO_ENV):
        Limits.current()


def test_the_decompressed_cap_is_the_ratio_above_a_floor_and_below_the_budget() -> None:
    lim = Limits(budget=GIB, ratio=200, ratio_floor=16 << 20)
    assert lim.decompressed_cap(1000) == 16 << 20  # the floor
    assert lim.decompressed_cap(1 << 20) == 200 << 20  # the ratio
    assert lim.decompressed_cap(100 << 20) == GIB  # the budget
    assert lim.check_decompressed(200 << 20, 1 << 20) is None
    assert "200 times" in str(lim.check_decompressed((200 << 20) + 1, 1 << 20))
    assert "memory budget" in str(lim.check_decompressed(2 * GIB, 100 << 20))


@pytest.mark.parametrize("kind", ["zstd", "lz4", "bz2"])
def test_decompression_equals_the_library_and_checks_the_claim(kind: str) -> None:
    packed = _compressed(kind)
    assert decompress(kind, packed, len(DATA)) == DATA
    assert decompress(kind, packed, None) == DATA
    assert decompress(kind, packed + packed, None) == DATA + DATA  # frames / streams in a row
    with pytest.raises(DecompressError, match="more than the"):
        decompress(kind, packed, len(DATA) - 1)
    with pytest.raises(DecompressError, match=f"{len(DATA) // 2} bytes, expected|claims"):
        decompress(kind, _compressed(kind, DATA[:len(DATA) // 2]), len(DATA))
    with pytest.raises(DecompressError):
        decompress(kind, packed[:len(packed) // 2], None)  # cut inside a frame


@pytest.mark.parametrize(("kind", "bomb"), [("zstd", zstd_zeros(3 * GIB)),
                                            ("lz4", lz4_zeros(256 << 20)),
                                            ("bz2", bz2_zeros(3 * GIB))])
def test_bombs_stop_at_the_cap(kind: str, bomb: bytes) -> None:
    lim = Limits(budget=GIB, ratio=200, ratio_floor=16 << 20)
    with pytest.raises(DecompressError, match=r"claims 3\.0 GiB decompressed"):
        decompress(kind, bomb, 3 * GIB, lim)  # refused before any byte is decompressed
    with pytest.raises(DecompressError, match="200 times its"):
        decompress(kind, bomb, None, lim)  # decompressed up to the cap, then refused


def test_stored_blocks_must_hold_their_claim() -> None:
    assert decompress("none", b"abc", 3) == b"abc"
    with pytest.raises(DecompressError, match="claims 4 bytes"):
        decompress("none", b"abc", 4)
    with pytest.raises(DecompressError, match="unknown compression"):
        decompress("brotli", b"abc", 3)


def test_a_file_decompresses_to_disk_within_the_ratio() -> None:
    packed = _compressed("zstd")
    out = io.BytesIO()
    assert copy_bounded("zstd", io.BytesIO(packed), out, len(packed)) == len(DATA)
    assert out.getvalue() == DATA
    with pytest.raises(DecompressError, match="data end inside a frame"):
        copy_bounded("zstd", io.BytesIO(packed[:-20]), io.BytesIO(), len(packed))
    bomb = zstd_zeros(3 * GIB)
    with pytest.raises(DecompressError, match="times its"):
        copy_bounded("zstd", io.BytesIO(bomb), io.BytesIO(), len(bomb),
                     Limits(ratio_floor=1 << 20))


def test_the_memory_budget_names_the_file() -> None:
    b = MemoryBudget("log.mcap", Limits(budget=1000))
    b.charge(600, "the decoded messages")
    with pytest.raises(LogError, match=r"log.mcap: the decoded messages would need 1001 B"):
        b.charge(401, "the decoded messages")
    b.release(600)
    b.charge(1000, "x")


def test_a_claimed_row_count_preallocates_little() -> None:
    store = ColumnStore(1 << 43, MemoryBudget("f", Limits(budget=GIB)))  # 8 Ti rows claimed
    store.add(np.arange(10, dtype=np.float64))
    assert store.arr is not None and store.arr.nbytes <= PREALLOCATE
    np.testing.assert_array_equal(store.result(np.empty(0)), np.arange(10.0))


def test_decoded_columns_beyond_the_budget_are_an_error() -> None:
    store = ColumnStore(0, MemoryBudget("big.bag", Limits(budget=10_000)))
    store.add(np.zeros(1000))
    store.add(np.zeros(100))
    with pytest.raises(LogError, match=r"big\.bag: the decoded messages would need"):
        store.add(np.zeros(2000))


def test_json_is_read_within_size_and_depth_limits(tmp_path: Path) -> None:
    assert loads('{"a": [1, "[[[[", {"b": []}], "c": "\\\\\\"[["}', "x") == {
        "a": [1, "[[[[", {"b": []}], "c": '\\"[['}
    deep = "[" * 100_000 + "]" * 100_000
    with pytest.raises(DataError, match=r"run\.json: JSON nested 100000 levels deep"):
        loads(deep, "run.json")
    assert loads("[" * 100 + "]" * 100, "x") is not None
    with pytest.raises(DataError, match="more than the 10 B"):
        loads("[1, 2, 3, 4]", "x", limits=Limits(json_bytes=10))
    with pytest.raises(DataError, match="line 1, column 5"):
        loads("[1, ]", "x")
    p = tmp_path / "bad.json"
    p.write_bytes(b'{"a": "\xff"}')
    with pytest.raises(DataError, match=r"bad\.json: (not UTF-8|line)"):
        read_json(p)
    with pytest.raises(DataError, match="expected a JSON file"):
        read_json(tmp_path)


def test_outputs_may_not_overlap_inputs(tmp_path: Path) -> None:
    log = tmp_path / "csvlog"
    log.mkdir()
    (log / "imu.csv").write_text("t_ns,imu.accel_x\n")
    flight = tmp_path / "flight.mcap"
    flight.write_bytes(b"x")
    for out, why in [(log, "it is the input folder"), (log / "sub", "lies inside"),
                     (tmp_path, "holds the input folder")]:
        with pytest.raises(ConfigError, match=why) as err:
            check_apart(out, [log], "out_dir")
        assert err.value.param == "out_dir"
    with pytest.raises(ConfigError, match="it is the input file"):
        check_apart(flight, [flight], "output", directory=False)
    check_apart(tmp_path / "out", [log, flight], "out_dir")  # apart: fine
    check_apart(tmp_path, [flight], "out_dir")  # beside a file log: fine
    os.symlink(log, tmp_path / "link")
    with pytest.raises(ConfigError, match="it is the input folder"):
        check_apart(tmp_path / "link", [log], "out_dir")
