"""The vocabulary of the case schema: a key, its kinds of value and its sign checks.

Apart from ``mgflow.case.schema`` so that the element kinds (``mgflow.kinds``), whose schema
keys the schema takes from them, can declare keys without importing the schema.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Final


class _Required:
    def __repr__(self) -> str:
        return "required"


REQUIRED: Final = _Required()

# Kinds of value a key can hold.
NUMBER = "number"  # finite float
STRING = "string"
STRING_LIST = "string list"
PAIR = "[low, high]"  # two finite floats, low <= high
GROUP = "group"  # nested mapping of keys
ROWS = "rows"  # list of mappings, each with an id or a bus
NUMBER_LIST = "number list"  # finite floats: a list, a list of rows (flattened), or "1 | 2 3" text
PHASE_NUMBER = "number or per-phase mapping"  # a finite float, or {a: .., b: ..} / {ab: .., ..}
FLAG = "true or false"  # YAML's true or false (the strict loader keeps it as text), or a Python bool

# Sign checks on numbers.
ANY = "any"
POSITIVE = "> 0"
NONNEGATIVE = ">= 0"


@dataclass(frozen=True)
class Key:
    name: str
    kind: str
    doc: str
    unit: str = ""
    default: object = None  # None: optional and absent; REQUIRED: must be given
    sign: str = ANY
    choices: tuple[str, ...] = ()
    keys: tuple[Key, ...] = ()  # for GROUP and ROWS
    refers_to: str = ""  # "bus", "dg": the id must name such an element
    rules: tuple[str, ...] = ()  # cross-key rules, for the docs

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    def sub(self, name: str) -> Key | None:
        for key in self.keys:
            if key.name == name:
                return key
        return None

    def filled(self, given: object) -> dict[str, object]:
        """A group's values with the schema's defaults wherever a key or a sub-group is
        absent (the settings a study reads, whether the case wrote them or not)."""
        values = dict(given) if isinstance(given, Mapping) else {}
        for key in self.keys:
            if key.kind == GROUP:
                values[key.name] = key.filled(values.get(key.name))
            elif values.get(key.name) is None and key.default is not REQUIRED:
                values[key.name] = key.default
        return values

    def child(self, name: str) -> Key:
        """The sub-key the code knows is there (a KeyError names a schema that lost it)."""
        key = self.sub(name)
        if key is None:
            raise KeyError(f"{self.name}.{name} is not in the schema")
        return key
