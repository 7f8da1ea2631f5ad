"""YAML input read strictly: every plain scalar stays the text it was written as (the
schema decides what is a number, so ``id: 010`` stays "010" and ``p_kw: 1:30`` is not 90
as YAML 1.1 would have it), a key given twice is an error, and the file must be UTF-8."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from mgflow.case.text import read_text
from mgflow.errors import CaseError


class _DuplicateKeyError(yaml.YAMLError):
    def __init__(self, key: str, line: int, first: int) -> None:
        super().__init__(f"key {key!r} given twice (line {line}, first at line {first})")
        self.line = line


class _Strict:
    """Only null resolved implicitly: no YAML 1.1 booleans, octal, sexagesimal or
    underscore numbers, no timestamps; a key given twice refused with both lines; a value
    whose explicit tag cannot take it (``!!float x``, ``!!map [1]``) refused at its line."""

    def construct_object(self, node: yaml.Node, deep: bool = False) -> Any:
        try:
            return super().construct_object(node, deep=deep)  # type: ignore[misc]
        except (yaml.YAMLError, RecursionError):
            raise
        except Exception as exc:
            # PyYAML's constructors for the standard tags raise what Python raises on a value
            # the tag cannot read (ValueError, IndexError, KeyError, AttributeError, ...):
            # said as the reader's own error, at the node
            message = f"a value tagged {node.tag.rsplit(':', 1)[-1]} cannot be read as one ({exc})"
            raise yaml.constructor.ConstructorError(None, None, message, node.start_mark) from None

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        if not isinstance(node, yaml.MappingNode):  # a !!map or !!set tag on another node
            raise yaml.constructor.ConstructorError(
                None, None, f"expected a mapping, found a {node.id}", node.start_mark
            )
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)  # type: ignore[attr-defined]
            line = key_node.start_mark.line + 1
            if isinstance(key, str) and key in seen:
                raise _DuplicateKeyError(key, line, seen[key])
            if isinstance(key, str):
                seen[key] = line
        mapping: dict[Any, Any] = super().construct_mapping(node, deep=deep)  # type: ignore[misc]
        return mapping


class _StrictLoader(_Strict, yaml.SafeLoader):
    """The pure-Python reader: what every error message comes from."""


# libyaml's scanner and parser under the same constructor and resolvers, where PyYAML was
# built with it: a tenth of the pure reader's time (mgflow convert's 8500-node case, the
# fuzz tests' 1600 parses). A text it refuses is read again by the pure reader, so that a
# message is always the pure reader's own.
_FastLoader: type[yaml.CSafeLoader] | None = None
if getattr(yaml, "__with_libyaml__", False):

    class _CStrictLoader(_Strict, yaml.CSafeLoader):  # type: ignore[misc]
        """The libyaml reader with the strict rules."""

    _FastLoader = _CStrictLoader

_NULL_ONLY = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag == "tag:yaml.org,2002:null"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_StrictLoader.yaml_implicit_resolvers = _NULL_ONLY
if _FastLoader is not None:
    _FastLoader.yaml_implicit_resolvers = _NULL_ONLY


def _read(loader_class: type[yaml.SafeLoader] | type[yaml.CSafeLoader], text: str) -> Any:
    loader = loader_class(text)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()  # type: ignore[no-untyped-call]


# Characters whose reading the two readers differ on (found by tests/test_read_fast.py's
# mutations): libyaml takes a tab inside a flow mapping, a '?' inside a plain scalar in a
# flow collection, a bare '!' tag that the pure reader refuses. A text holding one is read
# by the pure reader alone (a case file seldom holds one: a comment may).
_PURE_READER_DECIDES = re.compile(r"[\t?!]")


def _read_fast(text: str) -> tuple[bool, Any]:
    """(True, data) by libyaml, or (False, None) where it is absent, the text holds a
    character the pure reader refuses (it says so, with its line) or one the two readers
    differ on, or libyaml refuses it."""
    if _FastLoader is None or _PURE_READER_DECIDES.search(text) or yaml.reader.Reader.NON_PRINTABLE.search(text):
        return False, None
    try:
        return True, _read(_FastLoader, text)
    except Exception:  # whatever it is, the pure reader reads the text again and says
        return False, None


def parse_yaml(text: str, source: str) -> Any:
    """The data of a YAML document, or a CaseError with the line where it went wrong."""
    read, data = _read_fast(text)
    if read:
        return data
    try:
        return _read(_StrictLoader, text)
    except _DuplicateKeyError as exc:
        raise CaseError(str(exc), source) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise CaseError(f"not valid YAML{where}: {getattr(exc, 'problem', None) or exc}", source) from None
    except RecursionError:
        raise CaseError("YAML nested too deeply to read", source) from None


def load_yaml(path: Path, what: str, source: str) -> Any:
    return parse_yaml(read_text(path, what, source), source)
