"""The one input digest every output records (run.json, params.yaml, batch, report)."""

from __future__ import annotations

import hashlib
from pathlib import Path

from wrenchid.digest import file_sha256


def test_file_and_folder_digests(tmp_path: Path) -> None:
    f = tmp_path / "a.bin"
    f.write_bytes(b"x" * (5 << 20))  # more than one read block
    assert file_sha256(f) == hashlib.sha256(f.read_bytes()).hexdigest()
    bag = tmp_path / "bag"
    (bag / "sub").mkdir(parents=True)
    (bag / "metadata.yaml").write_text("m")
    (bag / "sub" / "b_0.db3").write_bytes(b"db")
    expected = hashlib.sha256()
    for name, data in (("metadata.yaml", b"m"), ("sub/b_0.db3", b"db")):  # sorted by path
        expected.update(name.encode())
        expected.update(hashlib.sha256(data).digest())
    assert file_sha256(bag) == expected.hexdigest()
    # the modules that record digests use this one definition
    from wrenchid.batch import runner
    from wrenchid.identify import result
    from wrenchid.report import provenance

    assert runner.file_sha256 is result.file_sha256 is provenance.file_sha256 is file_sha256
