"""Self-contained HTML reports of wrenchid results (``wrenchid report``).

:func:`build_report` reads result directories (identification report data, replay outputs, ISS
outputs; see :mod:`wrenchid.report.inputs`) and returns one HTML page with no external assets
and no network access: every figure is an inline SVG (what prints, and what shows without
JavaScript), and the time series and the contact view are also interactive (zoom, pan, linked
cursors, events linked to their table rows, a 3D view of each contact; the chart library and
the page's scripts inlined, the data as compact JSON; :mod:`wrenchid.report.interactive`).
:func:`write_report` writes it in one transaction (:class:`wrenchid.fileio.Transaction`): the
new page or nothing.

Sections appear for what the directories contain: Overview, Identification, Replay, ISS,
Provenance (always).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path

from wrenchid import __version__
from wrenchid.errors import ConfigError
from wrenchid.fileio import write_text
from wrenchid.report.figures import Context
from wrenchid.report.fleet import fleet_section
from wrenchid.report.html import Section, document
from wrenchid.report.identify import identify_figure_count, identify_section
from wrenchid.report.inputs import ReportInputs, load_inputs
from wrenchid.report.iss import iss_section
from wrenchid.report.overview import overview_section, summary_lines
from wrenchid.report.provenance import generated_at, provenance_section
from wrenchid.report.replay import replay_figure_count, replay_section

__all__ = [
    "DEFAULT_TITLE",
    "ReportInputs",
    "build_report",
    "check_output",
    "load_inputs",
    "render_report",
    "summary_lines",
    "write_html",
    "write_report",
]

DEFAULT_TITLE = "wrenchid report"

Progress = Callable[[str, int, int], None]


def render_report(inputs: ReportInputs, title: str = DEFAULT_TITLE,
                  progress: Progress | None = None,
                  max_points: int | None = 1600, interactive: bool = True) -> str:
    """The HTML page for already-loaded inputs.

    Args:
        inputs: what :func:`load_inputs` found.
        title: the page title.
        progress: called as ``progress(description, done, total)`` after each figure.
        max_points: display points per plotted line of the static figures (min/max
            envelopes); None plots every sample (slow for long logs, used by the benchmark as
            the baseline).
        interactive: add the interactive figures (False: static SVG figures only, and no
            script but the one opening collapsed details for printing).
    """
    total = (sum(identify_figure_count(d) for d in inputs.identify)
             + sum(replay_figure_count(d) for d in inputs.replay)
             + sum(1 + (2 if s.sweeps is not None else 0) + 1 for s in inputs.iss))
    ctx = Context(max_points=max_points, progress=progress, total_figures=total,
                  interactive=interactive)
    sections: list[Section] = [overview_section(ctx, inputs)]
    if inputs.fleet:
        sections.append(fleet_section(ctx, inputs.fleet))
    if inputs.identify:
        sections.append(identify_section(ctx, inputs.identify))
    if inputs.replay:
        sections.append(replay_section(ctx, inputs.replay))
    if inputs.iss:
        sections.append(iss_section(ctx, inputs.iss))
    sections.append(provenance_section(ctx, inputs, title))
    subtitle = (f"{inputs.count} result director{'y' if inputs.count == 1 else 'ies'} · "
                f"generated {generated_at()} · wrenchid {__version__}")
    footer = ("Frames: world NED, body FRD; SI units; equation numbers refer to Tomić, Ott, "
              "Haddadin, IEEE T-RO 2017.")
    return document(title, subtitle, sections, footer, interactive)


def build_report(dirs: Sequence[str | os.PathLike[str]], title: str = DEFAULT_TITLE,
                 progress: Progress | None = None, max_points: int | None = 1600,
                 interactive: bool = True) -> str:
    """Read the result directories and return the report as one HTML string (arguments as for
    :func:`render_report`).

    Raises:
        ConfigError: an argument that is not a directory.
        DataError: no results under an argument, or a damaged result file.
    """
    return render_report(load_inputs(dirs, progress), title, progress, max_points, interactive)


def check_output(out: str | os.PathLike[str]) -> Path:
    """``out`` as a Path after checking it can name a report (before any work is done).

    Raises:
        ConfigError: ``out`` is a directory or not a ``.html`` name.
    """
    target = Path(out)
    if target.is_dir():
        raise ConfigError(f"{target}: expected a file name for the report, got a directory")
    if target.suffix.lower() not in (".html", ".htm"):
        raise ConfigError(f"{target}: expected a .html file name for the report")
    return target


def write_html(text: str, out: str | os.PathLike[str]) -> Path:
    """Write a report's HTML to ``out`` (a transaction of one file: the new page or, on any
    failure, the old one).

    Raises:
        ConfigError: ``out`` is a directory or not a ``.html`` name. OutputError: it cannot be
            written.
    """
    return write_text(check_output(out), text)


def write_report(dirs: Sequence[str | os.PathLike[str]], out: str | os.PathLike[str],
                 title: str = DEFAULT_TITLE, progress: Progress | None = None,
                 interactive: bool = True) -> Path:
    """Build the report of ``dirs`` and write it to ``out`` (``interactive``: see
    :func:`render_report`).

    Nothing is written when reading or rendering fails; an existing file at ``out`` is then
    left as it was.

    Returns:
        The path written.
    """
    target = check_output(out)
    return write_html(build_report(dirs, title, progress, interactive=interactive), target)
