"""The SHA-256 digests wrenchid records for its inputs (run.json, params.yaml, the batch
manifest, the report's provenance): one definition, so that the same log always has the same
digest."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

__all__ = ["file_sha256"]


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes; for a folder log (a ROS 2 bag, a CSV folder), of its
    files' relative names and digests in sorted order."""
    p = Path(path)
    h = hashlib.sha256()
    if p.is_dir():
        for f in sorted(x for x in p.rglob("*") if x.is_file()):
            h.update(os.fsencode(f.relative_to(p)))  # the bytes of names that are not UTF-8
            h.update(bytes.fromhex(file_sha256(f)))
        return h.hexdigest()
    with p.open("rb") as fh:
        while chunk := fh.read(1 << 22):
            h.update(chunk)
    return h.hexdigest()
