"""The regression corpus: every measured hostile input read within 1.5 GB and 60 s, ending with
exit status 0 (warnings) or 2 (one line naming the file), no traceback, no temporary file left,
the inputs untouched."""

from __future__ import annotations

from pathlib import Path

import pytest
from harness import Worker, check_run, snapshot
from hostile import CASES, Case
from seeds import SHARED


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_hostile_input_is_refused_or_read_within_limits(case: Case, worker: Worker,
                                                         tmp_path: Path) -> None:
    if case.needs_shared and not SHARED.is_dir():
        pytest.skip(f"real data folder {SHARED} is absent")
    argv, name = case.build(tmp_path)
    before = snapshot(tmp_path)
    run = worker.run(*argv)
    check_run(run, tmp_path, before, name=name)
    if run.rc == 0:  # what was worked around is said
        assert run.stderr.strip() or "issues:" in run.stdout, run.describe()
