"""The fleet branch of `mavplan compile`: FLEET.yaml → fleet plan file, report, plot."""

from __future__ import annotations

import argparse

from mavplan.errors import InputError

# Options of `mavplan compile` that belong to one mission: each mission file carries its own.
_MISSION_ONLY = {"fence": "--fence", "corridor": "--corridor",
                 "corridor_vertical": "--corridor-vertical", "plot_corridors": "--plot-corridors"}


def run_fleet(args: argparse.Namespace) -> int:
    from mavplan.fileio import Output, check_outputs, write_outputs
    from mavplan.fleet.compile import compile_fleet
    from mavplan.fleet.fleet_file import fleet_to_json
    from mavplan.fleet.report import fleet_report
    from mavplan.fleet.yaml_format import load_fleet

    for attribute, option in _MISSION_ONLY.items():
        if getattr(args, attribute, None) not in (None, False):
            raise InputError(args.mission, "applies to one mission; give it in each mission "
                             "file of the fleet", item=option)
    spec = load_fleet(args.mission)
    outputs = [Output(args.output, "-o")]
    if args.plot is not None:
        outputs.append(Output(args.plot, "--plot"))
    inputs = [args.mission] + [v.mission_path for v in spec.vehicles]
    check_outputs(outputs, inputs)   # before the work, so a typo costs nothing
    fleet = compile_fleet(spec)
    files: list[tuple[Output, bytes | str]] = [(outputs[0], fleet_to_json(fleet))]
    if args.plot is not None:
        from mavplan.fleet.plot import fleet_figure_png
        files.append((outputs[1], fleet_figure_png(fleet)))
    write_outputs(files, inputs)     # all or nothing
    if not args.quiet:
        print(fleet_report(fleet))
        print(f"wrote {args.output}" + (f" and {args.plot}" if args.plot else ""))
    return 0
