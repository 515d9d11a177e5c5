"""A strict, bounded YAML reader for mission files: `parse_yaml(source, text)`.

It builds the document from the parser's event stream (libyaml when available), one event at
a time without recursion, and refuses with one line (InputError naming the file and line):

- anchors and aliases anywhere (an alias bomb otherwise expands to gigabytes);
- duplicate keys in a mapping (YAML says they are an error; PyYAML keeps the last one);
- keys that are lists or mappings, more than one document, and explicit tags other than the
  core ones (``!!str``, ``!!int``, ``!!float``, ``!!bool``, ``!!null``, ``!!seq``, ``!!map``);
- more than `MAX_YAML_NODES` nodes, nesting deeper than `MAX_YAML_DEPTH`, a list longer than
  `MAX_MISSION_ITEMS`, a number literal longer than `MAX_NUMBER_CHARACTERS`.

The work is linear in the text's size and stops at the first refusal. Scalars get the same
types as ``yaml.safe_load`` (YAML 1.1 core schema: ``1e3`` without a dot is a string).
"""

from __future__ import annotations

import difflib

import re
from pathlib import Path
from typing import Any

import yaml
from yaml.constructor import SafeConstructor
from yaml.resolver import Resolver

from mavplan.errors import InputError
from mavplan.mission.ranges import (MAX_MISSION_ITEMS, MAX_NUMBER_CHARACTERS, MAX_YAML_DEPTH,
                                    MAX_YAML_NODES, thousands)

_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_TAG = "tag:yaml.org,2002:"
_SCALAR_TAGS = {_TAG + name for name in ("str", "int", "float", "bool", "null")}
_IMPLICIT_ONLY_TAGS = {_TAG + "timestamp"}   # a plain 2024-01-01 is a date, as in safe_load
_NUMBER_TAGS = {_TAG + "int", _TAG + "float"}
_CONSTRUCTOR = SafeConstructor()


class _Collection:
    """A list or mapping being built, with what the checks need."""

    __slots__ = ("value", "start", "key", "key_line", "key_lines")

    def __init__(self, value: list | dict, start: yaml.Event) -> None:
        self.value, self.start = value, start   # its start event (line on error)
        self.key: Any = _NO_KEY
        self.key_line: yaml.Event | None = None        # the event of the pending key
        self.key_lines: dict[Any, yaml.Event] = {}      # key -> its event (line on error)


_NO_KEY = object()


def _line(event: yaml.Event) -> int:
    mark = event.start_mark
    return mark.line + 1 if mark is not None else 0


_PLAIN_INT = re.compile(r"[-+]?(?:0|[1-9][0-9]*)\Z")
_PLAIN_FLOAT = re.compile(r"[-+]?(?:[0-9]+\.[0-9]*|\.[0-9]+)(?:[eE][-+][0-9]+)?\Z")
_IMPLICIT = Resolver.yaml_implicit_resolvers


def _resolve(event: yaml.ScalarEvent) -> str:
    """The tag of a scalar without an explicit one, as yaml.resolver.Resolver decides it
    (this reader never uses path-dependent resolvers)."""
    value = event.value
    if event.implicit[0]:   # plain; an empty value looks up "" (null), as PyYAML does
        for tag, pattern in (*_IMPLICIT.get(value[:1], ()), *_IMPLICIT.get(None, ())):
            if pattern.match(value):
                return tag
    return _TAG + "str"


def _scalar(source: Path, event: yaml.ScalarEvent) -> Any:
    tag, value = event.tag, event.value
    if tag is None or tag == "!":
        tag = _resolve(event) if tag is None else _TAG + "str"
    elif tag not in _SCALAR_TAGS:
        raise InputError(source, f"YAML tag {tag!r:.60} is not allowed (only plain values)",
                         item=f"line {_line(event)}")
    if tag == _TAG + "str":
        return value
    if tag not in _SCALAR_TAGS | _IMPLICIT_ONLY_TAGS:
        raise InputError(source, f"YAML tag {tag!r} is not allowed", item=f"line {_line(event)}")
    if tag in _NUMBER_TAGS:
        if len(value) > MAX_NUMBER_CHARACTERS:
            raise InputError(source, f"a number of {thousands(len(value))} characters (the "
                             f"limit is {thousands(MAX_NUMBER_CHARACTERS)})",
                             item=f"line {_line(event)}")
        # the usual spellings directly; 0x.., 1_000, 1:30 (base 60), .inf through PyYAML
        if tag == _TAG + "int" and _PLAIN_INT.match(value):
            return int(value)
        if tag == _TAG + "float" and _PLAIN_FLOAT.match(value):
            return float(value)
    node = yaml.ScalarNode(tag, value, event.start_mark, event.end_mark, event.style)
    try:
        return SafeConstructor.yaml_constructors[tag](_CONSTRUCTOR, node)
    except (yaml.YAMLError, ValueError, OverflowError) as error:
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise InputError(source, f"not a valid {tag.removeprefix(_TAG)}: {problem}",
                         item=f"line {_line(event)}") from None


# Plain scalars that the core schema resolves to float or int for certain (the first
# resolver that matches them is float's, or int's): read directly. YAML 1.1 reads "-.5" as
# a string, so a signed number needs a digit before its dot.
_SURE_FLOAT = re.compile(r"(?:[-+]?[0-9]+\.[0-9]*|\.[0-9]+)(?:[eE][-+][0-9]+)?\Z")
_SURE_INT = _PLAIN_INT
_PLAIN_STRINGS_CACHED = 4096   # distinct plain strings (keys) whose resolution is kept


def parse_yaml(source: str | Path, text: str) -> Any:
    """The YAML document in `text` as plain Python values (dict, list, str, int, float, bool,
    None, date), or InputError (see the module docstring). An empty document is None."""
    path = Path(source)
    loader = _LOADER(text)
    try:
        return _document(path, loader)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else "file"
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        if "nesting depth" in problem:   # libyaml's own limit, met while scanning ahead
            raise InputError(path, "YAML nested too deeply", item=where) from None
        raise InputError(path, f"not valid YAML: {problem}", item=where) from None
    finally:
        loader.dispose()


def _fail(source: Path, event: yaml.Event, problem: str) -> InputError:
    return InputError(source, problem, item=f"line {_line(event)}")


def _document(source: Path, loader: Any) -> Any:
    """The document built from the parser's events: a stack of open lists and mappings, in
    one loop (it runs for every value of a file of up to 100 000 waypoints)."""
    scalar_event, sequence_start, mapping_start = (yaml.ScalarEvent, yaml.SequenceStartEvent,
                                                   yaml.MappingStartEvent)
    collection_end = (yaml.SequenceEndEvent, yaml.MappingEndEvent)
    sure_float, sure_int = _SURE_FLOAT.match, _SURE_INT.match
    strings: dict[str, Any] = {}       # plain scalar -> its value, for repeated keys
    stack: list[_Collection] = []
    root: Any = None
    documents = nodes = 0
    get_event = loader.get_event
    while True:
        event = get_event()
        kind = type(event)
        if kind is scalar_event or kind is sequence_start or kind is mapping_start:
            if event.anchor is not None:
                raise _fail(source, event, f"YAML anchor '&{event.anchor:.40}' is not allowed")
            nodes += 1
            if nodes > MAX_YAML_NODES:
                raise _fail(source, event, f"more than {thousands(MAX_YAML_NODES)} YAML "
                            "values")
            container = kind is not scalar_event
            if not container:
                text = event.value
                if event.tag is None and event.implicit[0]:   # plain, no tag
                    if text in strings:
                        value = strings[text]
                    elif len(text) > MAX_NUMBER_CHARACTERS:
                        value = _scalar(source, event)
                    elif sure_float(text):
                        value = float(text)
                    elif sure_int(text):
                        value = int(text)
                    else:
                        value = _scalar(source, event)
                        if type(value) is str and len(strings) < _PLAIN_STRINGS_CACHED:
                            strings[text] = value
                else:
                    value = _scalar(source, event)
            else:
                expected = _TAG + ("seq" if kind is sequence_start else "map")
                if event.tag not in (None, "!", expected):
                    raise _fail(source, event, f"YAML tag {event.tag!r:.60} is not allowed")
                if len(stack) >= MAX_YAML_DEPTH:
                    raise _fail(source, event, f"YAML nested too deeply (more than "
                                f"{MAX_YAML_DEPTH} levels)")
                opened = _Collection([] if kind is sequence_start else {}, event)
                value = opened.value
            if not stack:
                root = value
            else:
                parent = stack[-1]
                into = parent.value
                if type(into) is list:
                    if len(into) >= MAX_MISSION_ITEMS:
                        raise InputError(source, f"a list of more than "
                                         f"{thousands(MAX_MISSION_ITEMS)} entries (the limit "
                                         "for waypoints and items)", item=f"line {_line(parent.start)}")
                    into.append(value)
                elif parent.key is _NO_KEY:
                    if container:
                        raise _fail(source, event, "a key must be a plain value, not a list "
                                    "or mapping")
                    first = parent.key_lines.get(value)   # scalars are hashable
                    if first is not None:
                        raise _fail(source, event, f"duplicate key '{str(value):.60}' (first "
                                    f"at line {_line(first)})")
                    parent.key, parent.key_line = value, event   # its line, when needed
                else:
                    parent.key_lines[parent.key] = parent.key_line
                    into[parent.key] = value
                    parent.key = _NO_KEY
            if container:
                stack.append(opened)
        elif kind in collection_end:
            stack.pop()
        elif kind is yaml.AliasEvent:
            raise _fail(source, event, f"YAML alias '*{event.anchor:.40}' is not allowed "
                        "(write the value out)")
        elif kind is yaml.DocumentStartEvent:
            documents += 1
            if documents > 1:
                raise _fail(source, event, "more than one YAML document (a second '---')")
        elif kind is yaml.StreamEndEvent:
            return root


class DocumentReader:
    """Checks of a parsed document's mappings shared by the YAML readers (missions, fleets):
    every error an InputError naming the file and the item."""

    def __init__(self, source: Path) -> None:
        self.source = source

    def fail(self, where: str, problem: str) -> InputError:
        return InputError(self.source, problem, item=where)

    def mapping(self, value: Any, where: str, allowed: set[str],
                required: set[str] = frozenset()) -> dict[str, Any]:
        """`value` as a mapping with keys from `allowed` (an unknown key is named, with the
        closest allowed one) and every key of `required`."""
        if not isinstance(value, dict):
            raise self.fail(where, f"expected a mapping, got {type(value).__name__}")
        for key in value:
            if key not in allowed:
                shown = str(key)[:60]   # a hostile key may be megabytes long
                close = difflib.get_close_matches(shown, sorted(allowed), n=1)
                hint = f"; did you mean '{close[0]}'?" if close else ""
                raise self.fail(where, f"unknown key '{shown}' (allowed: "
                                f"{', '.join(sorted(allowed))}){hint}")
        missing = sorted(required - value.keys())
        if missing:
            raise self.fail(where, f"missing key '{missing[0]}'")
        return value
