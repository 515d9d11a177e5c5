"""The simulator's module structure, from its source: every import of every module under sitl/
(module level, inside functions and under TYPE_CHECKING alike), parsed with ast.

- the import graph of sitl's modules has no cycle;
- sitl never imports mavplan (the planner and the simulator meet only on the wire);
- sitl.vehicle imports no personality (sitl.px4, sitl.ardupilot): personalities are chosen by
  name in one place, sitl.personalities;
- sitl.core (physics, control cascade) imports nothing of sitl above it.
"""

from __future__ import annotations

import ast
from pathlib import Path

SITL_DIR = Path(__file__).resolve().parents[2] / "sitl"
PERSONALITIES = ("sitl.px4", "sitl.ardupilot")


def _module_name(path: Path) -> str:
    parts = path.relative_to(SITL_DIR.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(SITL_DIR.rglob("*.py"))}


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """Absolute names of every module `name` imports anywhere in its source. `from P import X`
    counts as an import of P.X when P.X is a module of sitl, else of P."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            for alias in node.names:
                submodule = f"{source}.{alias.name}"
                found.add(submodule if submodule in known else source)
    return found


def import_graph() -> dict[str, set[str]]:
    modules = _modules()
    known = set(modules)
    return {name: _imports(name, path, known) for name, path in modules.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str]:
    """One cycle of `graph` as [a, b, ..., a] (edges to names outside the graph ignored); []."""
    WHITE, GREY, BLACK = 0, 1, 2
    colour = dict.fromkeys(graph, WHITE)
    stack: list[str] = []

    def visit(node: str) -> list[str]:
        colour[node] = GREY
        stack.append(node)
        for target in sorted(graph[node]):
            if target not in graph:
                continue
            if colour[target] == GREY:
                return stack[stack.index(target):] + [target]
            if colour[target] == WHITE:
                cycle = visit(target)
                if cycle:
                    return cycle
        stack.pop()
        colour[node] = BLACK
        return []

    for node in sorted(graph):
        if colour[node] == WHITE:
            cycle = visit(node)
            if cycle:
                return cycle
    return []


def test_every_personality_module_is_seen() -> None:
    graph = import_graph()
    assert {"sitl.vehicle.server", "sitl.vehicle.mission", "sitl.px4.autopilot",
            "sitl.ardupilot.copter", "sitl.personalities", "sitl.core.sim"} <= set(graph)
    # the parser resolves relative, package and function-level imports
    assert "sitl.px4.commands" in graph["sitl.px4.autopilot"]
    assert "sitl.vehicle.telemetry" in graph["sitl.px4.autopilot"]
    assert {"sitl.px4.autopilot", "sitl.ardupilot.copter"} <= graph["sitl.personalities"]


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c", "x"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": {"x"}, "c": {"a", "b"}}) == []


def test_sitl_imports_have_no_cycle() -> None:
    assert find_cycle(import_graph()) == []


def test_sitl_never_imports_mavplan() -> None:
    offenders = {name: sorted(t for t in targets if t == "mavplan" or t.startswith("mavplan."))
                 for name, targets in import_graph().items()}
    assert {name: t for name, t in offenders.items() if t} == {}


def test_vehicle_imports_no_personality() -> None:
    graph = import_graph()
    offenders = {name: sorted(t for t in targets if t.startswith(PERSONALITIES) or t == "sitl.personalities"
                              or t == "sitl.server")
                 for name, targets in graph.items() if name.startswith("sitl.vehicle")}
    assert {name: t for name, t in offenders.items() if t} == {}


def test_core_imports_only_core() -> None:
    graph = import_graph()
    offenders = {name: sorted(t for t in targets if t.startswith("sitl") and not t.startswith("sitl.core"))
                 for name, targets in graph.items() if name.startswith("sitl.core")}
    assert {name: t for name, t in offenders.items() if t} == {}


def test_personalities_are_chosen_by_name() -> None:
    from sitl.personalities import AUTOPILOTS, personality
    from sitl.vehicle.params import ParamStore
    from sitl.vehicle.vehicle import Vehicle

    assert AUTOPILOTS == ("px4", "ardupilot")
    for name in AUTOPILOTS:
        chosen = personality(name)
        assert chosen.name == name
        assert issubclass(chosen.vehicle, Vehicle) and issubclass(chosen.params, ParamStore)
    assert personality("px4").vehicle.MAV_AUTOPILOT == 12        # MAV_AUTOPILOT_PX4
    assert personality("ardupilot").vehicle.MAV_AUTOPILOT == 3   # MAV_AUTOPILOT_ARDUPILOTMEGA
    assert "SYSID_THISMAV" in personality("ardupilot").params.DEFAULTS
    assert "MPC_XY_CRUISE" in personality("px4").params.DEFAULTS
    try:
        personality("inav")
    except ValueError as error:
        assert str(error) == "--autopilot must be one of px4, ardupilot, not 'inav'"
    else:
        raise AssertionError("an unknown personality was accepted")
