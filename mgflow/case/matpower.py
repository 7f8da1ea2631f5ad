"""MATPOWER case format version 2 (.m files): baseMVA, bus, gen and branch.

The file is evaluated as MATPOWER would run it (``mgflow.case.matlab``), so statements
after the matrices (ohm -> p.u., kW -> MW, power factors) take effect. Other fields
(gencost, bus names, areas) do not enter a power flow and are not read. The conversion
follows MATPOWER's ``bustypes`` and ``runpf``: a pv or reference bus with no generator in
service is a pq bus; an island without a reference bus takes its first pv bus; a bus
with several generators is held at the last one's VG; the start is the file's VM, VA
with VG at the voltage-controlled buses. Inf limits mean no limit. Out-of-service
branches and generators, isolated (type 4) buses and islands with no generator are left
out, and the case's ``notes`` say how many.

A MATPOWER file carries no system frequency: its x and b are p.u. at whatever the system
runs at. The case is read at 50 Hz unless told otherwise (``mgflow ... --f-hz 60``,
``Case.with_base(f_hz=60)``, ``case_from_matpower(..., f_hz=60)``); every frequency in Hz
of ``scan``, ``pss`` and ``simulate`` follows it (case118, a 60 Hz system, read at 50 Hz
has its resonances 1/6 low).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mgflow import kinds
from mgflow.case.matlab import evaluate
from mgflow.case.model import Case
from mgflow.case.text import read_text
from mgflow.errors import CaseError

FloatMatrix = NDArray[np.float64]

# Columns, 0-based, of MATPOWER's bus, gen and branch matrices.
BUS_I, BUS_TYPE, PD, QD, GS, BS, VM, VA, BASE_KV, VMAX, VMIN = 0, 1, 2, 3, 4, 5, 7, 8, 9, 11, 12
GEN_BUS, PG, QG, QMAX, QMIN, VG, GEN_STATUS = 0, 1, 2, 3, 4, 5, 7
F_BUS, T_BUS, BR_R, BR_X, BR_B, RATE_A, TAP, SHIFT, BR_STATUS = 0, 1, 2, 3, 4, 5, 8, 9, 10
PQ, PV, REF, NONE = 1, 2, 3, 4
# The source kind (mgflow.kinds.SOURCE_KINDS) a generator on a bus of each type becomes.
_SOURCE_KIND_OF_BUS_TYPE = {REF: "slack", PV: "pv", PQ: "pq"}
_MIN_COLUMNS = {"bus": 13, "gen": 8, "branch": 11}


def read_matpower(path: Path) -> Case:
    """A Case from a MATPOWER .m file, evaluated statement by statement."""
    source = str(path)
    evaluated = evaluate(read_text(path, "the MATPOWER file", source), source)
    mpc = evaluated.fields
    version = mpc.get("version")
    if version != "2":
        raise CaseError("only MATPOWER case format version 2 is read (mpc.version = '2')", source, key="version")
    if "baseMVA" not in mpc:
        raise CaseError("no mpc.baseMVA", source, key="baseMVA")
    base = mpc["baseMVA"]
    if not isinstance(base, np.ndarray) or base.size != 1 or not math.isfinite(float(base.flat[0])):
        raise CaseError(f"mpc.baseMVA must be one finite number, got {_describe(base)}", source, key="baseMVA")
    if float(base.flat[0]) <= 0:
        raise CaseError(f"mpc.baseMVA must be > 0, got {float(base.flat[0]):g}", source, key="baseMVA")
    matrices = {name: _table(mpc, name, source) for name in ("bus", "gen", "branch")}
    return case_from_matpower(
        float(base.flat[0]),
        matrices["bus"],
        matrices["gen"],
        matrices["branch"],
        source=source,
        name=evaluated.function_name or path.stem,
    )


def _describe(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return f"a {value.shape[0]}x{value.shape[1]} matrix" if value.size != 1 else f"{float(value.flat[0]):g}"
    return type(value).__name__


def _table(mpc: dict[str, Any], name: str, source: str) -> FloatMatrix:
    value = mpc.get(name)
    if value is None:
        raise CaseError(f"no mpc.{name} matrix", source, name)
    if not isinstance(value, np.ndarray):
        raise CaseError(f"mpc.{name} must be a matrix, got {_describe(value)}", source, name)
    if name != "gen" and value.size == 0:
        raise CaseError(f"mpc.{name} is empty", source, name)
    if value.size and value.shape[1] < _MIN_COLUMNS[name]:
        raise CaseError(f"{value.shape[1]} columns, at least {_MIN_COLUMNS[name]} expected", source, name)
    if value.size == 0:
        return np.zeros((0, _MIN_COLUMNS[name]))
    return value.astype(float)


def _bus_numbers(column: FloatMatrix, source: str, table: str, key: str) -> list[int]:
    """Bus numbers as MATPOWER needs them: positive whole numbers (checked as one array;
    row by row only to name the first that is not)."""
    with np.errstate(invalid="ignore"):
        whole = np.isfinite(column) & (column == np.round(column)) & (column >= 1)
    if whole.all():
        return [int(value) for value in column.tolist()]
    numbers: list[int] = []
    for row, value in enumerate(column.tolist(), start=1):
        if not math.isfinite(value) or value != round(value) or value < 1:
            raise CaseError(
                f"a bus number must be a positive whole number, got {value:g}", source, table, str(row), key
            )
        numbers.append(int(value))
    return numbers


def _limit(value: float) -> float | None:
    """MATPOWER writes +-Inf for 'no limit'."""
    return None if math.isinf(value) else value


def case_from_matpower(
    base_mva: float,
    bus: FloatMatrix,
    gen: FloatMatrix,
    branch: FloatMatrix,
    *,
    source: str = "<matpower>",
    name: str = "matpower",
    f_hz: float = 50.0,
) -> Case:
    """A Case from MATPOWER's arrays (also what pandapower's converters give), at the
    nominal frequency ``f_hz``."""
    notes: list[str] = []
    numbers, seen, gen_bus, f_bus, t_bus = _bus_references(bus, gen, branch, source)
    _check_bus_rows(bus, source)
    on_gen = gen[:, GEN_STATUS] > 0 if len(gen) else np.zeros(0, dtype=bool)
    generating = {gen_bus[k] for k in np.flatnonzero(on_gen)}
    bus_type, isolated = _bus_types(bus, numbers, generating, notes)
    branch_on = (branch[:, BR_STATUS] > 0) & np.array(
        [f not in isolated and t not in isolated for f, t in zip(f_bus, t_bus, strict=True)], dtype=bool
    )
    edges = [(f_bus[k], t_bus[k]) for k in np.flatnonzero(branch_on)]
    left_out = isolated | _dead_islands(numbers, isolated, edges, generating, bus_type, notes)

    # runpf: V0 = VM at VA, with VG at voltage-controlled buses (the last generator wins).
    vg: dict[int, float] = {}
    for k in np.flatnonzero(on_gen):
        if bus_type[gen_bus[k]] in (PV, REF):
            vg[gen_bus[k]] = float(gen[k, VG])
    # A bus with baseKV 0 has no voltage base: then the case has none, and every bus that
    # has one carries it.
    kept_kv = [float(kv) for n, kv in zip(numbers, bus[:, BASE_KV], strict=True) if n not in left_out]
    base_kv = kept_kv[0] if kept_kv and min(kept_kv) > 0 else None
    buses, loads = _buses(bus, numbers, left_out, vg, base_kv)
    sources = _sources(gen, gen_bus, on_gen, bus_type, left_out, vg, bus, seen, notes, source)
    lines = _branches(branch, f_bus, t_bus, branch_on, left_out, notes, source)
    data = {
        "mgflow": 1,
        "name": name,
        "base": {"s_kva": base_mva * 1e3, "v_kv": base_kv, "f_hz": f_hz},
        "buses": buses,
        "lines": lines,
        "loads": loads,
        "sources": sources,
    }
    case = Case.from_dict(data, source)
    return Case(case.data, case.source, tuple(notes))


def _bus_references(
    bus: FloatMatrix, gen: FloatMatrix, branch: FloatMatrix, source: str
) -> tuple[list[int], dict[int, int], list[int], list[int], list[int]]:
    """The bus numbers (each once; its row by number) and the buses of the generators and
    of the branch ends, each one of them."""
    numbers = _bus_numbers(bus[:, BUS_I], source, "bus", "BUS_I")
    seen: dict[int, int] = {}
    for row, number in enumerate(numbers, start=1):
        if number in seen:
            raise CaseError(f"bus {number} is also row {seen[number]}", source, "bus", str(row), "BUS_I")
        seen[number] = row
    gen_bus = _bus_numbers(gen[:, GEN_BUS], source, "gen", "GEN_BUS")
    f_bus = _bus_numbers(branch[:, F_BUS], source, "branch", "F_BUS")
    t_bus = _bus_numbers(branch[:, T_BUS], source, "branch", "T_BUS")
    for table, key, ends in (("gen", "GEN_BUS", gen_bus), ("branch", "F_BUS", f_bus), ("branch", "T_BUS", t_bus)):
        for row, number in enumerate(ends, start=1):
            if number not in seen:
                raise CaseError(f"bus {number} is not in mpc.bus", source, table, str(row), key)
    return numbers, seen, gen_bus, f_bus, t_bus


# the columns of mpc.bus that are read (BUS_I is checked as a bus number)
_BUS_COLUMNS = (
    (BUS_TYPE, "BUS_TYPE"),
    (PD, "PD"),
    (QD, "QD"),
    (GS, "GS"),
    (BS, "BS"),
    (VM, "VM"),
    (VA, "VA"),
    (BASE_KV, "BASE_KV"),
)


def _check_bus_rows(bus: FloatMatrix, source: str) -> None:
    """Every number a bus row is read for finite, and its type one of MATPOWER's four
    (checked as one array; row by row only to name the first row that is not)."""
    read = [column for column, _ in _BUS_COLUMNS]
    if np.isfinite(bus[:, read]).all() and np.isin(bus[:, BUS_TYPE], (PQ, PV, REF, NONE)).all():
        return
    for row, values in enumerate(bus.tolist(), start=1):
        for column, key in _BUS_COLUMNS:
            if not math.isfinite(values[column]):
                raise CaseError(f"expected a finite number, got {values[column]:g}", source, "bus", str(row), key)
        if values[BUS_TYPE] not in (PQ, PV, REF, NONE):
            raise CaseError(
                f"bus type must be 1, 2, 3 or 4, got {values[BUS_TYPE]:g}", source, "bus", str(row), "BUS_TYPE"
            )


def _bus_types(
    bus: FloatMatrix, numbers: list[int], generating: set[int], notes: list[str]
) -> tuple[dict[int, int], set[int]]:
    """Each bus's type as solved, and the isolated (type 4) buses. As MATPOWER's bustypes:
    a pv or reference bus needs a generator in service, else it is pq."""
    bus_type = {number: int(bus[row, BUS_TYPE]) for row, number in enumerate(numbers)}
    isolated = {number for number, kind in bus_type.items() if kind == NONE}
    demoted = [n for n, kind in bus_type.items() if kind in (PV, REF) and n not in generating]
    for number in demoted:
        bus_type[number] = PQ
    if demoted:
        notes.append(f"{len(demoted)} pv or reference buses without a generator in service solved as pq buses")
    return bus_type, isolated


def _dead_islands(
    numbers: list[int],
    isolated: set[int],
    edges: list[tuple[int, int]],
    generating: set[int],
    bus_type: dict[int, int],
    notes: list[str],
) -> set[int]:
    """The buses of islands without a generator in service (de-energised); an island
    without a reference bus gets its first pv bus as one (``bus_type`` is updated)."""
    dead: set[int] = set()
    for part in _islands([n for n in numbers if n not in isolated], edges):
        if not generating & set(part):
            dead |= set(part)
            continue
        if not any(bus_type[n] == REF for n in part):
            first_pv = next((n for n in part if bus_type[n] == PV), None)
            if first_pv is not None:
                bus_type[first_pv] = REF
                notes.append(
                    f"island of bus {part[0]}: no reference bus; bus {first_pv} (its first pv bus) is the reference"
                )
    if isolated:
        notes.append(f"{len(isolated)} isolated (type 4) buses left out")
    if dead:
        notes.append(f"{len(dead)} buses in islands without a generator in service left out (de-energised)")
    return dead


def _islands(numbers: list[int], edges: list[tuple[int, int]]) -> list[list[int]]:
    parent = {n: n for n in numbers}

    def find(node: int) -> int:
        while parent[node] != node:
            parent[node] = parent[parent[node]]
            node = parent[node]
        return node

    for f, t in edges:
        parent[find(f)] = find(t)
    groups: dict[int, list[int]] = {}
    for n in numbers:
        groups.setdefault(find(n), []).append(n)
    return list(groups.values())


def _buses(
    bus: FloatMatrix, numbers: list[int], left_out: set[int], vg: dict[int, float], base_kv: float | None
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    buses: list[dict[str, Any]] = []
    loads: list[dict[str, Any]] = []
    for row, number in zip(bus.tolist(), numbers, strict=True):  # Python floats: a numpy row's items cost more
        if number in left_out:
            continue
        bid = str(number)
        entry: dict[str, Any] = {
            "id": bid,
            "v_start_pu": vg.get(number, float(row[VM])),
            "angle_start_deg": float(row[VA]),
        }
        if row[VMAX] > 0 and row[VMIN] > 0 and math.isfinite(row[VMAX]) and math.isfinite(row[VMIN]):
            entry["vmin_pu"], entry["vmax_pu"] = float(row[VMIN]), float(row[VMAX])
        if row[BASE_KV] > 0 and row[BASE_KV] != base_kv:
            entry["v_base_kv"] = float(row[BASE_KV])
        if row[GS] != 0:
            entry["gs_kw"] = float(row[GS]) * 1e3
        if row[BS] != 0:
            entry["bs_kvar"] = float(row[BS]) * 1e3
        if not entry["v_start_pu"] > 0:
            del entry["v_start_pu"]
        buses.append(entry)
        if row[PD] != 0 or row[QD] != 0:
            loads.append({"id": f"LD{bid}", "bus": bid, "p_kw": float(row[PD]) * 1e3, "q_kvar": float(row[QD]) * 1e3})
    return buses, loads


# the columns of mpc.gen and mpc.branch that must be finite where a row is read
Read = tuple[tuple[int, str], ...]
_GEN_READ: Read = ((PG, "PG"), (QG, "QG"), (VG, "VG"))
_BRANCH_READ: Read = ((BR_R, "BR_R"), (BR_X, "BR_X"), (BR_B, "BR_B"), (TAP, "TAP"), (SHIFT, "SHIFT"))


def _finite_rows(matrix: FloatMatrix, read: Read) -> list[bool]:
    """Whether each row's read columns are all finite, in one array operation."""
    finite = np.all(np.isfinite(matrix[:, [column for column, _ in read]]), axis=1)
    return [bool(x) for x in np.asarray(finite).tolist()]


def _refuse_not_finite(row: list[float], read: Read, source: str, table: str, number: int) -> None:
    """The first of the row's read columns that is not finite, refused by name."""
    for column, key in read:
        if not math.isfinite(row[column]):
            raise CaseError(f"expected a finite number, got {row[column]:g}", source, table, str(number), key)


def _sources(
    gen: FloatMatrix,
    gen_bus: list[int],
    on_gen: NDArray[np.bool_],
    bus_type: dict[int, int],
    left_out: set[int],
    vg: dict[int, float],
    bus: FloatMatrix,
    row_of: dict[int, int],
    notes: list[str],
    source: str,
) -> list[dict[str, Any]]:
    off = int(np.sum(~on_gen))
    if off:
        notes.append(f"{off} out-of-service generators left out")
    sources: list[dict[str, Any]] = []
    finite = _finite_rows(gen, _GEN_READ)
    for k, row in enumerate(gen.tolist()):
        at = gen_bus[k]
        if not on_gen[k] or at in left_out:
            continue
        if not finite[k]:
            _refuse_not_finite(row, _GEN_READ, source, "gen", k + 1)
        # A generator's source kind is its bus type's; the kind says which of its columns it takes.
        kind = kinds.SOURCE_KINDS[_SOURCE_KIND_OF_BUS_TYPE.get(bus_type[at], "pq")]
        src: dict[str, Any] = {"id": f"G{k + 1}", "bus": str(at), "kind": kind.name}
        if kind.fixes_v:
            src["v_pu"] = vg[at]
        if kind.fixes_angle:
            src["angle_deg"] = float(bus[row_of[at] - 1, VA])
        else:
            src["p_kw"] = float(row[PG]) * 1e3
        if kind.q_limited:
            low, high = _limit(float(row[QMIN])), _limit(float(row[QMAX]))
            if low is not None and high is not None and high < low:
                high = low
            src["q_min_kvar"] = None if low is None else low * 1e3
            src["q_max_kvar"] = None if high is None else high * 1e3
        if "q_kvar" in kind.keys:
            src["q_kvar"] = float(row[QG]) * 1e3
        sources.append(src)
    return sources


def _branches(
    branch: FloatMatrix,
    f_bus: list[int],
    t_bus: list[int],
    branch_on: NDArray[np.bool_],
    left_out: set[int],
    notes: list[str],
    source: str,
) -> list[dict[str, Any]]:
    lines: list[dict[str, Any]] = []
    off = 0
    finite = _finite_rows(branch, _BRANCH_READ)
    for k, row in enumerate(branch.tolist()):
        if not branch_on[k] or f_bus[k] in left_out or t_bus[k] in left_out:
            off += int(not branch_on[k])
            continue
        if not finite[k]:
            _refuse_not_finite(row, _BRANCH_READ, source, "branch", k + 1)
        line: dict[str, Any] = {
            "id": f"BR{k + 1}",
            "from": str(f_bus[k]),
            "to": str(t_bus[k]),
            "r_pu": float(row[BR_R]),
            "x_pu": float(row[BR_X]),
        }
        if row[BR_B] != 0:
            line["b_pu"] = float(row[BR_B])
        if row[RATE_A] > 0 and math.isfinite(row[RATE_A]):
            line["s_max_kva"] = float(row[RATE_A]) * 1e3
        if row[TAP] not in (0.0, 1.0):
            line["tap_ratio"] = float(row[TAP])
        if row[SHIFT] != 0:
            line["shift_deg"] = float(row[SHIFT])
        lines.append(line)
    if off:
        notes.append(f"{off} out-of-service branches left out")
    return lines
