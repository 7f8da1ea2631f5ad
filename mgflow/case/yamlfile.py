"""YAML input read strictly: every plain scalar stays the text it was written as (the
schema decides what is a number, so ``id: 010`` stays "010" and ``p_kw: 1:30`` is not 90
as YAML 1.1 would have it), a key given twice is an error, and the file must be UTF-8."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from mgflow.case.text import read_text
from mgflow.errors import CaseError


class _DuplicateKeyError(yaml.YAMLError):
    def __init__(self, key: str, line: int, first: int) -> None:
        super().__init__(f"key {key!r} given twice (line {line}, first at line {first})")
        self.line = line


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader with only null resolved implicitly: no YAML 1.1 booleans, octal,
    sexagesimal or underscore numbers, no timestamps."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)  # type: ignore[no-untyped-call]
            line = key_node.start_mark.line + 1
            if isinstance(key, str) and key in seen:
                raise _DuplicateKeyError(key, line, seen[key])
            if isinstance(key, str):
                seen[key] = line
        return super().construct_mapping(node, deep=deep)


_StrictLoader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag == "tag:yaml.org,2002:null"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}


def parse_yaml(text: str, source: str) -> Any:
    """The data of a YAML document, or a CaseError with the line where it went wrong."""
    loader = _StrictLoader(text)
    try:
        return loader.get_single_data()
    except _DuplicateKeyError as exc:
        raise CaseError(str(exc), source) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise CaseError(f"not valid YAML{where}: {getattr(exc, 'problem', None) or exc}", source) from None
    except RecursionError:
        raise CaseError("YAML nested too deeply to read", source) from None
    finally:
        loader.dispose()  # type: ignore[no-untyped-call]


def load_yaml(path: Path, what: str, source: str) -> Any:
    return parse_yaml(read_text(path, what, source), source)
