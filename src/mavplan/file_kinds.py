"""What kind of file an input is: the one rule every command uses.

The content decides first, then the extension:

    compiled plan   JSON whose head names the format "mavplan.plan" (`mavplan compile`)
    fleet plan      JSON whose head names the format "mavplan.fleet" (a compiled fleet)
    wpl             text starting with a "QGC WPL" header (any extension)
    qgc plan        other JSON (a QGroundControl .plan), unless the extension says YAML
    yaml            .yaml / .yml (a mission, or a fleet file with a top-level `fleet:` key)
    then by extension: .plan/.json → qgc plan, .waypoints/.txt/.mission → wpl

Anything else is an InputError naming the file.
"""

from __future__ import annotations

from pathlib import Path

from mavplan.errors import InputError

COMPILED_PLAN = "compiled plan"
FLEET_PLAN = "fleet plan"
QGC_PLAN = "plan"
WPL = "wpl"
YAML = "yaml"

YAML_SUFFIXES = frozenset({".yaml", ".yml"})
QGC_PLAN_SUFFIXES = frozenset({".plan", ".json"})
WPL_SUFFIXES = frozenset({".waypoints", ".txt", ".mission"})
HEAD_BYTES = 4096   # where a compiled file names its format (the first key written)



def kind_of_text(path: str | Path, text: str) -> str:
    """The kind of the file `path` whose text (or its first HEAD_BYTES) is `text`."""
    source = Path(path)
    body = text.lstrip("\ufeff").lstrip()
    if not body:
        raise InputError(source, "empty file", item="file")
    suffix = source.suffix.lower()
    if body.startswith("QGC WPL"):
        return WPL
    if body.startswith("{") and suffix not in YAML_SUFFIXES:
        compact = "".join(body[:HEAD_BYTES].split())
        if compact.startswith('{"format":"mavplan.fleet"'):   # its first key (a fleet
            return FLEET_PLAN                                 # holds plans, named too)
        if '"mavplan.plan"' in compact:
            return COMPILED_PLAN
        return QGC_PLAN
    if suffix in YAML_SUFFIXES:
        return YAML
    if suffix in QGC_PLAN_SUFFIXES:
        return QGC_PLAN
    if suffix in WPL_SUFFIXES:
        return WPL
    raise InputError(source, f"unknown mission format (extension '{suffix}'; expected "
                     ".yaml, .plan or .waypoints/.txt)", item="file")


def kind_of_file(path: str | Path) -> str:
    """The kind of the regular file `path`, from its first HEAD_BYTES (InputError for a
    file that cannot be read, is not a regular file, or is of no known kind)."""
    from mavplan.fileio import read_input_head
    head = read_input_head(path, HEAD_BYTES).decode("utf-8", "replace")
    return kind_of_text(path, head)


def is_mission_kind(kind: str) -> bool:
    """A mission file (YAML, QGC plan, WPL) rather than a compiled one."""
    return kind in (YAML, QGC_PLAN, WPL)
