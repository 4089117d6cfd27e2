"""``wrenchid demo``: the whole chain on a datasets folder, from another working directory."""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import pytest
import yaml
from htmlcheck import check_html, parse_tables, section_ids
from report_data import DemoRun

from wrenchid.cli import main
from wrenchid.demo import find_datasets, locate_inputs, run_demo
from wrenchid.errors import DataError

ROOT = Path(__file__).resolve().parents[2]


def test_find_datasets_is_relative_to_the_package(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert find_datasets() == ROOT / "datasets"
    with pytest.raises(DataError, match="no such datasets directory"):
        find_datasets(tmp_path / "nowhere")


def test_missing_bundled_data_is_one_clear_error(tmp_path: Path, sim_datasets: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    empty = tmp_path / "datasets"
    empty.mkdir()
    with pytest.raises(DataError, match="lack stand, flight, collisions, wind"):
        locate_inputs(empty)
    (empty / "ft-stand").symlink_to(sim_datasets / "ft-stand")
    with pytest.raises(DataError, match=r"lack flight, collisions, wind \(flight: scenario "
                                        r"excitation"):
        locate_inputs(empty)
    out = tmp_path / "out"
    assert main(["demo", "-o", str(out), "--datasets", str(empty)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "wrenchid: error:" in err and "Traceback" not in err
    assert not out.exists()
    with pytest.raises(DataError, match="no such datasets directory"):
        run_demo(out, tmp_path / "missing")


def _c_t(k_t: float, rho: float, diameter: float) -> float:
    """C_T in the rev/s convention from k_T per (rad/s)²: T = k_T ω² = ρ C_T n² D⁴, ω = 2π n."""
    return k_t * (2 * math.pi) ** 2 / (rho * diameter**4)


@pytest.mark.slow
def test_demo_runs_every_step_from_any_directory(
        demo_run: DemoRun, sim_datasets: Path, tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """The demo of the session (conftest: run in a directory of its own, with a relative
    ``-o out``), then a second run that fails."""
    assert demo_run.code == 0, demo_run.stderr
    printed = demo_run.stdout
    for name in ("identify (stand)", "identify (flight)", "replay", "iss", "report", "total"):
        assert re.search(rf"^{re.escape(name)}\s", printed, re.M), name
    assert "report: out/report.html" in printed
    assert len(printed.splitlines()) <= 40  # one screen
    html = (demo_run.out / "report.html").read_text(encoding="utf-8")
    assert check_html(html).errors == []
    assert section_ids(html) == ["overview", "identification", "replay", "iss", "provenance"]
    for d in ("identify_stand", "identify_flight", "replay_multi_collision", "replay_wind",
              "iss"):
        assert (demo_run.out / d).is_dir()
    assert (demo_run.out / "identify_flight" / "params.yaml").is_file()
    # the stand step recovers the simulated C_T of both coaxial groups (Table IV) within 1 %
    truth = yaml.safe_load((sim_datasets / "ft-stand" / "vehicle.yaml").read_text())
    dia = truth["rotors"][0]["diameter"]
    headers, tables = parse_tables(html)
    (key,) = [k for k in tables if k.startswith("table-iv")]
    ct = next(r for r in tables[key] if r[1].text == "C_t")
    for j, g in ((2, "upper"), (3, "lower")):
        assert headers[key][j] == g
        expected = _c_t(truth["propulsion"][g]["k_t"], truth["air_density"], dia)
        assert ct[j].number == pytest.approx(expected, rel=0.01)
    # a second run into a copy of those results that fails at its second step (a broken
    # vehicle file of the excitation flight, after the stand step has written its outputs)
    # leaves the results exactly as they were, and no staging folder behind
    shutil.copytree(demo_run.out, tmp_path / "out")
    monkeypatch.chdir(tmp_path)
    before = {p: p.read_bytes() for p in (tmp_path / "out").rglob("*") if p.is_file()}
    broken = tmp_path / "broken"
    shutil.copytree(sim_datasets, broken)
    flight_vehicle = broken / "excitation" / "vehicle.yaml"
    flight_vehicle.write_text(flight_vehicle.read_text().replace("mass: ", "mass: -", 1))
    assert main(["demo", "-o", "out", "--datasets", str(broken)]) == 2
    assert "vehicle.yaml" in capsys.readouterr().err
    after = {p: p.read_bytes() for p in (tmp_path / "out").rglob("*") if p.is_file()}
    assert after == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken", "out"]
