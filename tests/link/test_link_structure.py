"""Structure of the package: no import cycle inside link/, and nothing in mavplan changes
process-wide state (interpreter switch interval, environment, umask) at import or for a
flight."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "src" / "mavplan"
LINK = SRC / "link"

# Calls that change state for the whole process (and every other library in it).
PROCESS_WIDE_CALLS = {("sys", "setswitchinterval"), ("os", "umask"), ("os", "putenv"),
                      ("os", "unsetenv"), ("mavutil", "set_dialect")}


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imported_modules(path: Path) -> set[str]:
    """Every module a file imports, anywhere in it (module level, functions, TYPE_CHECKING):
    `from a.b import c` counts as a.b and, when a.b.c is a module, a.b.c too."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = _module_name(path).rsplit(".", 1)[0] if path.name != "__init__.py" \
        else _module_name(path)
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names)
    return found


def _link_graph() -> dict[str, set[str]]:
    modules = {_module_name(path): path for path in LINK.glob("*.py")}
    return {name: {other for other in _imported_modules(path)
                   if other in modules and other != name and other != "mavplan.link"}
            for name, path in modules.items()}


def _find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}   # 1 on the current path, 2 done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def test_the_import_graph_of_link_is_read_from_every_module() -> None:
    graph = _link_graph()
    assert len(graph) == len(list(LINK.glob("*.py"))) >= 20
    # A known edge, so an empty graph (a parsing mistake) cannot pass the cycle test.
    assert "mavplan.link._mavlink" in graph["mavplan.link.commands"]


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert _find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle_inside_link() -> None:
    cycle = _find_cycle(_link_graph())
    assert cycle is None, "import cycle: " + " → ".join(cycle or [])


def _process_wide_changes(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) \
                and isinstance(node.func.value, ast.Name):
            if (node.func.value.id, node.func.attr) in PROCESS_WIDE_CALLS:
                found.append(f"{node.func.value.id}.{node.func.attr} line {node.lineno}")
        # os.environ[...] = ..., os.environ.setdefault/update/pop(...), del os.environ[...]
        targets: list[ast.AST] = []
        if isinstance(node, (ast.Assign, ast.AugAssign, ast.Delete)):
            targets = node.targets if isinstance(node, (ast.Assign, ast.Delete)) \
                else [node.target]
        for target in targets:
            if isinstance(target, ast.Subscript) and _is_os_environ(target.value):
                found.append(f"os.environ write line {node.lineno}")
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) \
                and _is_os_environ(node.func.value) \
                and node.func.attr in {"setdefault", "update", "pop", "clear", "popitem"}:
            found.append(f"os.environ.{node.func.attr} line {node.lineno}")
    return found


def _is_os_environ(node: ast.AST) -> bool:
    return (isinstance(node, ast.Attribute) and node.attr == "environ"
            and isinstance(node.value, ast.Name) and node.value.id == "os")


def test_the_state_checker_sees_each_kind_of_change() -> None:
    sample = SRC.parent / "_sample_for_the_checker.py"
    text = ("import os, sys\nos.environ['A'] = '1'\nos.environ.setdefault('B', '1')\n"
            "sys.setswitchinterval(0.001)\nos.umask(0)\n")
    try:
        sample.write_text(text, encoding="utf-8")
        assert len(_process_wide_changes(sample)) == 4
    finally:
        sample.unlink()


def test_nothing_in_mavplan_changes_process_wide_state() -> None:
    offenders = {str(path.relative_to(SRC)): changes for path in SRC.rglob("*.py")
                 if (changes := _process_wide_changes(path))}
    assert offenders == {}


def test_importing_the_link_leaves_the_environment_alone() -> None:
    import os
    import subprocess
    import sys
    code = ("import os; before = dict(os.environ); import mavplan.link.session, "
            "mavplan.link.fly; print(dict(os.environ) == before)")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    env.pop("MAVLINK20", None)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, timeout=60, check=True)
    assert out.stdout.strip() == "True"


def test_an_open_connection_speaks_mavlink2_without_the_environment_variable() -> None:
    import os
    import subprocess
    import sys
    code = ("import os, socket\n"
            "sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); sock.bind(('127.0.0.1', 0))\n"
            "port = sock.getsockname()[1]; sock.close()\n"
            "from mavplan.link.session import Session\n"
            "with Session(f'udpin://127.0.0.1:{port}') as session:\n"
            "    packet = session.mav.heartbeat_encode(6, 8, 0, 0, 4).pack(session.mav)\n"
            "print(packet[0], 'MAVLINK20' in os.environ)\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    env.pop("MAVLINK20", None)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, timeout=60, check=True)
    assert out.stdout.split() == ["253", "False"]   # 0xFD: the MAVLink 2 start byte
