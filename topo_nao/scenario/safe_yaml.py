"""Reading YAML that may be hostile or broken: one line per problem, never a traceback.

On top of PyYAML's safe loader:

- the file must be UTF-8 text of at most :data:`MAX_FILE_BYTES`;
- nesting deeper than :data:`MAX_DEPTH` is refused while composing (PyYAML's composer
  recurses, so a deep file would otherwise exhaust the stack);
- an alias inside its own anchor (a recursive structure) is refused, and aliases may not
  expand the document beyond :data:`MAX_NODES` nodes (the "billion laughs"); both are
  counted while composing, in time linear in the file;
- a mapping that gives one key twice is refused (PyYAML keeps the last silently);
- integers too long to convert are refused;
- numbers in YAML 1.2's float syntax with an exponent (``1e-3``, ``1E3``, ``-2.5e-4``), which
  YAML 1.1 reads as strings, are numbers (:data:`FLOAT_12`); quoted, they stay strings.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml
from yaml.composer import ComposerError
from yaml.constructor import ConstructorError
from yaml.events import AliasEvent
from yaml.nodes import MappingNode, ScalarNode

from topo_nao.errors import ScenarioError

MAX_FILE_BYTES = 1 << 20
"""Largest YAML file read [bytes] (1 MiB)."""

MAX_DEPTH = 32
"""Deepest nesting of collections allowed (scenarios need about 6)."""

MAX_NODES = 200_000
"""Most nodes a document may have once every alias is expanded."""

_MERGE_TAG = "tag:yaml.org,2002:merge"

FLOAT_12 = re.compile(r"^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)[eE][-+]?[0-9]+$")
"""YAML 1.2 (core schema) floats with an exponent: those YAML 1.1's resolver misses."""


class _LimitedLoader(yaml.SafeLoader):
    """SafeLoader with depth, alias-expansion and duplicate-key checks (module docstring)."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0
        self._open_anchors: set[str] = set()
        self._expanded: dict[int, int] = {}
        self._total = 0

    def compose_node(self, parent, index):
        if self.check_event(AliasEvent):
            event = self.peek_event()
            if event.anchor in self._open_anchors:
                raise ComposerError(None, None, f"alias *{event.anchor} is inside its own anchor "
                                    "(a recursive structure)", event.start_mark)
            node = super().compose_node(parent, index)
            self._count(self._expanded.get(id(node), 1), event.start_mark)
            return node
        event = self.peek_event()
        self._depth += 1
        if self._depth > MAX_DEPTH:
            raise ComposerError(None, None, f"nested deeper than {MAX_DEPTH} levels", event.start_mark)
        anchor = getattr(event, "anchor", None)
        if anchor is not None:
            self._open_anchors.add(anchor)
        before = self._total
        node = super().compose_node(parent, index)
        if anchor is not None:
            self._open_anchors.discard(anchor)
        self._depth -= 1
        self._count(1, event.start_mark)
        self._expanded[id(node)] = self._total - before
        if isinstance(node, MappingNode):
            _check_duplicate_keys(node)
        return node

    def _count(self, n: int, mark) -> None:
        self._total += n
        if self._total > MAX_NODES:
            raise ComposerError(None, None, f"more than {MAX_NODES} values once aliases are expanded", mark)


_LimitedLoader.add_implicit_resolver("tag:yaml.org,2002:float", FLOAT_12, list("-+0123456789."))


class _Dumper(yaml.SafeDumper):
    """SafeDumper that quotes the strings :class:`_LimitedLoader` would read as numbers."""


_Dumper.add_implicit_resolver("tag:yaml.org,2002:float", FLOAT_12, list("-+0123456789."))


def dump_yaml(data: Any, **options: Any) -> str:
    """``yaml.safe_dump`` whose text :func:`parse_yaml_text` reads back as the same data."""
    return yaml.dump(data, Dumper=_Dumper, **options)


def _check_duplicate_keys(node: MappingNode) -> None:
    seen: dict[tuple[str, str], Any] = {}
    for key_node, _ in node.value:
        if not isinstance(key_node, ScalarNode) or key_node.tag == _MERGE_TAG:
            continue
        key = (key_node.tag, key_node.value)
        if key in seen:
            raise ConstructorError(None, None, f"key {key_node.value!r} is given twice in one mapping "
                                   f"(first on line {seen[key].line + 1})", key_node.start_mark)
        seen[key] = key_node.start_mark


def load_yaml(path: Path, label: str | None = None) -> Any:
    """Safe-load one YAML file with the limits of this module; ``label`` names it in
    messages (default: the path).

    Raises:
        ScenarioError: one line ``"<file>: <where>: <problem>"`` naming the line where
            the problem is known.
    """
    path = Path(path)
    label = str(path) if label is None else label
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ScenarioError([f"{label}: cannot read: {exc.strerror or exc}"]) from None
    if len(raw) > MAX_FILE_BYTES:
        raise ScenarioError([f"{label}: larger than {MAX_FILE_BYTES} bytes; not read"])
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise ScenarioError([f"{label}: line {line}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
                             f"{exc.start}); save the file as UTF-8"]) from None
    return parse_yaml_text(text, label)


def parse_yaml_text(text: str, label: str) -> Any:
    """Safe-load YAML text (see :func:`load_yaml`); ``label`` names it in messages."""
    loader = None
    try:
        loader = _LimitedLoader(text)  # the reader checks the characters here already
        return loader.get_single_data()
    except yaml.reader.ReaderError as exc:
        line = text[:exc.position].count("\n") + 1
        raise ScenarioError([f"{label}: line {line}: invalid YAML: character #x{exc.character:04x} is not "
                             "allowed in YAML (a control character)"]) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "YAML"
        problem = getattr(exc, "problem", None) or str(exc)
        if "expected ',' or '}', but got '['" in problem:  # a field path as a key of a {...} mapping
            problem += " (a key with [k] in a {...} mapping must be quoted: {\"disturbances[0].force\": ...})"
        raise ScenarioError([f"{label}: {where}: invalid YAML: {problem}"]) from None
    except (ValueError, OverflowError) as exc:  # e.g. an integer of more than 4300 digits
        what = ("an integer has more than 4300 digits" if "integer string conversion" in str(exc)
                else (str(exc).splitlines() or [type(exc).__name__])[0][:120])
        raise ScenarioError([f"{label}: YAML: a value cannot be read: {what}"]) from None
    except RecursionError:
        raise ScenarioError([f"{label}: YAML: nested too deeply"]) from None
    finally:
        if loader is not None:
            loader.dispose()
