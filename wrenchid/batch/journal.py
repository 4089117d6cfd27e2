"""The journal of a running batch: one small file per finished log, written by the worker in
the same transaction as the log's outputs, so that a batch killed at any moment (SIGKILL of the
command included) resumes exactly where it stopped.

``DIR/.batch-journal/<name>.json`` holds ``format`` (``wrenchid batch journal``),
``format_version``, ``log`` (the log's path) and ``entry``: the log's manifest entry
(:class:`wrenchid.outputs.ManifestEntry`). The entry is the last file of the worker's
transaction, so an entry on disk means the log's outputs are complete. The next batch merges
the entries into the manifest before it plans (an entry is newer than the manifest), and the
journal is removed once ``batch.json`` holds everything. An entry that does not read (a file
cut by a full disk) is ignored: its log is replayed again.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from pathlib import Path
from typing import TYPE_CHECKING, Any

from wrenchid.errors import DataError
from wrenchid.fileio import Transaction, dumps
from wrenchid.outputs.common import Node, check_version, read_json
from wrenchid.outputs.manifest import ManifestEntry
from wrenchid.outputs.replay import REPLAY_FILES

if TYPE_CHECKING:
    from wrenchid.batch.task import LogOutcome, LogTask

__all__ = ["JOURNAL", "clear_journal", "entry_of", "has_outputs", "read_journal",
           "remove_outputs", "write_entry"]

JOURNAL = ".batch-journal"
"""The journal folder under the batch directory."""

_FORMAT = "wrenchid batch journal"
_VERSION = 1


def has_outputs(d: Path) -> bool:
    """Whether a log folder holds every replay output."""
    return all((d / n).is_file() for n in REPLAY_FILES)


def remove_outputs(d: Path) -> None:
    """Delete a log folder's replay outputs (and the folder when nothing else is in it)."""
    for name in REPLAY_FILES:
        with contextlib.suppress(OSError):
            (d / name).unlink()
    with contextlib.suppress(OSError):
        d.rmdir()


def entry_of(task: LogTask, outcome: LogOutcome) -> ManifestEntry:
    """The manifest entry of a log's outcome (the fleet row completed with what the batch
    knows of the log: name, path, size, SHA-256, vehicle file)."""
    common: dict[str, Any] = {
        "name": task.name, "sha256": outcome.sha256, "signature": task.signature,
        "size_bytes": task.size_bytes, "vehicle_file": task.vehicle_file,
        "vehicle_sha256": task.vehicle_sha256, "key": task.key,
        "seconds": round(outcome.seconds, 4)}
    if outcome.ok and outcome.row is not None:
        row = {**outcome.row, "name": task.name, "log": task.log,
               "size_bytes": task.size_bytes, "sha256": outcome.sha256,
               "vehicle_file": task.vehicle_file}
        return ManifestEntry(**common, status="ok", row=row)
    return ManifestEntry(**common, status="failed", error=outcome.error,
                         message=outcome.message, retry=outcome.retry,
                         traceback=outcome.detail)


def write_entry(tx: Transaction, out: Path, log: str, entry: ManifestEntry) -> Path:
    """Write the journal entry of ``log`` in the transaction ``tx``."""
    doc = {"format": _FORMAT, "format_version": _VERSION, "log": log,
           "entry": entry.to_dict()}
    return tx.write_text(out / JOURNAL / f"{entry.name}.json", dumps(doc, indent=None) + "\n")


def read_journal(out: Path) -> tuple[dict[str, ManifestEntry], bool]:
    """The journal's entries by log path, and whether there was a journal at all (a batch
    that did not finish)."""
    d = out / JOURNAL
    try:
        files = sorted(e.path for e in os.scandir(d)
                       if e.name.endswith(".json") and not e.name.startswith(".wrenchid-tmp-"))
    except FileNotFoundError:
        return {}, False
    except OSError:
        return {}, True
    entries: dict[str, ManifestEntry] = {}
    for f in files:
        with contextlib.suppress(DataError, OSError):
            doc = read_json(Path(f))
            node = Node(doc, f)
            check_version(doc.get("format_version"), _VERSION, f)
            if node["format"].opt_text() != _FORMAT:
                continue
            entries[node["log"].text()] = ManifestEntry.from_node(node["entry"])
    return entries, True


def clear_journal(out: Path) -> None:
    """Remove the journal (once ``batch.json`` holds its entries)."""
    shutil.rmtree(out / JOURNAL, ignore_errors=True)
