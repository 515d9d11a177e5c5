"""The text report `mavplan compile FLEET.yaml` prints."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mavplan.fleet.compile import FleetPlan

PAIRS_SHOWN = 10  # closest pairs the report lists; the fleet plan file keeps them all


def fleet_report(fleet: FleetPlan) -> str:
    """Schedule, the closest pairs and their certified separations (several lines, no trailing
    newline)."""
    rule = fleet.rule
    o = fleet.origin
    vertical = (f" and {rule.vertical_m:g} m vertical at the same moment"
                if rule.vertical_m is not None else " (horizontal only)")
    lines = [f"fleet     {fleet.name}" + (f"  ({fleet.source})" if fleet.source else ""),
             f"vehicles  {len(fleet.vehicles)}; frame: NED from {o.lat_deg:.7f}, "
             f"{o.lon_deg:.7f}, {o.alt_m:.1f} m (system {fleet.vehicles[0].system_id}'s home)",
             f"rule      a conflict is closer than {rule.horizontal_m:g} m horizontal{vertical}",
             f"{'schedule':<10}{'system':>6}{'start':>11}{'added':>11}{'duration':>11}  "
             f"{'end':<5} mission"]
    for v in fleet.vehicles:
        added = f"+{v.added_delay_s:.2f} s" if v.added_delay_s > 0 else "-"
        lines.append(f"{'':<10}{v.system_id:>6}{v.start_s:>9.2f} s{added:>11}"
                     f"{v.plan.duration_s:>9.2f} s  {v.plan.end_action.value:<5} "
                     f"{Path(v.mission).name}")
    sep = fleet.separations
    count = sep.pairs.shape[0]
    if count == 0:
        lines.append("pairs     none (one vehicle)")
    else:
        order = np.argsort(sep.horizontal_m, kind="stable")
        close = int(np.count_nonzero(sep.horizontal_m < rule.horizontal_m))
        best = int(order[0])
        a, b = (fleet.vehicles[i].system_id for i in sep.pairs[best])
        lines.append(f"pairs     {count} certified, no conflict; closest "
                     f"{max(sep.horizontal_m[best], 0.0):.2f} m horizontally (systems {a} and {b} at "
                     f"t = {sep.time_s[best]:.2f} s)")
        if rule.vertical_m is not None:
            lines.append(f"  {close} pair{'s' if close != 1 else ''} within {rule.horizontal_m:g}"
                         f" m horizontally, each at least {rule.vertical_m:g} m apart "
                         "vertically while that close")
        lines.append(f"  {'closest pairs':<16}{'horizontal':>12}{'vertical':>11}{'at':>11}"
                     + ("   vertical while within" if close and rule.vertical_m else ""))
        for i in order[:PAIRS_SHOWN]:
            a, b = (fleet.vehicles[k].system_id for k in sep.pairs[i])
            within = (f"{sep.vertical_within_m[i]:>12.2f} m"
                      if math.isfinite(sep.vertical_within_m[i]) else "")
            lines.append(f"  {f'{a} - {b}':<16}{max(sep.horizontal_m[i], 0.0):>10.2f} m"
                         f"{sep.vertical_m[i]:>9.2f} m{sep.time_s[i]:>9.2f} s{within}")
        if count > PAIRS_SHOWN:
            lines.append(f"  ... {count - PAIRS_SHOWN} more pairs in the plan file")
    residual = max(v.frame.residual_m for v in fleet.vehicles)
    if residual > 0 or not math.isfinite(residual):
        lines.append(f"frame     largest conversion residual {residual * 1000:.3g} mm "
                     "(subtracted from the separations)")
    lines += [f"warning: {w}" for w in fleet.warnings()]
    return "\n".join(lines)
