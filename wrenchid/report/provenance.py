"""The provenance section: which files the report was drawn from (with SHA-256), what the
producing commands recorded about their inputs, versions and options, and every warning."""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

from wrenchid.digest import file_sha256
from wrenchid.outputs import InputRecord, RunRecord
from wrenchid.report.assets import VENDORED
from wrenchid.report.figures import Context
from wrenchid.report.html import Block, Cell, Num, Raw, Section, definition_list, esc, table
from wrenchid.report.inputs import FleetData, IdentifyData, IssData, ReplayData, ReportInputs

__all__ = [
    "REPORT_PACKAGES",
    "file_sha256",
    "flatten",
    "generated_at",
    "package_versions",
    "provenance_section",
    "run_warnings",
]

REPORT_PACKAGES = ("wrenchid", "numpy", "scipy", "pandas", "pyarrow", "matplotlib", "cvxpy")
"""Packages whose versions the report records for itself."""


def package_versions(names: Iterable[str] = REPORT_PACKAGES) -> dict[str, str]:
    """Installed versions of ``names`` (absent ones are skipped), plus Python's."""
    out = {"python": platform.python_version()}
    for n in names:
        try:
            out[n] = metadata.version(n)
        except metadata.PackageNotFoundError:
            continue
    return out


def generated_at() -> str:
    """UTC time of the report, or the time in ``SOURCE_DATE_EPOCH`` for reproducible builds."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    try:
        t = float(epoch) if epoch else time.time()
    except ValueError:
        t = time.time()
    return time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime(t))


def flatten(obj: Any, prefix: str = "", limit: int = 400) -> list[tuple[str, str]]:
    """Nested mappings as ``(dotted.key, value text)`` rows; lists of scalars stay one row."""
    rows: list[tuple[str, str]] = []

    def walk(o: Any, key: str) -> None:
        if len(rows) >= limit:
            return
        if isinstance(o, Mapping):
            if not o:
                rows.append((key, "{}"))
            for k, v in o.items():
                walk(v, f"{key}.{k}" if key else str(k))
        elif isinstance(o, list) and o and any(isinstance(v, Mapping | list) for v in o):
            for i, v in enumerate(o):
                walk(v, f"{key}[{i}]")
        else:
            text = json.dumps(o, ensure_ascii=False) if not isinstance(o, str) else o
            rows.append((key, text if len(text) <= 300 else text[:297] + "..."))

    walk(obj, prefix)
    return rows


def run_warnings(run: RunRecord | None) -> list[str]:
    """The warnings a ``run.json`` records."""
    return list(run.warnings) if run is not None else []


def _files_table(ctx: Context, files: Sequence[Path], caption: str, anchor: str) -> str:
    rows: list[list[Cell]] = []
    for p in files:
        size = p.stat().st_size
        rows.append([p.name, Num(size), Raw(f'<span class="hash">{file_sha256(p)}</span>')])
    return table(["file", "bytes", "SHA-256"], rows, caption=caption,
                 table_id=ctx.anchor(anchor))


def _path_and_hash(path: str, sha: str) -> str:
    """A path with its SHA-256 on the line below (as cell markup)."""
    h = f'<span class="hash">{esc(sha)}</span>' if sha else ""
    return f"<code>{esc(path)}</code>{h}"


def _warnings_html(items: Sequence[str]) -> str:
    if not items:
        return "<p>No warnings.</p>"
    return "<ul class=\"warnings\">" + "".join(f"<li>{esc(w)}</li>" for w in items) + "</ul>"


def _kv_table(rows: Sequence[tuple[str, str]], caption: str, anchor: str,
              ctx: Context) -> str:
    return table(["key", "value"], [[k, v] for k, v in rows], caption=caption,
                 table_id=ctx.anchor(anchor))


def _input_row(role: str, rec: InputRecord) -> list[Cell]:
    details = [(k, v) for k, v in (("relative_path", rec.relative_path), ("format", rec.format),
                                   ("size_bytes", rec.size_bytes)) if v is not None]
    return [role, Raw(_path_and_hash(rec.path, rec.sha256)),
            ", ".join(f"{k}={v}" for k, v in details)]


def _replay_block(ctx: Context, d: ReplayData) -> Block:
    b = Block(f"Replay: {d.label}", ctx.anchor(f"prov-replay-{d.label}"))
    b.body.append(f"<p>Directory <code>{esc(d.path)}</code>.</p>")
    b.body.append(_files_table(ctx, d.files, "Files read by this report",
                               f"prov-files-{d.label}"))
    run = d.run
    if run is not None:
        rows = [_input_row("log", run.inputs.log)]
        if run.inputs.vehicle is not None:
            rows.append(_input_row("vehicle", run.inputs.vehicle))
        b.body.append(table(["role", "input and SHA-256 (as recorded)", "details"], rows,
                            caption="Inputs recorded by replay",
                            table_id=ctx.anchor(f"prov-inputs-{d.label}")))
        parts: tuple[tuple[str, str, Mapping[str, Any]], ...] = (
            ("packages", "Versions recorded by replay", dict(run.packages)),
            ("options", "Options", run.options.to_dict()),
            ("thresholds", "Detector thresholds used", run.thresholds.to_dict()),
            ("control_wrench", "Control wrench", run.control_wrench.to_dict()),
            ("grid", "Time grid", run.grid.to_dict()),
            ("streams", "Streams read from the log",
             {k: v.to_dict() for k, v in run.streams.items()}))
        for key, caption, part in parts:
            if part:
                b.body.append(_kv_table(flatten(part), caption, f"prov-{key}-{d.label}", ctx))
    warns = run_warnings(run) + list(d.warnings)
    b.body.append("<h4>Warnings</h4>" + _warnings_html(warns))
    return b


def _identify_block(ctx: Context, d: IdentifyData) -> Block:
    b = Block(f"Identification: {d.label}", ctx.anchor(f"prov-identify-{d.label}"))
    b.body.append(f"<p>Directory <code>{esc(d.path)}</code>.</p>")
    b.body.append(_files_table(ctx, d.files, "Files read by this report",
                               f"prov-files-{d.label}"))
    warns: list[str] = []
    for m in d.manifest.get("modes", []):
        mode = str(m.get("mode"))
        rows: list[list[Cell]] = []
        for dd in m.get("data") or []:
            rows.append([
                Raw(_path_and_hash(str(dd.get("path", "")), str(dd.get("sha256", "")))),
                str(dd.get("format", "")),
                Num(dd.get("duration_s")),
                Num(dd.get("samples_fit")),
                Num(dd.get("samples_holdout")),
                ", ".join(f"{k}: {v}" for k, v in (dd.get("excluded") or {}).items()) or "–",
            ])
        if rows:
            b.body.append(table(["log and SHA-256", "format", "duration (s)", "fit samples",
                                 "held-out samples", "excluded"], rows,
                                caption=f"Logs used by the {mode} identification",
                                table_id=ctx.anchor(f"prov-logs-{d.label}-{mode}")))
        methods = []
        for name, fit in (m.get("fits") or {}).items():
            for k, v in flatten(fit.get("method") or {}):
                methods.append((f"{name}: {k}", v))
        if methods:
            b.body.append("<details><summary>Fit methods and options "
                          f"({esc(mode)})</summary>"
                          + _kv_table(methods, f"Fit methods ({mode})",
                                      f"prov-methods-{d.label}-{mode}", ctx) + "</details>")
        warns.extend(f"{mode}: {w}" for w in m.get("warnings") or [])
    b.body.append("<h4>Warnings</h4>" + _warnings_html(warns))
    return b


def _iss_block(ctx: Context, d: IssData) -> Block:
    b = Block(f"ISS: {d.label}", ctx.anchor(f"prov-iss-{d.label}"))
    b.body.append(f"<p>Directory <code>{esc(d.path)}</code>.</p>")
    b.body.append(_files_table(ctx, d.files, "Files read by this report",
                               f"prov-files-{d.label}"))
    r = d.result
    rows = [
        ("gains file", str(r.gains.source or "–")),
        ("wrenchid version", r.wrenchid_version),
        ("state convention", r.convention),
        ("Q form", r.q_form),
        ("θ", str(r.theta)),
        ("SDP solver", r.lmi.solver),
        ("γ minimisation", r.gamma_optimum.method),
    ]
    b.body.append(_kv_table(rows, "Inputs and options", f"prov-iss-opts-{d.label}", ctx))
    b.body.append("<h4>Warnings</h4>" + _warnings_html([]))
    return b


def _fleet_block(ctx: Context, d: FleetData) -> Block:
    b = Block(f"Fleet: {d.label}", ctx.anchor(f"prov-fleet-{d.label}"))
    b.body.append(f"<p>Directory <code>{esc(d.path)}</code>.</p>")
    files = [d.path / n for n in ("fleet.parquet", "failures.csv") if (d.path / n).is_file()]
    b.body.append(_files_table(ctx, files, "Files read by this report",
                               f"prov-files-{d.label}"))
    warns = [f"{r.get('log', '')}: {r.get('message', '')}" for _, r in d.failures.iterrows()]
    b.body.append("<h4>Logs that failed</h4>" + _warnings_html(warns[:200]))
    return b


def provenance_section(ctx: Context, inputs: ReportInputs, title: str) -> Section:
    """The provenance section for everything the report was built from."""
    sec = Section("Provenance", ctx.anchor("provenance"))
    versions = package_versions()
    sec.intro.append(definition_list([
        ("report", title),
        ("generated", generated_at()),
        ("arguments", " ".join(str(r) for r in inputs.roots)),
        ("built with", ", ".join(f"{k} {v}" for k, v in versions.items())),
        ("inlined in the page", ", ".join(f"{v.name} {v.version} ({v.licence} licence)"
                                          for v in VENDORED) if ctx.interactive
         else "no script library (static figures)"),
        ("platform", f"{platform.system()} {platform.machine()}, "
                     f"{os.cpu_count() or '?'} cores, {sys.implementation.name}"),
    ]))
    for d in inputs.identify:
        sec.blocks.append(_identify_block(ctx, d))
    for r in inputs.replay:
        sec.blocks.append(_replay_block(ctx, r))
    for s in inputs.iss:
        sec.blocks.append(_iss_block(ctx, s))
    for f in inputs.fleet:
        sec.blocks.append(_fleet_block(ctx, f))
    return sec
