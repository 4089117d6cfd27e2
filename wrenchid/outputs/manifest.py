"""``batch.json``, the manifest of a batch directory: what became of each log and what it was
replayed from, so that a later batch skips what did not change (see
:mod:`wrenchid.batch.runner`).

Layout: ``format`` (``wrenchid batch manifest``), ``format_version``, ``wrenchid`` (the version
that wrote it) and ``logs``: by log path, a :class:`ManifestEntry`. Files written before
``format_version`` existed carry the same number as ``version``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from wrenchid import __version__
from wrenchid.fileio import Transaction, dumps
from wrenchid.outputs.common import Node, check_version, read_json

__all__ = ["MANIFEST_FORMAT", "MANIFEST_FORMAT_VERSION", "BatchManifest", "ManifestEntry"]

MANIFEST_FORMAT = "wrenchid batch manifest"
"""The ``format`` value of ``batch.json``."""

MANIFEST_FORMAT_VERSION = 1
"""The version of ``batch.json`` this wrenchid writes and the newest it reads."""


@dataclass(frozen=True)
class ManifestEntry:
    """What became of one log.

    Attributes:
        name: its output folder under the batch directory.
        sha256: SHA-256 of the log ("" when it could not be read).
        signature: size, times and inode of the log's files (unchanged: same content).
        size_bytes: the log's size (B).
        vehicle_file: the vehicle file it was replayed with ("" when none matched).
        vehicle_sha256: that file's SHA-256.
        key: digest of the options, vehicle and versions it was replayed with.
        status: ``ok`` or ``failed``.
        seconds: time the replay took (s).
        row: its fleet row (``ok`` only; by :data:`~wrenchid.outputs.fleet.FLEET_COLUMNS`
            name, None for a number that is not finite).
        error: the exception's class (``failed`` only).
        message: the one-line explanation (``failed`` only).
        retry: whether a re-run tries the log again (``failed`` only; not for input errors).
        traceback: the traceback of an unexpected exception ("" otherwise).
    """

    name: str
    sha256: str = ""
    signature: str = ""
    size_bytes: int = 0
    vehicle_file: str = ""
    vehicle_sha256: str = ""
    key: str = ""
    status: str = "failed"
    seconds: float = 0.0
    row: Mapping[str, Any] | None = None
    error: str = ""
    message: str = ""
    retry: bool = True
    traceback: str = ""

    @property
    def ok(self) -> bool:
        """Whether the log was replayed and written."""
        return self.status == "ok"

    def to_dict(self) -> dict[str, Any]:
        """The JSON object."""
        out: dict[str, Any] = {
            "name": self.name, "sha256": self.sha256, "signature": self.signature,
            "size_bytes": self.size_bytes, "vehicle_file": self.vehicle_file,
            "vehicle_sha256": self.vehicle_sha256, "key": self.key, "status": self.status,
            "seconds": self.seconds}
        if self.ok:
            out["row"] = dict(self.row or {})
        else:
            out.update(error=self.error, message=self.message, retry=self.retry)
            if self.traceback:
                out["traceback"] = self.traceback
        return out

    @classmethod
    def from_node(cls, n: Node) -> ManifestEntry:
        """Read one entry of ``logs``."""
        status = n["status"].text()
        if status not in ("ok", "failed"):
            n["status"].fail("ok or failed")
        row = None
        if status == "ok":
            row = {k: v.value for k, v in n["row"].items()}
        retry = n["retry"]
        return cls(
            n["name"].text(), n["sha256"].opt_text() or "", n["signature"].opt_text() or "",
            0 if n["size_bytes"].is_null else n["size_bytes"].integer(),
            n["vehicle_file"].opt_text() or "", n["vehicle_sha256"].opt_text() or "",
            n["key"].opt_text() or "", status,
            0.0 if n["seconds"].is_null else n["seconds"].number(), row,
            n["error"].opt_text() or "", n["message"].opt_text() or "",
            True if retry.is_null else retry.boolean(), n["traceback"].opt_text() or "")


@dataclass(frozen=True)
class BatchManifest:
    """The content of ``batch.json``.

    Attributes:
        logs: the entry of each log, by its path.
        wrenchid: the version of wrenchid that wrote it.
        format_version: the version of the file's layout.
    """

    logs: Mapping[str, ManifestEntry] = field(default_factory=dict)
    wrenchid: str = __version__
    format_version: int = MANIFEST_FORMAT_VERSION

    def to_dict(self) -> dict[str, Any]:
        """The JSON object (logs in path order)."""
        return {"format": MANIFEST_FORMAT, "format_version": MANIFEST_FORMAT_VERSION,
                "wrenchid": self.wrenchid,
                "logs": {k: self.logs[k].to_dict() for k in sorted(self.logs)}}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "batch.json") -> BatchManifest:
        """Read a manifest of any version up to :data:`MANIFEST_FORMAT_VERSION`.

        Raises:
            DataError: a newer version or a malformed entry (naming ``where`` and the key).
        """
        n = Node(data, where)
        doc = n.mapping()
        key = "format_version" if "format_version" in doc else "version"
        version = check_version(doc.get(key), MANIFEST_FORMAT_VERSION, where, key)
        if n["format"].opt_text() not in (None, MANIFEST_FORMAT):
            n["format"].fail(repr(MANIFEST_FORMAT))
        logs = {k: ManifestEntry.from_node(e) for k, e in n["logs"].items()}
        return cls(logs, n["wrenchid"].opt_text() or "", version)

    @classmethod
    def read(cls, path: str | Path) -> BatchManifest:
        """Read ``batch.json``.

        Raises:
            DataError: an unreadable file, a newer version or a malformed entry.
        """
        p = Path(path)
        return cls.from_dict(read_json(p), str(p))

    def write(self, tx: Transaction, path: str | Path) -> Path:
        """Write ``batch.json`` at ``path`` in the transaction ``tx``."""
        return tx.write_text(path, dumps(self.to_dict(), indent=1) + "\n")
