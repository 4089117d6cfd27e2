"""What a batch works on: the logs behind the command-line arguments, a unique output name for
each, and the vehicle file each log is replayed with.

Logs. An argument is a file (taken as a log whatever its suffix), a directory or a glob
pattern (``*``, ``?``, ``[...]``, and ``**`` for any number of folders). A directory that is
itself a log (a ROS 2 bag folder with ``metadata.yaml``, or a wrenchid CSV folder with
``imu.csv``) is one log; any other directory is searched recursively for files whose name
matches one of the ``include`` patterns (by default ``*.mcap``, ``*.bag``, ``*.ulg``,
``*.ulog``) and for log folders. Hidden entries (names starting with ``.``) and the batch's own
output directory are not searched. Glob matches that are directories are searched the same way.

Output names. Each log's results go to ``DIR/<name>/``, with ``name`` the file's stem (a
folder log's name). When several logs share a stem (case-insensitively, so that the names also
work on case-insensitive file systems), the names of their parent folders are put in front,
as few as make the group distinct (``flight_07/log.mcap`` → ``flight_07-log``); logs that still
collide (``log.mcap`` and ``log.bag`` in one folder) are named by stem and suffix instead
(``log-bag``, ``log-mcap``, with parent folders in front again only where needed), and any name
still taken after that gets the first 8 hex digits of the SHA-1 of the log's path.
The names are a function of the set of logs only, so the same logs always get the same names.

Vehicle mapping. ``--vehicle`` names either a vehicle file or a mapping file: a YAML mapping
from patterns to vehicle files, tried in file order, the first match winning::

    "fleet/hb-01/**": vehicles/hb-01.yaml     # everything under fleet/hb-01
    "hexa-*": vehicles/hexa.yaml              # any folder or file named hexa-...
    "**": vehicles/default.yaml               # everything else

Vehicle paths are relative to the mapping file's folder. A pattern with a ``/`` is compared
with the path of the log relative to the mapping file's folder (the whole path for a log
outside it, and an absolute path when the pattern starts with ``/``), and with each of its
folders, so that a folder pattern covers what lies in it; a pattern without a ``/`` is compared
with each folder name and the file name of that path. A file is a vehicle file when its top
level has ``mass`` or ``rotors``.
"""

from __future__ import annotations

import fnmatch
import glob
import hashlib
import os
import re
from collections import defaultdict
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from wrenchid.errors import ConfigError
from wrenchid.yamlfile import read_yaml

__all__ = [
    "DEFAULT_INCLUDE",
    "RESERVED_NAMES",
    "VehicleMap",
    "VehicleRule",
    "expand_logs",
    "is_log_dir",
    "load_vehicle_map",
    "output_names",
    "pattern_regex",
]

DEFAULT_INCLUDE: tuple[str, ...] = ("*.mcap", "*.bag", "*.ulg", "*.ulog")
"""File-name patterns of the logs a directory search picks up."""

RESERVED_NAMES: frozenset[str] = frozenset({"fleet.parquet", "failures.csv", "batch.json"})
"""Names in the batch directory that no log's output folder may take."""

_MAGIC_CHARS = re.compile(r"[*?\[]")


def is_log_dir(path: Path) -> bool:
    """Whether a directory is one log: a ROS 2 bag folder or a wrenchid CSV folder."""
    return (path / "metadata.yaml").is_file() or (path / "imu.csv").is_file()


def _matches(name: str, include: Sequence[str]) -> bool:
    low = name.lower()
    return any(fnmatch.fnmatchcase(low, pat.lower()) for pat in include)


def _walk(root: Path, include: Sequence[str], skip: set[Path]) -> list[Path]:
    found: list[Path] = []
    for here, dirs, files in os.walk(root):
        base = Path(here)
        keep = []
        for d in sorted(dirs):
            p = base / d
            if d.startswith(".") or p.resolve() in skip:
                continue
            if is_log_dir(p):
                found.append(p)
            else:
                keep.append(d)
        dirs[:] = keep
        found.extend(base / f for f in sorted(files)
                     if not f.startswith(".") and _matches(f, include))
    return found


def _from_dir(p: Path, include: Sequence[str], skip: set[Path]) -> list[Path]:
    return [p] if is_log_dir(p) else _walk(p, include, skip)


def expand_logs(args: Iterable[str | os.PathLike[str]],
                include: Sequence[str] = DEFAULT_INCLUDE,
                skip: Iterable[str | os.PathLike[str]] = ()) -> list[Path]:
    """The logs behind the arguments, each once, sorted by resolved path.

    Args:
        args: files, directories or glob patterns.
        include: file-name patterns (case-insensitive) picked up in directory searches.
        skip: directories not to search (the batch's output directory).

    Returns:
        Absolute, resolved paths.

    Raises:
        ConfigError: an argument that names nothing, a pattern that matches nothing, or no
            log at all.
    """
    skip_set = {Path(s).resolve() for s in skip}
    found: list[Path] = []
    n_args = 0
    for arg in args:
        n_args += 1
        text = os.fspath(arg)
        p = Path(text).expanduser()
        if p.is_dir():
            hits = _from_dir(p, include, skip_set)
            if not hits:
                raise ConfigError(f"{text}: no logs in this directory (searched for "
                                  f"{', '.join(include)}, ROS 2 bag and CSV folders)")
            found.extend(hits)
        elif p.exists():
            found.append(p)
        elif _MAGIC_CHARS.search(text):
            matches = sorted(glob.glob(os.path.expanduser(text), recursive=True))
            if not matches:
                raise ConfigError(f"{text}: no file or directory matches this pattern")
            for m in matches:
                mp = Path(m)
                if mp.is_dir():
                    if mp.resolve() not in skip_set:
                        found.extend(_from_dir(mp, include, skip_set))
                else:
                    found.append(mp)
        else:
            raise ConfigError(f"{text}: no such file or directory")
    if n_args == 0:
        raise ConfigError("batch: expected at least one log, directory or pattern, got none")
    unique = sorted({p.resolve() for p in found}, key=str)
    if not unique:
        raise ConfigError("batch: the arguments name no logs")
    return unique


def _base(p: Path) -> str:
    return p.name if p.is_dir() else p.stem


def _base_suffix(p: Path) -> str:
    suffix = p.suffix.lstrip(".") or ("dir" if p.is_dir() else "")
    return f"{_base(p)}-{suffix}" if suffix else _base(p)


def _separate(group: Sequence[Path], base: Callable[[Path], str], first: int
              ) -> dict[Path, str] | None:
    """Names ``parent_k-...-parent_1-base`` with the smallest k >= ``first`` that makes the
    group's names distinct (case-insensitively) and not reserved; None if no k does."""
    depth = max(len(p.parent.parts) for p in group)
    for k in range(first, depth + 1):
        cand = {p: "-".join([*(p.parent.parts[-k:] if k else ()), base(p)]).lstrip("/-")
                or base(p) for p in group}
        lowered = {c.lower() for c in cand.values()}
        if len(lowered) == len(group) and not lowered & RESERVED_NAMES:
            return cand
    return None


def output_names(logs: Sequence[Path]) -> dict[Path, str]:
    """A unique output-folder name per log (see the module docstring for the rule).

    Args:
        logs: resolved log paths, each once.

    Returns:
        ``{log: name}``; names differ case-insensitively and avoid :data:`RESERVED_NAMES`.
    """
    groups: dict[str, list[Path]] = defaultdict(list)
    for p in sorted(logs, key=str):
        groups[_base(p).lower()].append(p)
    names: dict[Path, str] = {}
    for key, group in groups.items():
        if len(group) == 1 and key not in RESERVED_NAMES:
            names[group[0]] = _base(group[0])
            continue
        chosen = (_separate(group, _base, first=1)
                  or _separate(group, _base_suffix, first=0)
                  or {p: _base_suffix(p) for p in group})  # the hash below separates them
        names.update(chosen)
    # a composed name may equal another log's plain stem: the later one (by path) gets a hash
    taken: set[str] = set()
    for p in sorted(names, key=str):
        n = names[p]
        if n.lower() in taken or n.lower() in RESERVED_NAMES:
            n = f"{n}-{hashlib.sha1(str(p).encode()).hexdigest()[:8]}"
            names[p] = n
        taken.add(n.lower())
    return names


def pattern_regex(pattern: str) -> re.Pattern[str]:
    """A glob pattern as a regular expression over ``/``-separated paths.

    ``**`` matches any number of folders (zero included), ``*`` and ``?`` match within one
    folder or file name, ``[...]`` is a character class (``[!...]`` negated).
    """
    out: list[str] = []
    i, n = 0, len(pattern)
    while i < n:
        c = pattern[i]
        if c == "*":
            if pattern.startswith("**", i):
                j = i + 2
                if j < n and pattern[j] == "/":
                    out.append("(?:.*/)?")
                    j += 1
                else:
                    out.append(".*")
                i = j
                continue
            out.append("[^/]*")
        elif c == "?":
            out.append("[^/]")
        elif c == "[":
            j = pattern.find("]", i + 2 if pattern.startswith("[!", i) else i + 1)
            if j < 0:
                out.append(re.escape(c))
            else:
                body = pattern[i + 1:j]
                if body.startswith("!"):
                    body = "^" + body[1:]
                out.append(f"[{body.replace(chr(92), chr(92) * 2)}]")
                i = j + 1
                continue
        else:
            out.append(re.escape(c))
        i += 1
    return re.compile("".join(out) + r"\Z")


@dataclass(frozen=True)
class VehicleRule:
    """One ``pattern: vehicle.yaml`` entry.

    Attributes:
        pattern: the pattern as written.
        vehicle: the vehicle file (absolute).
        regex: the compiled pattern.
        whole_path: True when the pattern holds a ``/`` (compared with the whole path).
    """

    pattern: str
    vehicle: Path
    regex: re.Pattern[str]
    whole_path: bool


@dataclass(frozen=True)
class VehicleMap:
    """Which vehicle file each log is replayed with.

    Attributes:
        source: the mapping file, or None when ``--vehicle`` named a vehicle file.
        rules: the entries in file order (one catch-all entry for a vehicle file).
    """

    source: Path | None
    rules: tuple[VehicleRule, ...]

    @property
    def base(self) -> Path:
        """The folder relative patterns are anchored at."""
        return self.source.parent.resolve() if self.source is not None else Path("/")

    def vehicle_for(self, log: Path) -> Path | None:
        """The vehicle file of ``log`` (first matching rule), or None when none matches."""
        if self.source is None:
            return self.rules[0].vehicle
        path = log.resolve()
        try:
            rel: str | None = path.relative_to(self.base).as_posix()
        except ValueError:
            rel = None
        full = path.as_posix()
        parts = (rel if rel is not None else full.lstrip("/")).split("/")
        for rule in self.rules:
            if rule.whole_path:
                # the path or one of its folders: a folder pattern covers what lies in it
                if rule.pattern.startswith("/"):
                    steps = full.lstrip("/").split("/")
                    prefixes = ["/" + "/".join(steps[:k]) for k in range(1, len(steps) + 1)]
                else:
                    prefixes = ["/".join(parts[:k]) for k in range(1, len(parts) + 1)]
                if any(rule.regex.match(x) for x in prefixes):
                    return rule.vehicle
            elif any(rule.regex.match(part) for part in parts):
                return rule.vehicle
        return None

    def describe(self) -> str:
        """One line for messages."""
        if self.source is None:
            return str(self.rules[0].vehicle)
        n = len(self.rules)
        return f"{self.source} ({n} entr{'y' if n == 1 else 'ies'})"


def load_vehicle_map(path: str | os.PathLike[str]) -> VehicleMap:
    """Read ``vehicle``: a vehicle file or a ``pattern: vehicle.yaml`` mapping file.

    Raises:
        ConfigError: a missing or unreadable file, an entry that is not ``pattern: file``,
            or a vehicle file that does not exist.
    """
    p = Path(path).expanduser()
    data = read_yaml(p, ConfigError, "the vehicle mapping", label="`vehicle`")
    if isinstance(data, dict) and ("mass" in data or "rotors" in data):
        vehicle = p.resolve()
        return VehicleMap(None, (VehicleRule("**", vehicle, pattern_regex("**"), True),))
    if not isinstance(data, dict) or not data:
        raise ConfigError(
            f"{p}: expected a vehicle file (with mass and rotors) or a mapping of log "
            f"patterns to vehicle files, got {type(data).__name__ if data else 'nothing'}")
    rules: list[VehicleRule] = []
    base = p.parent.resolve()
    for key, value in data.items():
        if not isinstance(key, str) or not key.strip():
            raise ConfigError(f"{p}: entry {key!r}: expected a log pattern (text)")
        if not isinstance(value, str) or not value.strip():
            raise ConfigError(f"{p}: entry {key!r}: expected a vehicle file name, got "
                              f"{value!r}")
        vp = Path(value).expanduser()
        vehicle = (vp if vp.is_absolute() else base / vp).resolve()
        if not vehicle.is_file():
            raise ConfigError(f"{p}: entry {key!r}: vehicle file {vehicle} does not exist")
        pattern = os.path.expanduser(key.strip())
        whole = "/" in pattern.rstrip("/")
        pattern = pattern.rstrip("/") if whole else pattern.strip("/")
        rules.append(VehicleRule(pattern, vehicle, pattern_regex(pattern), whole))
    return VehicleMap(p.resolve(), tuple(rules))
