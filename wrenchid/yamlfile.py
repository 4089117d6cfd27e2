"""Reading the YAML files users write (vehicle, gains, vehicle maps) with one-line errors."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from wrenchid.errors import WrenchidError

__all__ = ["read_yaml"]


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, stricter and friendlier for hand-written files: a key given twice
    in one mapping is an error (PyYAML keeps the last silently), and numbers in exponent form
    without a decimal point (``55e-2``, ``1e5``, YAML 1.2 floats) are numbers, not text."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                duplicate = key in seen
            except TypeError:  # an unhashable key: PyYAML's own error follows
                continue
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} appears twice", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def read_yaml(path: Path, error: type[WrenchidError], what: str, label: str = "") -> Any:
    """Parse a YAML file; any failure is one ``error`` naming the file (and line).

    Args:
        path: the file.
        error: the WrenchidError subclass to raise (VehicleError, ConfigError...).
        what: what the file is, for messages ("the vehicle file").
        label: a prefix before the path in messages (e.g. ``--vehicle``), or ''.

    Returns:
        The parsed document (None for an empty file).
    """
    where = f"{label} {path}" if label else str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"{where}: no such file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise error(f"{where}: cannot read {what} ({err})") from None
    try:
        return yaml.load(text, Loader=_Loader)  # a SafeLoader subclass
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        at = f"line {mark.line + 1}" if mark is not None else "YAML"
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise error(f"{path}: {at}: not valid YAML ({problem})") from None
