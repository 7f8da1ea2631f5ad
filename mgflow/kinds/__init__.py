"""The registry of element kinds: each kind written once, with a face per study.

A kind is one module holding a module-level ``KIND``: its ``name`` (the value that selects it
in the case, e.g. ``loads[].model``), its ``keys`` (the schema entries it reads: the schema
takes them from here rather than restating them), its steady-state law (plain arithmetic, so
one function serves numpy in Newton, the operating point and the scan, and CasADi in the EOPF
and the time domain), one written derivative of that law (Newton's Jacobian share, checked
against central differences of the law in tests/test_kinds.py) and its cross-key validation.
The faces that follow from the law are methods of the family's class (``base.LoadKind``:
the time-domain stamp's target admittance, the equilibrium's, the scan's). Unit and source
kinds hold their time-domain stamps and their equilibria as faces (``unit_base.UnitKind``,
``source_base.SourceKind``) and say which studies take them (``studies``: a study refuses a
kind it does not take, ``refuse_kinds``). The formulations loop over a table's kinds
(``groups``, ``unit_kinds``, ``source_kinds``) instead of naming them.

Adding a kind: one module with its ``KIND``, and its line in the family's registry below
(tests/test_kind_faces.py then asks for a small case holding it, on which its time-domain
model must be at rest at its equilibrium).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any, Protocol

import numpy as np

from mgflow import elements
from mgflow.case.keys import Key
from mgflow.errors import CaseError
from mgflow.kinds import current_load, droop, hierarchical, line_models, power_load, pq, pv, slack
from mgflow.kinds.base import LoadKind
from mgflow.kinds.source_base import SourceKind
from mgflow.kinds.unit_base import UnitKind

# The impedance load's model: a linear element in the admittance matrix, not a law of |V| (its
# kind belongs with the admittance assembler's elements).
IMPEDANCE_LOAD = "impedance"


class Kind(Protocol):
    """What every registered kind has."""

    @property
    def name(self) -> str: ...

    @property
    def keys(self) -> tuple[Key, ...]: ...


class KindTable(Protocol):
    """A compiled table of elements of several kinds: rows of one kind are contiguous."""

    @property
    def groups(self) -> tuple[tuple[str, int, int], ...]: ...  # (kind name, first row, past the last)


# Grid-forming units by control, in the order of their codes (network.Units.control).
UNIT_KINDS: dict[str, UnitKind] = {kind.name: kind for kind in (droop.KIND, hierarchical.KIND)}
UNIT_CODES: dict[int, UnitKind] = {kind.code: kind for kind in UNIT_KINDS.values()}

# Lines by model (``lines[].model``): each row its π at w, its d/dw and the studies that take it.
LINE_MODELS: dict[str, line_models.LineModel] = {model.name: model for model in line_models.MODELS.values()}


def line_model_text() -> str:
    """Which studies take which line models, for the schema's text."""
    every = line_models.ALL_STUDIES
    partial = [model for model in LINE_MODELS.values() if model.studies != every]
    return "; ".join(
        f"{model.name}: {', '.join(sorted(model.studies))}; not {', '.join(sorted(every - model.studies))}"
        for model in partial
    )


# Sources that are not grid-forming units.
SOURCE_KINDS: dict[str, SourceKind] = {kind.name: kind for kind in (slack.KIND, pv.KIND, pq.KIND)}


class SourceTable(Protocol):
    @property
    def kind(self) -> tuple[str, ...]: ...

    @property
    def p_pu(self) -> Any: ...

    @property
    def q_pu(self) -> Any: ...


def voltage_holders() -> list[str]:
    """The names of the source kinds that hold their node's |V|, for messages."""
    return [kind.name for kind in SOURCE_KINDS.values() if kind.fixes_v]


def source_kinds(kind_names: Iterable[str]) -> list[SourceKind]:
    """The kind of every row of a Sources table (its ``kind`` column), in row order."""
    return [SOURCE_KINDS[name] for name in kind_names]


def unit_kinds(codes: Iterable[int]) -> list[UnitKind]:
    """The kind of every row of a Units table (its ``control`` column), in row order."""
    return [UNIT_CODES[int(code)] for code in codes]


_Kind = UnitKind | SourceKind


def refuse_kinds(net: Any, study: str) -> None:
    """A study refuses the units and sources whose kind it does not take (the kind's
    ``studies``) instead of approximating them: a CaseError naming the first such row, the
    others of its kind and the kinds the study takes."""
    families: tuple[tuple[str, str, tuple[str, ...], Sequence[_Kind], Mapping[str, _Kind]], ...] = (
        ("dgs", "control", net.units.ids, unit_kinds(net.units.control), UNIT_KINDS),
        ("sources", "kind", net.sources.ids, source_kinds(net.sources.kind), SOURCE_KINDS),
    )
    for table, key, ids, row_kinds, registry in families:
        refused = [(row_id, kind) for row_id, kind in zip(ids, row_kinds, strict=True) if study not in kind.studies]
        if not refused:
            continue
        first_id, kind = refused[0]
        rows = [row_id for row_id, other in refused if other is kind]
        takers = [name for name, other in registry.items() if study in other.studies]
        raise CaseError(
            f"{study} does not take {key}: {kind.name} ({', '.join(rows)}); it takes {key}: "
            f"{' or '.join(takers) or 'none'}",
            net.case.source,
            table,
            first_id,
            key,
        )


def source_injections(table: SourceTable) -> tuple[Any, Any]:
    """(P, Q) in p.u. that every source of a Sources table injects whatever the network does,
    by its kind (0 where it holds |V| or the angle instead)."""
    p, q = np.zeros(len(table.kind)), np.zeros(len(table.kind))
    for name, kind in SOURCE_KINDS.items():
        rows = np.array([k == name for k in table.kind], dtype=bool)
        p[rows], q[rows] = kind.injection(table.p_pu[rows], table.q_pu[rows])
    return p, q


# Loads drawing power by a law of |V| and nu, in the order their rows are compiled.
LOAD_KINDS: dict[str, LoadKind] = {kind.name: kind for kind in (power_load.KIND, current_load.KIND)}
DEFAULT_LOAD = power_load.NAME  # a load with p_kw/q_kvar and no model


def load_model(load: Mapping[str, Any]) -> str:
    """A load row's model: as given, else power where p_kw/q_kvar is given, else impedance."""
    model = load.get("model")
    if model is not None:
        return str(model)
    return DEFAULT_LOAD if load.get("p_kw") is not None or load.get("q_kvar") is not None else IMPEDANCE_LOAD


def merged_keys(kinds: Iterable[Kind]) -> tuple[Key, ...]:
    """Every key the kinds read, once, in their order; kinds sharing a key share its meaning."""
    keys: dict[str, Key] = {}
    for kind in kinds:
        for key in kind.keys:
            if keys.setdefault(key.name, key) != key:
                raise ValueError(f"kind {kind.name} restates key {key.name} differently")
    return tuple(keys.values())


def groups(table: KindTable, registry: Mapping[str, LoadKind]) -> list[tuple[LoadKind, slice]]:
    """(kind, rows) of every kind present in the table."""
    return [(registry[name], slice(start, stop)) for name, start, stop in table.groups]


class LoadLaws:
    """The laws of a PowerLoads table's kinds, bound once to its parameter columns (a
    formulation that evaluates them every iteration builds this once). ``column`` wraps the
    columns and ``join`` stacks the kinds' parts (``ca.DM`` and ``ca.vertcat`` for CasADi)."""

    def __init__(
        self,
        table: KindTable,
        column: Callable[[Any], Any] = np.asarray,
        join: Callable[[list[Any]], Any] = np.concatenate,
    ) -> None:
        # A table without loads takes the default kind's law on its empty columns.
        present = groups(table, LOAD_KINDS) or [(LOAD_KINDS[DEFAULT_LOAD], slice(0, 0))]
        self._parts = [
            (kind, rows, tuple(column(getattr(table, name)[rows]) for name in kind.parameters))
            for kind, rows in present
        ]
        self._join = join

    def _faces(
        self, face: Callable[[LoadKind], Callable[..., tuple[Any, ...]]], v_pu: Any, nu: Any, p_pu: Any, q_pu: Any
    ) -> tuple[Any, ...]:
        if len(self._parts) == 1:
            # One kind holds every row: no slicing, no joining.
            kind, _, parameters = self._parts[0]
            return face(kind)(v_pu, nu, p_pu, q_pu, *parameters)
        parts = [face(kind)(v_pu[rows], nu, p_pu[rows], q_pu[rows], *par) for kind, rows, par in self._parts]
        return tuple(self._join(list(values)) for values in zip(*parts, strict=True))

    def powers(self, v_pu: Any, nu: Any, p_pu: Any, q_pu: Any) -> tuple[Any, Any]:
        """(P, Q) drawn by every load, each by its kind's law."""
        p, q = self._faces(lambda kind: kind.law, v_pu, nu, p_pu, q_pu)
        return p, q

    def derivatives(self, v_pu: Any, nu: Any, p_pu: Any, q_pu: Any) -> tuple[Any, Any, Any, Any]:
        """(dP/d|V|, dQ/d|V|, dP/dnu, dQ/dnu) of every load, by its kind's written derivative."""
        dp_dv, dq_dv, dp_dnu, dq_dnu = self._faces(lambda kind: kind.derivative, v_pu, nu, p_pu, q_pu)
        return dp_dv, dq_dv, dp_dnu, dq_dnu


def load_powers(
    table: KindTable,
    v_pu: Any,
    nu: Any,
    p_pu: Any,
    q_pu: Any,
    column: Callable[[Any], Any] = np.asarray,
    join: Callable[[list[Any]], Any] = np.concatenate,
) -> tuple[Any, Any]:
    """(P, Q) drawn by every load of a PowerLoads table (``LoadLaws.powers``, once)."""
    return LoadLaws(table, column, join).powers(v_pu, nu, p_pu, q_pu)


def load_admittances(table: KindTable, v_pu: Any, v_pu2: Any, nu: Any, p_pu: Any, q_pu: Any) -> tuple[Any, Any]:
    """(G, B) drawing every load's power at |V| = v_pu (|V|^2 = v_pu2): the loads of the
    equilibrium and of the scan (``base.LoadKind.admittance``), numpy."""
    return elements.power_admittance(v_pu2, *load_powers(table, v_pu, nu, p_pu, q_pu))


def load_kind_at(table: KindTable, row: int) -> LoadKind:
    """The kind of one row (the time-domain stamp works element by element)."""
    for kind, rows in groups(table, LOAD_KINDS):
        if rows.start <= row < rows.stop:
            return kind
    raise IndexError(row)
