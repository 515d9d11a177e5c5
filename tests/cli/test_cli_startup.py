"""`mavplan` starts without loading the heavy libraries its subcommands use."""

from __future__ import annotations

import subprocess
import sys

HEAVY = ("matplotlib", "pymavlink", "numpy", "scipy", "mavsdk")


def _loaded_after(code: str) -> list[str]:
    """Top-level heavy packages in sys.modules after running `code` in a fresh interpreter."""
    probe = (f"import sys\n{code}\n"
             f"print(' '.join(sorted({{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r}))))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         timeout=60, check=True)
    return out.stdout.split()


def test_building_the_parser_loads_no_heavy_library() -> None:
    assert _loaded_after("from mavplan.cli.main import build_parser; build_parser()") == []


def test_help_of_every_subcommand_loads_no_heavy_library() -> None:
    code = ("import argparse\nfrom mavplan.cli.main import build_parser\n"
            "p = build_parser()\n"
            "sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))\n"
            "assert len(sub.choices) >= 10\n"
            "for parser in sub.choices.values():\n"
            "    parser.format_help()\n")
    assert _loaded_after(code) == []


def test_python_m_sitl_parser_loads_no_heavy_library() -> None:
    code = ("import argparse\nfrom sitl.cli import add_arguments\n"
            "add_arguments(argparse.ArgumentParser())")
    assert _loaded_after(code) == []


def test_the_report_command_still_loads_what_it_needs() -> None:
    # The lazy import is real: running the command's module function pulls matplotlib in.
    loaded = _loaded_after("from mavplan.report.build import build_report")
    assert "matplotlib" in loaded
