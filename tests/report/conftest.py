"""Result directories for the report tests, made by the real producers.

* ``sim_datasets``: a folder laid out like the bundled ``datasets/``, with shortened simulator
  runs (MCAP log, truth, vehicle file, scenario.json) and the Appendix gains;
* ``demo_run``: ``wrenchid demo`` on those datasets, run once from another working directory
  (in-process); its step outputs are the result directories of the other tests, made exactly as
  the commands make them:
* ``iss_dir``: ``check_iss`` on the paper's Appendix gains, written as ``wrenchid iss`` does;
* ``replay_dir``: the first 7 s of the multi-collision flight (take-off and one wall hit)
  replayed by ``wrenchid.replay`` and written by ``wrenchid.outputs``;
* ``identify_dir``: the 24 s F/T-stand run of the Table IV hexacopter, identified as
  ``wrenchid identify --report-data`` does (``identify``, then ``write_report_data``);
* ``built``: the reports of each of iss, replay and identify alone, and the demo's report of
  all of them;
* ``synthetic_replay_dir``: replay outputs made up for the purpose and written through the
  writers of wrenchid.outputs, with a truth whose contact onset, point and plane are known
  exactly (for the truth comparison); ``synthetic_shared``: one of them and its report, for
  the tests that only read them.

The simulated ones are built once per session.
"""

from __future__ import annotations

import contextlib
import io
import shutil
from pathlib import Path

import pytest
from report_data import NEW_KIND, DemoRun, write_synthetic_replay

ROOT = Path(__file__).resolve().parents[2]
APPENDIX = ROOT / "datasets" / "gains" / "appendix.yaml"


SIM_RUNS = {"ft-stand": 24.0, "excitation": 8.0, "multi-collision": 7.0, "wind-wall": 6.0}
"""Scenarios simulated for the tests and their (shortened) durations (s)."""


@pytest.fixture(scope="session")
def sim_datasets(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A datasets folder like the bundled one: one simulated run per scenario, and the gains."""
    from wrenchid.sim.output import write_outputs
    from wrenchid.sim.runner import simulate
    from wrenchid.sim.scenarios import build

    base = tmp_path_factory.mktemp("datasets")
    for name, duration in SIM_RUNS.items():
        write_outputs(simulate(build(name, duration=duration), seed=3), base / name, "mcap")
    (base / "gains").mkdir()
    shutil.copy(APPENDIX, base / "gains" / "appendix.yaml")
    return base


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory: pytest.TempPathFactory, sim_datasets: Path) -> DemoRun:
    from wrenchid.cli import main

    cwd = tmp_path_factory.mktemp("demo")
    stdout, stderr = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(stdout), \
            contextlib.redirect_stderr(stderr):
        mp.chdir(cwd)
        code = main(["demo", "-o", "out", "--datasets", str(sim_datasets)])
    return DemoRun(cwd, code, stdout.getvalue(), stderr.getvalue())


def _step(demo_run: DemoRun, name: str) -> Path:
    assert demo_run.code == 0, demo_run.stderr
    return demo_run.out / name


@pytest.fixture(scope="session")
def iss_dir(demo_run: DemoRun) -> Path:
    return _step(demo_run, "iss")


@pytest.fixture(scope="session")
def replay_dir(demo_run: DemoRun) -> Path:
    return _step(demo_run, "replay_multi_collision")


@pytest.fixture(scope="session")
def identify_dir(demo_run: DemoRun) -> Path:
    return _step(demo_run, "identify_stand")


@pytest.fixture(scope="session")
def built(iss_dir: Path, replay_dir: Path, identify_dir: Path,
          demo_run: DemoRun) -> dict[str, str]:
    """Reports of each result alone and the demo's of all of them (built once)."""
    from wrenchid.report import build_report

    return {
        "iss": build_report([iss_dir]),
        "replay": build_report([replay_dir]),
        "identify": build_report([identify_dir]),
        "all": (demo_run.out / "report.html").read_text(encoding="utf-8"),
    }


@pytest.fixture(scope="session")
def synthetic_shared(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """A hand-made replay for the tests that only read it, and its report built once (at the
    fixed time SOURCE_DATE_EPOCH = 2017-12-14)."""
    from wrenchid.report import build_report

    d = write_synthetic_replay(tmp_path_factory.mktemp("synthetic"))
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SOURCE_DATE_EPOCH", "1513209600")
        return d, build_report([d])


@pytest.fixture(scope="session")
def new_kind_shared(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """The hand-made replay with a fifth event of :data:`NEW_KIND`, and its report."""
    from wrenchid.report import build_report

    d = write_synthetic_replay(tmp_path_factory.mktemp("new-kind"), extra_kind=NEW_KIND)
    return d, build_report([d])


@pytest.fixture
def synthetic_replay_dir(tmp_path: Path) -> Path:
    """A 10 s hand-made replay with a known truth (see report_data)."""
    return write_synthetic_replay(tmp_path)
