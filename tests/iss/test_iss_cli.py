"""``wrenchid iss``: outputs, summary, and one-line errors with exit status 2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from wrenchid.cli import main
from wrenchid.iss import ISS_FORMAT_VERSION, SWEEP_COLUMNS, SWEEP_PARAMETERS

ROOT = Path(__file__).resolve().parents[2]
APPENDIX = ROOT / "datasets" / "gains" / "appendix.yaml"
HUMMINGBIRD_GAINS = ROOT / "datasets" / "gains" / "hummingbird_impedance.yaml"

GOOD = """\
mass: 0.625
virtual_mass: 0.25
K1: [0, 0, 2]
D1: 1
inertia: [3.0e-3, 3.0e-3, 4.0e-3]
c_v: 256
D2: 32
K_I_f: 10
K_I_m: 30
T_max: 12.3
"""


def test_appendix_outputs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert main(["iss", str(APPENDIX), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "locally ISS" in text and "hand-picked" in text and "CLARABEL" in text
    assert "eig(Q), hand-picked: 856.8, 28.55, 1.326, 1, 0.7468, 0.5903" in text
    data = json.loads((out / "iss.json").read_text(encoding="utf-8"))
    hand = data["hand_picked"]
    assert data["format_version"] == ISS_FORMAT_VERSION
    assert data["feasible"] and data["convention"] == "appendix" and data["theta"] == 0.5
    assert hand["c1"] == 0.1 and hand["c2"] == 0.01
    np.testing.assert_allclose(sorted(hand["eig_Q"], reverse=True),
                               [856.81, 28.55, 1.32, 1, 0.75, 0.59], atol=0.0075)
    assert len(hand["eig_P"]) == 16 and len(hand["state_labels"]) == 16
    assert np.array(hand["P"]).shape == (16, 16) and np.array(hand["N"]).shape == (6, 4)
    lmi = data["lmi"]
    assert lmi["status"] == "optimal" and lmi["agrees"]
    assert lmi["lambda_min_Q_numpy"] >= hand["lambda_min_Q"]
    assert data["gamma_optimum"]["gamma"] <= hand["gamma"]
    lin = data["linear"]
    assert lin["hurwitz"] and lin["lyapunov"]["feasible"]
    assert lin["l2_gain"]["gain"] == pytest.approx(0.5, rel=1e-6)  # 1/K1,z at DC (ζ = 1/√2)
    assert lin["l2_gain_rotation"]["gain"] == pytest.approx(2 / 256, rel=1e-6)  # 2/c_v
    assert data["sweeps"]["file"] == "iss_sweeps.parquet"
    sweeps = pd.read_parquet(out / "iss_sweeps.parquet")
    assert list(sweeps.columns) == list(SWEEP_COLUMNS)
    assert set(sweeps["parameter"]) == set(SWEEP_PARAMETERS)
    assert data["sweeps"]["rows"] == len(sweeps) == 17 * len(SWEEP_PARAMETERS)
    # at factor 1 every sweep reproduces the hand-picked γ
    one = sweeps[np.isclose(sweeps["factor"], 1.0)]
    np.testing.assert_allclose(one["hand_gamma"], hand["gamma"], rtol=1e-12)
    # nothing else (no temporary files) is left behind, and the summary says what was written
    assert sorted(p.name for p in out.iterdir()) == ["iss.json", "iss_sweeps.parquet"]
    assert f"wrote {out / 'iss.json'}, {out / 'iss_sweeps.parquet'}" in text


def test_vehicle_reference_and_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "h"
    rc = main(["iss", str(HUMMINGBIRD_GAINS), "-o", str(out), "--no-sweeps", "--theta", "0.8",
               "--solver", "scs", "--c1", "0.001", "--c2", "0.05"])
    assert rc == 0
    data = json.loads((out / "iss.json").read_text(encoding="utf-8"))
    assert data["convention"] == "full" and data["lmi"]["solver"] == "SCS"
    assert data["gains"]["T_max"] == pytest.approx(12.31, abs=0.01)
    assert data["gains"]["mass"] == 0.55 and data["theta"] == 0.8
    assert data["hand_picked"]["c1"] == 0.001 and data["sweeps"] is None
    assert not (out / "iss_sweeps.parquet").exists()
    assert "SDP SCS" in capsys.readouterr().out


def test_infeasible_gains_report_block(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    gains = tmp_path / "weak.yaml"
    gains.write_text(GOOD.replace("D1: 1", "D1: 0.05"), encoding="utf-8")
    assert main(["iss", str(gains), "-o", str(tmp_path / "o"), "--no-sweeps"]) == 0
    text = capsys.readouterr().out
    assert "NOT PROVABLY ISS" in text and "Q_p" in text
    data = json.loads((tmp_path / "o" / "iss.json").read_text(encoding="utf-8"))
    assert data["feasible"] is False and data["failing"] == ["Q_p"]
    assert data["gamma_optimum"]["gamma"] is None


@pytest.mark.parametrize(
    ("edit", "needles"),
    [
        (("D2: 32", "D2: -32"), ["D2", "positive definite"]),
        (("virtual_mass: 0.25", "virtual_mass: 0"), ["virtual_mass", "positive number"]),
        (("c_v: 256\n", ""), ["c_v", "missing required key"]),
        (("K_I_m: 30", "K_I_m: [30, 30]"), ["K_I_m", "shape (2,)"]),
    ],
)
def test_bad_gains_exit_2(tmp_path: Path, edit: tuple[str, str], needles: list[str],
                          capsys: pytest.CaptureFixture[str]) -> None:
    gains = tmp_path / "g.yaml"
    gains.write_text(GOOD.replace(*edit), encoding="utf-8")
    before = gains.read_bytes()
    out = tmp_path / "out"
    assert main(["iss", str(gains), "-o", str(out), "--no-sweeps"]) == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err
    assert str(gains) in lines[0]
    for n in needles:
        assert n in lines[0], lines[0]
    assert not out.exists()  # nothing written
    assert gains.read_bytes() == before


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--theta", "1.5"], "--theta: expected 0 < θ < 1, got 1.5"),
        (["--solver", "NOPE"], "--solver"),
        (["--c1", "0.1"], "--c1, --c2"),
        (["--state", "half"], "--state: expected a state convention"),
        (["--q-form", "loose"], "--q-form"),
        (["--c1", "-0.1", "--c2", "0.01"], "--c1: expected a positive number"),
        (["--state", "full"], "K1 ≻ 0"),
    ],
)
def test_bad_options_exit_2(tmp_path: Path, args: list[str], needle: str,
                            capsys: pytest.CaptureFixture[str]) -> None:
    gains = tmp_path / "g.yaml"
    gains.write_text(GOOD, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["iss", str(gains), "-o", str(out), "--no-sweeps", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err, err
    assert "`" not in err  # the library's parameter names are shown as the options
    assert not out.exists()


def test_output_path_is_a_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    gains = tmp_path / "g.yaml"
    gains.write_text(GOOD, encoding="utf-8")
    target = tmp_path / "taken"
    target.write_text("x", encoding="utf-8")
    assert main(["iss", str(gains), "-o", str(target), "--no-sweeps"]) == 2
    err = capsys.readouterr().err
    assert f"-o {target}: expected a directory" in err and err.count("\n") == 1
    assert target.read_text(encoding="utf-8") == "x"


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
def test_unwritable_output_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    """/proc/self is a directory no one can create files in: one line naming the file."""
    assert main(["iss", str(APPENDIX), "-o", "/proc/self"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "/proc/self/" in err and "cannot write" in err


def test_missing_gains_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["iss", str(tmp_path / "none.yaml"), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "none.yaml" in err and "no such file" in err
