"""The simulator's module structure, from its source: every import of every module under sitl/
(module level, inside functions and under TYPE_CHECKING alike), parsed with ast.

- the import graph of sitl's modules has no cycle;
- sitl never imports mavplan (the planner and the simulator meet only on the wire);
- sitl.vehicle imports no personality (sitl.px4, sitl.ardupilot): personalities are chosen by
  name in one place, sitl.personalities;
- a personality imports no other personality: sitl.px4 and sitl.ardupilot each stand on
  sitl.vehicle (and sitl.core) alone, and neither vehicle class derives from the other;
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
    assert "sitl.vehicle.flight.multicopter" in graph["sitl.px4.autopilot"]
    assert "sitl.ardupilot.telemetry" in graph["sitl.ardupilot.copter"]        # from . import x
    assert "sitl.vehicle.telemetry" in graph["sitl.vehicle.flight.multicopter"]  # from P import x
    assert {"sitl.px4.autopilot", "sitl.ardupilot.copter"} <= graph["sitl.personalities"]


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c", "x"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": {"x"}, "c": {"a", "b"}}) == []


def test_sitl_imports_have_no_cycle() -> None:
    assert find_cycle(import_graph()) == []


def package_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """`graph` with every module replaced by its package (sitl.px4.modes → sitl.px4); a
    package's own __init__ counts as the package. Imports within one package are dropped."""
    def package(name: str) -> str:
        return name if (SITL_DIR.parent / name.replace(".", "/") / "__init__.py").exists() \
            else name.rpartition(".")[0]

    packages: dict[str, set[str]] = {}
    for name, targets in graph.items():
        own = package(name)
        packages.setdefault(own, set()).update(package(t) for t in targets if t in graph)
        packages[own].discard(own)
    return packages


def test_sitl_packages_have_no_cycle() -> None:
    """Layers, not only modules: sitl.core ← sitl.vehicle ← sitl.vehicle.flight ← sitl.px4 /
    sitl.ardupilot ← sitl.personalities; no package imports one that imports it back."""
    packages = package_graph(import_graph())
    assert {"sitl.vehicle", "sitl.vehicle.flight", "sitl.px4", "sitl.ardupilot"} <= set(packages)
    assert "sitl.vehicle" in packages["sitl.vehicle.flight"]
    assert find_cycle(packages) == []
    assert find_cycle(package_graph({"sitl.vehicle.vehicle": {"sitl.vehicle.flight.rtl"},
                                     "sitl.vehicle.flight.rtl": {"sitl.vehicle.geo"},
                                     "sitl.vehicle.geo": set()})) != []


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


def _personality_of(module: str) -> str | None:
    for package in PERSONALITIES:
        if module == package or module.startswith(package + "."):
            return package
    return None


def personality_crossings(graph: dict[str, set[str]]) -> dict[str, list[str]]:
    """Modules of one personality that import a module of another: {module: [imported]}."""
    crossings = {}
    for name, targets in graph.items():
        own = _personality_of(name)
        if own is None:
            continue
        foreign = sorted(t for t in targets if _personality_of(t) not in (None, own))
        if foreign:
            crossings[name] = foreign
    return crossings


def test_the_crossing_finder_finds_a_crossing() -> None:
    graph = {"sitl.ardupilot.copter": {"sitl.px4.modes", "sitl.vehicle.flight.rtl"},
             "sitl.px4.autopilot": {"sitl.px4.modes", "sitl.vehicle.vehicle"},
             "sitl.px4.modes": {"sitl.ardupilot"}, "sitl.vehicle.vehicle": set()}
    assert personality_crossings(graph) == {"sitl.ardupilot.copter": ["sitl.px4.modes"],
                                            "sitl.px4.modes": ["sitl.ardupilot"]}


def test_ardupilot_imports_nothing_of_px4_and_px4_nothing_of_ardupilot() -> None:
    graph = import_graph()
    assert any(name.startswith("sitl.ardupilot.") for name in graph)
    assert any(name.startswith("sitl.px4.") for name in graph)
    assert personality_crossings(graph) == {}


def test_personalities_stand_on_the_neutral_vehicle_side_by_side() -> None:
    from sitl.ardupilot.copter import Copter
    from sitl.px4.autopilot import Autopilot
    from sitl.vehicle.flight.multicopter import Multicopter
    from sitl.vehicle.vehicle import Vehicle

    for vehicle in (Autopilot, Copter):
        assert issubclass(vehicle, Multicopter) and issubclass(vehicle, Vehicle)
        # every class it derives from is its own or sitl.vehicle's
        assert {c.__module__.split(".")[1] for c in vehicle.__mro__[1:] if c is not object} \
            == {"vehicle"}
    assert not issubclass(Copter, Autopilot) and not issubclass(Autopilot, Copter)


def test_neutral_flight_layer_names_no_personality_parameter() -> None:
    """The shared behaviours read the SI tuning, never PX4's or ArduPilot's parameter names."""
    import re
    flight = SITL_DIR / "vehicle" / "flight"
    pattern = re.compile(r"""params\[|\[["'](MPC|NAV|MIS|COM|GF|RTL|WPNAV|FENCE|ANGLE)_""")
    offenders = {p.name: [line.strip() for line in p.read_text(encoding="utf-8").splitlines()
                          if pattern.search(line)]
                 for p in sorted(flight.glob("*.py"))}
    assert {name: lines for name, lines in offenders.items() if lines} == {}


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
