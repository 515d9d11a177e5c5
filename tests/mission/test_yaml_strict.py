"""The strict YAML reader gives what `yaml.safe_load` gives for every document without
anchors, aliases, duplicate keys or uncommon tags, whatever the scalars' spelling."""

from __future__ import annotations

import datetime
import math
from pathlib import Path

import pytest
import yaml

from mavplan.errors import InputError
from mavplan.mission.yaml_strict import parse_yaml

SOURCE = Path("m.yaml")
SPELLINGS = ["1", "-1", "+1", "0", "-0", "07", "0o7", "0x1F", "0b101", "1_000", "1:30", "190:20:30",
             "1.5", "-1.5", "+1.5", "1.", "-1.", ".5", "-.5", "+.5", "1e3", "1.0e3", "1.0e+3",
             "1.0e-3", "-2.5E+07", "1_0.5", "1:30.5", ".inf", "-.inf", "+.inf", ".Inf", ".nan",
             ".NaN", "nan", "inf", "yes", "No", "on", "OFF", "true", "False", "y", "n", "null",
             "Null", "~", "", "2024-01-01", "2024-01-01 10:00:00", "north_m", "n0", "1a",
             "0.1.2", "--1", "1e", "123456789012345678901234567890", "3.4028236e38",
             "'1.5'", '"7"', "!!str 5", "!!float 5", "!!int 0x10", "!!null ''", "!!bool yes"]


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1, a) ==
                                                     math.copysign(1, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return list(a) == list(b) and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


@pytest.mark.parametrize("spelling", SPELLINGS)
def test_every_spelling_reads_as_safe_load_reads_it(spelling: str) -> None:
    documents = [f"value: {spelling}\n", f"- {spelling}\n- [{spelling}, 2]\n",
                 f"{{a: {spelling}, b: [{spelling}]}}\n",
                 f"k{spelling.strip(chr(39) + chr(34) + '!')}: {spelling}\n"
                 f"nested:\n  - {{x: {spelling}}}\n"]
    for text in documents:
        try:
            expected = yaml.safe_load(text)
        except yaml.YAMLError:
            with pytest.raises(InputError, match="not valid YAML"):
                parse_yaml(SOURCE, text)
            continue
        got = parse_yaml(SOURCE, text)
        assert _same(got, expected), (text, got, expected)


def test_waypoint_lists_read_as_safe_load_reads_them() -> None:
    rows = "".join(f"- {{north_m: {k * 1.5}, east_m: -{k}, alt_m: {10 + k % 7}.25, "
                   f"hold_s: {k % 3}, yaw_deg: .5, name: wp{k}}}\n" for k in range(500))
    text = f"home: {{lat_deg: 47.3, lon_deg: 8.5, alt_m: 488}}\nwaypoints:\n{rows}"
    assert _same(parse_yaml(SOURCE, text), yaml.safe_load(text))
    assert parse_yaml(SOURCE, "") is None
    assert parse_yaml(SOURCE, "d: 2024-01-01\n") == {"d": datetime.date(2024, 1, 1)}


@pytest.mark.parametrize("text, fragment", [
    ("a: &x 1\nb: 2\n", "anchor '&x'"),
    ("a: &x [1]\nb: *x\n", "anchor '&x'"),
    ("- *x\n", "alias"),
    ("a: 1\nb: 2\na: 3\n", "duplicate key 'a' (first at line 1)"),
    ("{1.5: a, 1.5: b}\n", "duplicate key '1.5'"),
    ("a: 1\n---\nb: 2\n", "more than one YAML document"),
    ("a: !!python/object:os.system x\n", "YAML tag"),
    ("? [1]\n: 2\n", "a key must be a plain value"),
    (f"a: {'9' * 1001}\n", "a number of 1 001 characters"),
    (f"a: {'1' * 500}.{'5' * 600}\n", "a number of 1 101 characters"),
    ("a: [1, 2\n", "not valid YAML"),
])
def test_hostile_documents_are_refused_in_one_line(text: str, fragment: str) -> None:
    with pytest.raises(InputError) as error:
        parse_yaml(SOURCE, text)
    assert fragment in str(error.value) and "\n" not in str(error.value)
