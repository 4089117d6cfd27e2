"""``wrenchid inspect LOG``: what is in a log and which stream each topic maps to."""

from __future__ import annotations

import json
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from wrenchid.cli.common import FrameOpt, SampleRateOpt, TopicOpt, maybe_vehicle, read_options

if TYPE_CHECKING:
    from wrenchid.recording import Recording

__all__ = ["inspect_summary", "register"]


def inspect_summary(rec: Recording) -> dict[str, Any]:
    """A JSON-ready summary of a Recording (what ``inspect --json`` prints)."""
    from wrenchid.recording import EPOCH_2000_NS

    return {
        "path": str(rec.path),
        "format": rec.format,
        "start_ns": rec.start_ns,
        "end_ns": rec.end_ns,
        "duration_s": round(rec.duration_s, 6),
        "clock": rec.metadata.get("clock") or ("utc" if rec.start_ns >= EPOCH_2000_NS else None),
        "topics": [
            {
                "topic": t.topic,
                "type": t.msgtype,
                "count": t.count,
                "rate_hz": round(t.rate_hz, 3),
                "first_ns": t.first_ns,
                "last_ns": t.last_ns,
                "gaps": t.gaps,
                "stream": t.stream,
                "candidates": list(t.candidates),
            }
            for t in rec.topics
        ],
        "streams": {
            name: {
                "topic": s.source.topic,
                "type": s.source.msgtype,
                "field": s.source.field,
                "frame": s.source.frame,
                "stamp": s.source.stamp,
                "unit": s.unit,
                "columns": list(s.columns),
                "count": len(s),
                "rate_hz": round(s.rate_hz, 3),
            }
            for name, s in rec.streams.items()
        },
        "ambiguous": {k: list(v) for k, v in rec.ambiguous.items()},
        "issues": [{"kind": i.kind, "where": i.where, "message": i.message} for i in rec.issues],
        "parameters": len(rec.metadata.get("parameters") or {}),
        "annotations": [{"t_ns": t, "kind": k, "text": m}
                        for t, k, m in rec.metadata.get("annotations", ())],
    }


def _table(rows: list[list[str]], header: list[str]) -> str:
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    lines = ["  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True)).rstrip()]
    for r in rows:
        lines.append("  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
    return "\n".join(lines)


def _clock(rec: Recording) -> str:
    """`` (2023-10-31T07:42:40.389Z)`` for an absolute start, `` (since boot)`` for a PX4
    boot clock, with where a ULog's UTC time came from."""
    from wrenchid.recording import EPOCH_2000_NS

    if rec.start_ns < EPOCH_2000_NS:
        return " (since boot)" if rec.metadata.get("clock") == "boot" else ""
    sec, frac = divmod(rec.start_ns, 10**9)
    when = datetime.fromtimestamp(sec, tz=UTC).strftime("%Y-%m-%dT%H:%M:%S")
    src = rec.metadata.get("utc_source")
    return f" ({when}.{frac // 10**6:03d}Z" + (f", UTC from {src})" if src else ")")


def format_summary(rec: Recording) -> str:
    """The human-readable ``inspect`` text, in the manner of ``mcap info``."""
    out = [
        f"file:      {rec.path}",
        f"format:    {rec.format}",
        f"duration:  {rec.duration_s:.3f} s",
        f"start:     {rec.start_ns} ns{_clock(rec)}",
        f"end:       {rec.end_ns} ns",
        f"topics:    {len(rec.topics)}",
        "",
    ]
    rows = []
    for t in rec.topics:
        target = t.stream or ("ambiguous: " + "/".join(t.candidates) if t.candidates else "-")
        rows.append([t.topic, t.msgtype, str(t.count), f"{t.rate_hz:.1f}", str(t.gaps), target])
    out.append(_table(rows, ["topic", "type", "count", "rate_hz", "gaps", "stream"]))
    if rec.streams:
        out.append("")
        out.append("streams:")
        srows = []
        for name, s in rec.streams.items():
            src = s.source.topic + (f":{s.source.field}" if s.source.field else "")
            srows.append([name, src, str(len(s)), f"{s.rate_hz:.1f}", s.unit or "-",
                          s.source.frame, s.source.stamp])
        out.append(_table(srows, ["stream", "source", "count", "rate_hz", "unit", "frame",
                                  "stamps"]))
    out.extend(_log_notes(rec))
    if rec.ambiguous:
        out.append("")
        for k, v in rec.ambiguous.items():
            out.append(f"ambiguous: {k} could come from {', '.join(v)}; "
                       f"choose with --topic {k}=TOPIC")
    if rec.issues:
        out.append("")
        out.append("issues:")
        out.extend(f"  {i.message}" for i in rec.issues)
    return "\n".join(out)


_MAX_ANNOTATIONS = 40


def _log_notes(rec: Recording) -> list[str]:
    """The parameter count and the log's annotations (ArduPilot MSG, MODE, EV, ERR), each at
    its time from the start."""
    out: list[str] = []
    params = rec.metadata.get("parameters")
    if params:
        out += ["", f"parameters: {len(params)}"]
    notes = list(rec.metadata.get("annotations", ()))
    if notes:
        out += ["", f"annotations: {len(notes)}"]
        for t, kind, text in notes[:_MAX_ANNOTATIONS]:
            out.append(f"  {(t - rec.start_ns) * 1e-9:9.3f} s  {kind:<4}  {text}")
        if len(notes) > _MAX_ANNOTATIONS:
            out.append(f"  ... and {len(notes) - _MAX_ANNOTATIONS} more (--json lists all)")
    return out


def register(app: typer.Typer) -> None:
    """Add the ``inspect`` command."""

    @app.command("inspect")
    def inspect(
        log: Annotated[Path, typer.Argument(
            help="Log file (.mcap, .bag, .ulg, .bin, .csv) or bag dir.")],
        vehicle: Annotated[
            Path | None,
            typer.Option("--vehicle", "-v", help="Vehicle file: topics, pole pairs, F/T pose."),
        ] = None,
        topic: TopicOpt = None,
        frame: FrameOpt = "auto",
        rate: SampleRateOpt = None,
        as_json: Annotated[bool, typer.Option("--json", help="Print JSON for machines.")] = False,
    ) -> None:
        """Show topics, types, counts, rates, duration, gaps and the stream each maps to."""
        from wrenchid.logs import open_log

        veh = maybe_vehicle(vehicle)
        rec = open_log(log, read_options(veh, topic, frame, sample_rate_hz=rate))
        if as_json:
            typer.echo(json.dumps(inspect_summary(rec), indent=2))
        else:
            typer.echo(format_summary(rec))
