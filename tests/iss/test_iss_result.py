"""``IssResult`` writes and reads ``iss.json`` and ``iss_sweeps.parquet`` itself: losslessly,
all files or none, files of earlier versions accepted, newer ones refused in one line."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from wrenchid.cli import main
from wrenchid.errors import ConfigError, DataError, OutputError
from wrenchid.fileio import to_jsonable
from wrenchid.iss import (
    ISS_FORMAT_VERSION,
    Gains,
    IssPoint,
    IssResult,
    L2GainResult,
    check_iss,
)

DEMO_ISS = Path(__file__).parent / "data" / "v1" / "iss.json"
"""The demo's ``iss.json`` as committed before the file had a ``format_version`` (its sweep
table left out)."""


def _json(path: Path) -> dict[str, Any]:
    data = json.loads(path.read_text(encoding="utf-8"))
    assert isinstance(data, dict)
    return data


def _assert_same_point(a: IssPoint, b: IssPoint) -> None:
    for name in ("P", "N", "Q"):
        np.testing.assert_array_equal(getattr(a.matrices, name), getattr(b.matrices, name))
    for name in ("eig_p", "eig_q", "eig_q_conservative", "singular_values_n"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.matrices.state_labels == b.matrices.state_labels
    assert (a.c1, a.c2, a.theta, a.gamma, a.rho, a.failing) == (b.c1, b.c2, b.theta, b.gamma,
                                                               b.rho, b.failing)
    assert dict(a.block_lambda_min) == dict(b.block_lambda_min)
    assert a.matrices.convention == b.matrices.convention and a.feasible == b.feasible


def test_write_then_read_is_lossless(appendix_result: IssResult, tmp_path: Path) -> None:
    written = appendix_result.write(tmp_path / "out")
    assert written == [tmp_path / "out" / "iss.json", tmp_path / "out" / "iss_sweeps.parquet"]
    back = IssResult.read(tmp_path / "out")
    # the typed values are those computed, bit for bit (JSON floats round-trip exactly)
    assert back.hand_picked is not None and appendix_result.hand_picked is not None
    _assert_same_point(back.hand_picked, appendix_result.hand_picked)
    _assert_same_point(back.lmi.point, appendix_result.lmi.point)
    assert back.gamma_optimum.point is not None and appendix_result.gamma_optimum.point
    _assert_same_point(back.gamma_optimum.point, appendix_result.gamma_optimum.point)
    np.testing.assert_array_equal(back.linear.eigenvalues, appendix_result.linear.eigenvalues)
    np.testing.assert_array_equal(back.linear.A, appendix_result.linear.A)
    np.testing.assert_array_equal(back.gains.K1, appendix_result.gains.K1)
    assert back.gains.gamma_bar_min == appendix_result.gains.gamma_bar_min
    assert back.failing == appendix_result.failing and back.feasible
    assert back.sweeps is not None and appendix_result.sweeps is not None
    pd.testing.assert_frame_equal(back.sweeps, appendix_result.sweeps)
    # and everything in the file comes back: the dict of what was read is the file's content
    assert to_jsonable(back.to_dict()) == _json(written[0])
    # writing what was read gives the same file
    again = back.write(tmp_path / "again")
    assert again[0].read_bytes() == written[0].read_bytes()
    # read() takes the directory or the file itself
    assert IssResult.read(written[0]).to_dict() == back.to_dict()


def test_values_json_cannot_hold_come_back(appendix_result: IssResult, tmp_path: Path) -> None:
    """An infeasible result (no γ, no γ-optimal point, no hand-picked point, no sweeps) and a
    not-Hurwitz L2 gain (sweep +inf, peak frequency NaN, written as null) round-trip."""
    weak = check_iss(replace(appendix_result.gains, D1=0.05 * np.eye(3), c1=None, c2=None),
                     sweeps=False)
    bad = L2GainResult("CLARABEL", "not_hurwitz", None, math.inf, math.nan, False)
    weak = replace(weak, linear=replace(weak.linear, l2_gain=bad, l2_gain_translation=None))
    weak.write(tmp_path)
    back = IssResult.read(tmp_path)
    assert not back.feasible and back.failing == ("Q_p",) and back.hand_picked is None
    assert back.gamma_optimum.point is None and back.gamma_optimum.gamma is None
    assert back.sweeps is None and back.linear.l2_gain_translation is None
    assert back.linear.l2_gain.gain_sweep == math.inf
    assert math.isnan(back.linear.l2_gain.peak_frequency)
    assert to_jsonable(back.to_dict()) == _json(tmp_path / "iss.json")


def test_reads_the_files_of_earlier_versions(tmp_path: Path) -> None:
    """An iss.json without format_version is version 1: the example report's (whose sweep
    table is left out) is read, and what it holds comes back, figures included."""
    old = _json(DEMO_ISS)
    assert "format_version" not in old
    r = IssResult.read(DEMO_ISS.parent)
    assert r.sweeps is None  # named in iss.json, but the file is not there
    assert to_jsonable(r.to_dict()) == {"format_version": 1, **old, "sweeps": None}
    # the Appendix's eig(Q) at the hand-picked c1 = 0.1, c2 = 0.01, printed to two decimals
    # (1.3261 printed as 1.32, truncated)
    assert r.hand_picked is not None and (r.hand_picked.c1, r.hand_picked.c2) == (0.1, 0.01)
    np.testing.assert_allclose(r.hand_picked.eig_q[::-1], [856.81, 28.55, 1.32, 1, 0.75, 0.59],
                               atol=0.0075)
    assert r.wrenchid_version == old["wrenchid_version"]
    assert r.gains.source == old["gains"]["source"]


def test_a_newer_format_is_refused_in_one_line(appendix_result: IssResult, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "iss"
    appendix_result.write(out)
    data = _json(out / "iss.json")
    data["format_version"] = ISS_FORMAT_VERSION + 1
    data["lmi"] = "a layout this version does not know"
    (out / "iss.json").write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(DataError, match=r"iss\.json: format_version 2: written by a newer "
                                        r"wrenchid .*update wrenchid"):
        IssResult.read(out)
    assert main(["report", str(out), "-o", str(tmp_path / "r.html")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "format_version 2" in err
    assert not (tmp_path / "r.html").exists()


def _damage(src: Path, dst: Path, edit: str) -> Path:
    dst.mkdir()
    data = _json(src / "iss.json")
    if edit == "missing":
        del data["lmi"]["point"]["eig_Q"]
    elif edit == "type":
        data["linear"]["hurwitz"] = "yes"
    elif edit == "matrix":
        data["gains"]["D1"] = [1.0, 2.0]
    elif edit == "convention":
        data["convention"] = "auto"
    (dst / "iss.json").write_text(json.dumps(data), encoding="utf-8")
    return dst


@pytest.mark.parametrize(("edit", "message"), [
    ("missing", r"iss\.json: lmi\.point\.eig_Q: missing"),
    ("type", r"iss\.json: linear\.hurwitz: expected true or false, got 'yes'"),
    ("matrix", r"iss\.json: gains\.D1: expected a matrix .*, got 1 dimension"),
    ("convention", r"iss\.json: convention: expected full, appendix or appendix-printed, "
                   r"got 'auto'"),
])
def test_a_damaged_file_names_the_key(appendix_result: IssResult, tmp_path: Path, edit: str,
                                      message: str) -> None:
    appendix_result.write(tmp_path / "good")
    bad = _damage(tmp_path / "good", tmp_path / edit, edit)
    with pytest.raises(DataError, match=message):
        IssResult.read(bad)


def test_bad_files_are_one_clear_error(appendix_result: IssResult, tmp_path: Path) -> None:
    with pytest.raises(DataError, match=r"iss\.json: cannot read"):
        IssResult.read(tmp_path)
    p = tmp_path / "iss.json"
    p.write_text('{"format_version": 1,\n "gains": {', encoding="utf-8")
    with pytest.raises(DataError, match=r"iss\.json: line 2, column \d+: invalid JSON"):
        IssResult.read(p)
    p.write_text("[1, 2]", encoding="utf-8")
    with pytest.raises(DataError, match=r"iss\.json: expected a JSON object, got a list"):
        IssResult.read(p)
    out = tmp_path / "cut"
    appendix_result.write(out)
    assert appendix_result.sweeps is not None
    appendix_result.sweeps.iloc[:10].to_parquet(out / "iss_sweeps.parquet", index=False)
    with pytest.raises(DataError, match=r"iss_sweeps\.parquet: expected the 136 rows"):
        IssResult.read(out)
    appendix_result.sweeps.drop(columns=["opt_gamma"]).to_parquet(out / "iss_sweeps.parquet")
    with pytest.raises(DataError, match=r"iss_sweeps\.parquet: missing column\(s\) opt_gamma"):
        IssResult.read(out)
    (out / "iss_sweeps.parquet").write_bytes(b"not parquet")
    with pytest.raises(DataError, match=r"iss_sweeps\.parquet: not a readable parquet file"):
        IssResult.read(out)


def test_a_table_of_an_earlier_run_is_not_read(appendix_result: IssResult,
                                               tmp_path: Path) -> None:
    """A run without sweeps leaves the table of an earlier run in place; iss.json says there
    is none, so none is read."""
    appendix_result.write(tmp_path)
    replace(appendix_result, sweeps=None).write(tmp_path)
    assert (tmp_path / "iss_sweeps.parquet").exists()
    assert IssResult.read(tmp_path).sweeps is None


def test_write_is_all_or_nothing(appendix_result: IssResult, tmp_path: Path,
                                 monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "taken"
    target.write_text("x", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"`out_dir` .*taken: expected a directory") as err:
        appendix_result.write(target)
    assert err.value.param == "out_dir" and target.read_text(encoding="utf-8") == "x"
    out = tmp_path / "out"
    replace(appendix_result, sweeps=None).write(out)
    before = (out / "iss.json").read_bytes()

    def full_disk(self: pd.DataFrame, path: object, **kwargs: object) -> None:
        Path(str(path)).write_bytes(b"half a table")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(pd.DataFrame, "to_parquet", full_disk)
    with pytest.raises(OutputError, match=r"iss_sweeps\.parquet: cannot write \(No space"):
        appendix_result.write(out)
    assert [p.name for p in out.iterdir()] == ["iss.json"]  # no temporary file left
    assert (out / "iss.json").read_bytes() == before  # the earlier result is untouched


@pytest.mark.parametrize(("kwargs", "param", "message"), [
    ({"theta": 1.5}, "theta", "`theta`: expected 0 < θ < 1, got 1.5"),
    ({"c1": 0.1}, "c1", "`c1`, `c2`: give both hand-picked values or neither"),
    ({"c1": -0.1, "c2": 0.01}, "c1", "`c1`: expected a positive number, got -0.1"),
    ({"state": "half"}, "state", "`state`: expected a state convention, one of auto, full"),
    ({"q_form": "loose"}, "q_form", "`q_form`: expected one of paper, conservative, got"),
    ({"solver": "NOPE"}, "solver", "`solver`: expected one of the installed SDP solvers"),
])
def test_option_errors_name_the_parameter(appendix: Gains, kwargs: dict[str, object],
                                          param: str, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        check_iss(replace(appendix, c1=None, c2=None), sweeps=False,
                  **kwargs)  # type: ignore[arg-type]
    assert message in str(err.value) and err.value.param == param
    assert "--" not in str(err.value)
