"""Hostile YAML: every limit of wrenchid.yamlfile is one error naming the file and the line,
reached fast and in little memory, and ordinary files are read as before."""

from __future__ import annotations

import os
import resource
import time
from pathlib import Path

import pytest
import yaml

import wrenchid.yamlfile as yf
from wrenchid.errors import ConfigError, VehicleError
from wrenchid.vehicle import load_vehicle
from wrenchid.yamlfile import MAX_ALIASES, MAX_DEPTH, read_yaml

DATASETS = Path(__file__).resolve().parents[1] / "datasets"


@pytest.fixture(params=["libyaml", "python"], autouse=True)
def parser(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """Every test with libyaml's parser (PyYAML's wheels have it) and with the pure-Python one
    (the fallback)."""
    if request.param == "python":
        monkeypatch.setattr(yf, "_CParser", None)
    else:
        assert yf._CParser is not None, "PyYAML without libyaml"
    return str(request.param)


def _bomb(levels: int, width: int = 9) -> str:
    """The 'billion laughs': each level lists the previous one ``width`` times."""
    text = "a0: &a0 [" + ", ".join(['"lol"'] * width) + "]\n"
    for i in range(1, levels):
        text += f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]\n"
    return text


def _read(tmp_path: Path, text: str) -> object:
    p = tmp_path / "f.yaml"
    p.write_text(text)
    return read_yaml(p, ConfigError, "the gains file")


def test_an_alias_bomb_is_refused_at_once(tmp_path: Path) -> None:
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.process_time()
    with pytest.raises(ConfigError, match=r"f\.yaml: line 1: refused: aliases expand it to "
                                          r"\d+ nodes"):
        _read(tmp_path, _bomb(12))
    assert time.process_time() - t0 < 5.0  # measured 0.03 s; PyYAML alone would not stop
    grown_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    assert grown_kib < 200_000


def test_aliases_that_expand_modestly_are_fine(tmp_path: Path) -> None:
    doc = _read(tmp_path, "base: &b {k_t: 1.0e-6}\nmain: *b\nlower: *b\n")
    assert doc == {"base": {"k_t": 1e-6}, "main": {"k_t": 1e-6}, "lower": {"k_t": 1e-6}}


def test_too_many_aliases(tmp_path: Path) -> None:
    text = "x: &x 1\ny: [" + ", ".join(["*x"] * (MAX_ALIASES + 1)) + "]\n"
    with pytest.raises(ConfigError, match=f"more than {MAX_ALIASES} aliases"):
        _read(tmp_path, text)


def test_deep_nesting_is_one_line_not_a_recursion_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=f"nested more than {MAX_DEPTH} levels deep"):
        _read(tmp_path, "[" * 10_000 + "]" * 10_000)
    assert _read(tmp_path, "[" * 20 + "1" + "]" * 20) is not None


def test_a_huge_integer(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="line 2: refused: an integer of 5000 digits"):
        _read(tmp_path, "name: x\nmass: " + "9" * 5000 + "\n")


def test_a_file_too_large_is_refused_before_it_is_read(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(yf, "MAX_BYTES", 1000)
    with pytest.raises(ConfigError, match="2000 bytes, more than the 1000"):
        _read(tmp_path, "#" * 1999 + "\n")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs named pipes")
def test_a_pipe_is_refused_instead_of_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / "v.yaml"
    os.mkfifo(fifo)
    with pytest.raises(VehicleError, match="expected a regular file"):
        load_vehicle(fifo)


def _vehicle(tmp_path: Path, **over: str) -> Path:
    fields = {"mass": "0.55", "inertia": "[3.0e-3, 3.0e-3, 4.0e-3]",
              "rotors": "[{position: [0.17, 0, 0], spin: 1}]",
              "propulsion": "{main: {k_t: 5.3e-6, k_q: 7.0e-8}}"}
    fields.update(over)
    p = tmp_path / "v.yaml"
    p.write_text("".join(f"{k}: {v}\n" for k, v in fields.items()))
    return p


def test_absurd_numbers_name_their_key(tmp_path: Path) -> None:
    with pytest.raises(VehicleError, match=r"v\.yaml: mass: expected a finite number of at most "
                                           r"1e\+09 in magnitude \(kg\), got 1e\+308"):
        load_vehicle(_vehicle(tmp_path, mass="1.0e308"))
    with pytest.raises(VehicleError, match=r"rotors\[0\]\.position\[0\]: expected a finite "
                                           "number of at most"):
        load_vehicle(_vehicle(tmp_path, rotors="[{position: [1.0e20, 0, 0], spin: 1}]"))
    assert load_vehicle(_vehicle(tmp_path)).mass == 0.55


def test_a_million_rotors_is_refused_at_once(tmp_path: Path) -> None:
    many = "[" + ", ".join(["{position: [0.1, 0, 0], spin: 1}"] * 1_000_000) + "]"
    t0 = time.process_time()
    with pytest.raises(VehicleError, match=r"v\.yaml: 34000101 bytes, more than the 16777216"):
        load_vehicle(_vehicle(tmp_path, rotors=many))
    assert time.process_time() - t0 < 5.0  # refused before parsing (measured < 0.1 s)
    some = "[" + ", ".join(["{position: [0.1, 0, 0], spin: 1}"] * 65) + "]"
    with pytest.raises(VehicleError, match="rotors: expected at most 64 rotors, got 65"):
        load_vehicle(_vehicle(tmp_path, rotors=some))


def test_a_million_short_rotors_within_the_byte_limit_stop_at_the_node_limit(
        tmp_path: Path, parser: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """14 MB of ``- {spin: 1}``: under the byte limit, three million nodes. The pure-Python
    parser composes about 70 kB/s (minutes for this file; it is tried with a node limit of
    1000); libyaml counts the nodes on its event stream and stops at the limit."""
    n = 1_000_000
    if parser == "python":
        monkeypatch.setattr(yf, "MAX_NODES", 1000)
    text = (DATASETS / "vehicles" / "hummingbird.yaml").read_text().replace(
        "rotors:\n", "rotors:\n" + "  - {spin: 1}\n" * n)
    p = tmp_path / "v.yaml"
    p.write_text(text)
    assert p.stat().st_size < yf.MAX_BYTES
    t0 = time.process_time()
    with pytest.raises(VehicleError, match=f"v\\.yaml: line \\d+: refused: more than "
                                           f"{yf.MAX_NODES} nodes"):
        load_vehicle(p)
    assert time.process_time() - t0 < 10.0  # measured 1.3 s


def test_both_parsers_read_the_bundled_files_as_pyyaml_does(monkeypatch: pytest.MonkeyPatch,
                                                            parser: str) -> None:
    """PyYAML's safe loader is the reference for ordinary files (no duplicate keys, floats
    with a decimal point); the float ``1e5`` without one is a number here, text there."""
    files = sorted(DATASETS.glob("*/*.yaml"))
    assert len(files) >= 5
    for f in files:
        assert read_yaml(f, ConfigError, "a file") == yaml.safe_load(f.read_text()), f


def test_numbers_in_exponent_form_without_a_point_are_floats(tmp_path: Path) -> None:
    assert _read(tmp_path, "a: 1e5\nb: 55e-2\nc: 1.5\nd: 7\ne: x1e5\n") == {
        "a": 1e5, "b": 0.55, "c": 1.5, "d": 7, "e": "x1e5"}


def test_a_key_given_twice_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="line 2: not valid YAML \\(key 'a' appears twice\\)"):
        _read(tmp_path, "a: 1\na: 2\n")
