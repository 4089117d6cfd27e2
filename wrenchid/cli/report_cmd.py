"""``wrenchid report DIR... -o report.html``: one self-contained HTML file of the results."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer

from wrenchid.cli.common import echo

__all__ = ["progress_bar", "register"]


@contextmanager
def progress_bar(enabled: bool | None = None) -> Iterator[Callable[[str, int, int], None]]:
    """A rich progress bar on stderr as a ``progress(description, done, total)`` callback.

    Shown only when stderr is a terminal (``enabled=None``), so logs and pipes stay clean.
    """
    show = sys.stderr.isatty() if enabled is None else enabled
    if not show:
        yield lambda _d, _n, _t: None
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("{task.description:<28}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task("report", total=None)

        def update(description: str, done: int, total: int) -> None:
            bar.update(task, description=description, completed=done, total=total)

        yield update


def register(app: typer.Typer) -> None:
    """Add the ``report`` command."""

    @app.command("report")
    def report(
        dirs: Annotated[
            list[Path],
            typer.Argument(metavar="DIR...", help="Result directories: identify --report-data, "
                           "replay -o or iss -o outputs (searched two levels deep)."),
        ],
        output: Annotated[
            Path, typer.Option("--output", "-o", metavar="report.html",
                               help="The HTML file to write.")
        ] = Path("report.html"),
        title: Annotated[
            str, typer.Option("--title", help="Title of the report.")
        ] = "wrenchid report",
        static: Annotated[
            bool, typer.Option("--static", help="Static figures only (inline SVG, no script): "
                               "no zoom, cursors, event links or 3D view.")
        ] = False,
    ) -> None:
        """Write one self-contained HTML report (inline figures and scripts, no network) of
        the results in DIR...: identification, replay, ISS and provenance sections for what
        they contain, with interactive time series and 3D contact views."""
        from wrenchid.report import (
            check_output,
            load_inputs,
            render_report,
            summary_lines,
            write_html,
        )

        check_output(output)
        with progress_bar() as progress:
            inputs = load_inputs(dirs, progress)
            html = render_report(inputs, title, progress, interactive=not static)
            path = write_html(html, output)
        for line in summary_lines(inputs):
            echo(line)
        echo(f"report: {path} ({path.stat().st_size / 1e6:.2f} MB)")
