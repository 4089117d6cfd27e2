"""The style sheets and scripts inlined into every report page, read from the package.

The page's own code lives in files beside this module (``static/report.css``, ``report.js``,
``view3d.js``), the vendored chart library under ``vendor/`` with its licence (see
``vendor/README.md``); :func:`asset` reads them once per process. They are package data
(``pyproject.toml``), so an installed wrenchid writes the same pages as a checkout.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from importlib import resources

from wrenchid.errors import DataError

__all__ = ["SCRIPTS", "VENDORED", "Vendored", "asset", "inline_script", "inline_style"]


@dataclass(frozen=True)
class Vendored:
    """A third-party file inlined into the page.

    Attributes:
        name: the library.
        version: its version.
        licence: its licence (the text is in ``vendor/``).
        files: the package files of it that are inlined.
        source: where the files were taken from.
    """

    name: str
    version: str
    licence: str
    files: tuple[str, ...]
    source: str


VENDORED = (
    Vendored("uPlot", "1.6.32", "MIT", ("vendor/uPlot.iife.min.js", "vendor/uPlot.min.css"),
             "npm package uplot@1.6.32, dist/"),
)
"""The vendored libraries (the 3D view is drawn by ``static/view3d.js``, no library)."""

SCRIPTS = ("vendor/uPlot.iife.min.js", "static/view3d.js", "static/report.js")
"""Scripts of an interactive page, in the order they run."""

_CLOSE_SCRIPT = re.compile(r"</(script|style)", re.I)


@functools.cache
def asset(name: str) -> str:
    """The text of the package file ``wrenchid/report/<name>``.

    Raises:
        DataError: the file is missing from the installation, or holds a closing
            ``</script>`` or ``</style>`` that would end its inline element early.
    """
    try:
        text = resources.files("wrenchid.report").joinpath(name).read_text(encoding="utf-8")
    except (FileNotFoundError, OSError) as err:
        raise DataError(f"report asset {name}: missing from the installed package ({err})"
                        ) from err
    if _CLOSE_SCRIPT.search(text):
        raise DataError(f"report asset {name}: holds a closing script or style tag and cannot "
                        "be inlined")
    return text


def inline_style(names: tuple[str, ...]) -> str:
    """One ``<style>`` element holding the style sheets ``names``."""
    return "<style>" + "\n".join(asset(n) for n in names) + "</style>"


def inline_script(name: str) -> str:
    """A ``<script>`` element holding the script ``name``."""
    return f"<script>{asset(name)}</script>"
