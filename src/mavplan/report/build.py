"""`build_report`: read a tlog, summarise it, write PNG plots, summary.md and summary.json."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from mavplan.errors import InputError
from mavplan.fileio import Output, check_outputs, write_outputs
from mavplan.report import plots
from mavplan.report.flight import extract_flight, scan_for_report
from mavplan.report.markdown import render_markdown
from mavplan.report.summary import summarise


def _finite(value: Any) -> Any:
    """JSON has no NaN/inf: write them as null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def default_output_dir(tlog_path: str | Path) -> Path:
    """`<stem>_report` in the current directory (the tlog's own folder may be read-only)."""
    return Path(f"{Path(tlog_path).stem}_report")


def build_report(tlog_path: str | Path, out_dir: str | Path | None = None,
                 plan_path: str | Path | None = None, dialect: str = "ardupilotmega",
                 plots_wanted: bool = True, geojson: bool = False) -> dict[str, Any]:
    """Analyse a tlog and write the report into `out_dir`; returns the JSON-ready summary.
    With `geojson`, the flown track also goes to `track.geojson` (report/geo.py).

    Bad input (unreadable tlog or plan, a file that is not a tlog, a plan that is not this
    flight's, an output folder or file that may not be written, an output that is an input)
    raises InputError before anything is written; the files are written all or none
    (`mavplan.fileio.write_outputs`).
    """
    out = Path(out_dir) if out_dir is not None else default_output_dir(tlog_path)
    inputs = [tlog_path, plan_path]
    names = ("summary.md", "summary.json") + (("track.geojson",) if geojson else ())
    check_outputs([Output(out / name, "-o") for name in names], inputs, create_folders=True)
    plan = None
    if plan_path is not None:   # first: a bad plan is refused before a long log is read
        from mavplan.plan import load_plan  # the plan layer is optional for plain reports
        plan = load_plan(plan_path)
    scan = scan_for_report(tlog_path, dialect)
    refusal = scan.stats.not_a_tlog()
    if refusal is not None:
        raise InputError(tlog_path, refusal)
    flight = extract_flight(scan)
    del scan   # the flight holds what the report uses; the scan's arrays can go
    report = summarise(flight, str(tlog_path))
    images: dict[str, bytes] = {}
    if plan is not None:
        from mavplan.report.plan_agreement import check_home, check_overlap
        from mavplan.report.plan_compare import compare_with_plan, plan_plots
        warnings = check_home(flight, plan, plan_path)
        comparison = compare_with_plan(flight, plan)
        warnings += check_overlap(comparison, plan_path)
        report["plan"] = comparison.summary()
        report["plan"]["warnings"] = warnings
        if plots_wanted:
            images.update(plan_plots(flight, plan, comparison))
    else:
        report["plan"] = None
    if plots_wanted:
        images["track"] = plots.track_plot(flight)
        images["altitude_speed"] = plots.altitude_speed_plot(flight)
        images["modes"] = plots.mode_timeline_plot(flight)
    report["files"] = {key: f"{key}.png" for key in images}
    report["files"]["markdown"] = "summary.md"
    report["files"]["json"] = "summary.json"
    files: list[tuple[Output, bytes | str]] = [
        (Output(out / f"{key}.png", "-o"), png) for key, png in images.items()]
    if geojson:
        from mavplan.report.geo import flight_geojson
        files.append((Output(out / "track.geojson", "-o"), flight_geojson(flight,
                                                                          str(tlog_path))))
        report["files"]["geojson"] = "track.geojson"
    report = _finite(report)
    files.append((Output(out / "summary.md", "-o"), render_markdown(report)))
    files.append((Output(out / "summary.json", "-o"), json.dumps(report, indent=2) + "\n"))
    write_outputs(files, inputs, create_folders=True)
    return report
