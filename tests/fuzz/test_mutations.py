"""Mutated copies of small valid logs of every format, read by a bounded wrenchid process.

hypothesis cuts, flips bits in, and edits the length fields of each seed (the fields are found
from the format's published layout by :mod:`seeds`); every run must end with exit status 0 or
2, one-line errors and warnings, no traceback, no temporary file left and the inputs unchanged,
within 1.5 GB of address space and 60 s.

The default run tries :data:`DEFAULT_EXAMPLES` fixed (derandomized) mutations per seed, so that
the suite stays fast and a failure repeats. ``WRENCHID_FUZZ_EXAMPLES=N`` sets N per seed, for
this run and for the deeper, ``slow``-marked one (10 N random examples per seed), which runs
only when that variable is set::

    WRENCHID_FUZZ_EXAMPLES=300 python -m pytest -m slow tests/fuzz
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
from harness import Worker, check_run, examples, snapshot
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from seeds import (
    GAINS,
    SHARED,
    ULOG_SMALL,
    VEHICLE,
    Field,
    Seed,
    bag1_bytes,
    bag1_fields,
    bag2_files,
    csv_bytes,
    dataflash_bytes,
    dataflash_fields,
    mcap_bytes,
    mcap_fields,
    parquet_bytes,
    parquet_fields,
    replay_files,
    sqlite_fields,
    ulog_fields,
)

DEFAULT_EXAMPLES = 6
SLOW_SEEDS = {"run-json": 2}
"""Seeds whose runs take long (a report is drawn), with their default number of examples."""
INTERESTING = [0, 1, 2, 3, 7, 8, 9, 0x7F, 0x80, 0xFF, 0x100, 0x7FFF, 0xFFFF, 1 << 20, 1 << 30,
               (1 << 31) - 1, (1 << 32) - 1, 1 << 32, 1 << 40, 1 << 62, (1 << 63) - 1, 1 << 63,
               (1 << 64) - 1]
"""Values written into length fields (taken modulo the field's width)."""


def _seeds(folder: Path) -> list[tuple[Seed, str]]:
    """Each seed and the file of it that is mutated."""
    bag_sqlite = bag2_files(folder, "sqlite3")
    bag_mcap = bag2_files(folder, "mcap")
    db = next(k for k in bag_sqlite if k.endswith(".db3"))
    mc = next(k for k in bag_mcap if k.endswith(".mcap"))
    results = {f"out/{k}": v for k, v in replay_files().items()}
    csv = csv_bytes()
    inspect = ("inspect", "{in}")
    out = [
        (Seed("mcap-zstd", {"f.mcap": mcap_bytes(60)}, inspect, "f.mcap", mcap_fields),
         "f.mcap"),
        (Seed("mcap-lz4", {"f.mcap": mcap_bytes(60, "lz4")}, inspect, "f.mcap", mcap_fields),
         "f.mcap"),
        (Seed("bag1-lz4", {"f.bag": bag1_bytes(folder, 60, "lz4")}, inspect, "f.bag",
              bag1_fields), "f.bag"),
        (Seed("bag1-bz2", {"f.bag": bag1_bytes(folder, 60, "bz2")}, inspect, "f.bag",
              bag1_fields), "f.bag"),
        (Seed("bag2-sqlite3", bag_sqlite, inspect, "bag", sqlite_fields), db),
        (Seed("bag2-metadata", bag_sqlite, inspect, "bag"), "bag/metadata.yaml"),
        (Seed("bag2-mcap", bag_mcap, inspect, "bag", mcap_fields), mc),
        (Seed("csv", {"f.csv": csv}, inspect, "f.csv"), "f.csv"),
        (Seed("parquet", {"f.parquet": parquet_bytes(folder)}, inspect, "f.parquet",
              parquet_fields), "f.parquet"),
        (Seed("dataflash", {"f.bin": dataflash_bytes()}, inspect, "f.bin", dataflash_fields),
         "f.bin"),
        (Seed("vehicle", {"v.yaml": VEHICLE.read_bytes(), "f.csv": csv},
              ("inspect", "{dir}/f.csv", "--vehicle", "{in}"), "v.yaml"), "v.yaml"),
        (Seed("gains", {"g.yaml": GAINS.read_bytes()}, ("iss", "{in}", "-o", "{dir}/out"),
              "g.yaml"), "g.yaml"),
        (Seed("run-json", results, ("report", "{in}", "-o", "{dir}/r.html"), "out"),
         "out/run.json"),
    ]
    if ULOG_SMALL.is_file():
        out.append((Seed("ulog", {"f.ulg": ULOG_SMALL.read_bytes()}, inspect, "f.ulg",
                         ulog_fields), "f.ulg"))
    return out


@pytest.fixture(scope="module")
def seeds(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Seed, str]]:
    folder = tmp_path_factory.mktemp("seeds")
    return {s.name: (s, target) for s, target in _seeds(folder)}


SEED_NAMES = ["mcap-zstd", "mcap-lz4", "bag1-lz4", "bag1-bz2", "bag2-sqlite3", "bag2-metadata",
              "bag2-mcap", "csv", "parquet", "dataflash", "vehicle", "gains", "run-json",
              "ulog"]


@st.composite
def mutated(draw: st.DrawFn, data: bytes, fields: list[Field]) -> bytes:
    """``data`` cut short, with bits flipped, or with a length field rewritten."""
    kinds = ["cut", "flip", "field"] if fields else ["cut", "flip", "lines"]
    kind = draw(st.sampled_from(kinds))
    if kind == "cut":
        return data[:draw(st.integers(0, max(0, len(data) - 1)))]
    if kind == "flip":
        out = bytearray(data)
        for _ in range(draw(st.integers(1, 6))):
            i = draw(st.integers(0, len(out) - 1))
            out[i] ^= 1 << draw(st.integers(0, 7))
        return bytes(out)
    if kind == "lines":  # text: a line repeated, dropped or cut
        lines = data.split(b"\n")
        k = draw(st.integers(0, len(lines) - 1))
        edit = draw(st.sampled_from(["repeat", "drop", "widen"]))
        if edit == "repeat":
            lines[k:k] = [lines[k]] * draw(st.integers(1, 50))
        elif edit == "drop":
            del lines[k]
        else:
            lines[k] = lines[k] + b"," * draw(st.integers(1, 20000))
        return b"\n".join(lines)
    off, width = draw(st.sampled_from(fields))
    value = draw(st.sampled_from(INTERESTING) | st.integers(0, (1 << (8 * width)) - 1))
    out = bytearray(data)
    out[off:off + width] = (value % (1 << (8 * width))).to_bytes(width, "little")
    return bytes(out)


def _run_one(worker: Worker, seed: Seed, target: str, data: bytes, folder: Path) -> None:
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir()
    argv = seed.write(folder)
    (folder / target).write_bytes(data)
    before = snapshot(folder)
    run = worker.run(*argv)
    check_run(run, folder, before)


def _fuzz(name: str, n: int) -> Callable[..., None]:
    def test(seeds: dict[str, tuple[Seed, str]], worker: Worker,
             tmp_path_factory: pytest.TempPathFactory) -> None:
        if name not in seeds:
            pytest.skip(f"no seed {name} (real data folder {SHARED} absent)")
        seed, target = seeds[name]
        data = seed.files[target]
        fields = seed.fields(data) if seed.fields is not None else []
        folder = tmp_path_factory.mktemp(f"fuzz-{name}")

        @settings(max_examples=n, deadline=None, database=None, derandomize=n <= 20,
                  suppress_health_check=list(HealthCheck))
        @given(mutated(data, fields))
        def one(mut: bytes) -> None:
            _run_one(worker, seed, target, mut, folder / "case")

        one()
    return test


@pytest.mark.parametrize("name", SEED_NAMES)
def test_mutated_logs(name: str, seeds: dict[str, tuple[Seed, str]], worker: Worker,
                      tmp_path_factory: pytest.TempPathFactory) -> None:
    _fuzz(name, examples(SLOW_SEEDS.get(name, DEFAULT_EXAMPLES)))(seeds, worker, tmp_path_factory)


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("WRENCHID_FUZZ_EXAMPLES"),
                    reason="the deep run needs WRENCHID_FUZZ_EXAMPLES=N")
@pytest.mark.parametrize("name", SEED_NAMES)
def test_mutated_logs_deep(name: str, seeds: dict[str, tuple[Seed, str]], worker: Worker,
                           tmp_path_factory: pytest.TempPathFactory) -> None:
    _fuzz(name, 10 * examples(DEFAULT_EXAMPLES))(seeds, worker, tmp_path_factory)
