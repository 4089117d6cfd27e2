"""``wrenchid demo [-o reports/demo]``: identify, replay, iss and report on the bundled data."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from wrenchid.cli.common import echo

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    """Add the ``demo`` command."""

    @app.command("demo")
    def demo(
        output: Annotated[
            Path, typer.Option("--output", "-o", metavar="DIR",
                               help="Directory for the step outputs and report.html.")
        ] = Path("reports") / "demo",
        datasets: Annotated[
            Path | None, typer.Option("--datasets", metavar="DIR",
                                      help="Datasets folder (default: the bundled datasets/).")
        ] = None,
    ) -> None:
        """Run the main job on the bundled datasets: identify (stand) → identify (flight) →
        replay (multi-collision and wind flights) → iss (the paper's Appendix gains) → report;
        print the report's path and a one-screen summary."""
        from wrenchid.cli.report_cmd import progress_bar
        from wrenchid.demo import format_summary, run_demo

        def say(message: str) -> None:
            sys.stderr.write(f"wrenchid demo: {message}\n")

        with progress_bar() as bar:
            result = run_demo(output, datasets, progress=say, report_progress=bar)
        echo(format_summary(result))
