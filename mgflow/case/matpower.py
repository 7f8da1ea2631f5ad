"""MATPOWER case format version 2 (.m files): baseMVA, bus, gen and branch.

Other fields (gencost, bus names, areas) do not enter a power flow and are not read.
Out-of-service branches and generators and isolated (type 4) buses are left out, and the
case's ``notes`` say how many.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mgflow.case.model import Case
from mgflow.errors import CaseError

# Columns, 0-based, of MATPOWER's bus, gen and branch matrices.
BUS_I, BUS_TYPE, PD, QD, GS, BS, VM, VA, BASE_KV, VMAX, VMIN = 0, 1, 2, 3, 4, 5, 7, 8, 9, 11, 12
GEN_BUS, PG, QG, QMAX, QMIN, VG, GEN_STATUS = 0, 1, 2, 3, 4, 5, 7
F_BUS, T_BUS, BR_R, BR_X, BR_B, RATE_A, TAP, SHIFT, BR_STATUS = 0, 1, 2, 3, 4, 5, 8, 9, 10
PQ, PV, REF, NONE = 1, 2, 3, 4
_MIN_COLUMNS = {"bus": 13, "gen": 8, "branch": 11}


def read_matpower(path: Path) -> Case:
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise CaseError(f"cannot read the MATPOWER file: {exc.strerror or exc}", source) from None
    text = "\n".join(line.split("%", 1)[0] for line in text.splitlines())
    version = re.search(r"mpc\.version\s*=\s*'(\d+)'", text)
    if version is None or version.group(1) != "2":
        raise CaseError("only MATPOWER case format version 2 is read (mpc.version = '2')", source, key="version")
    base = re.search(r"mpc\.baseMVA\s*=\s*([-+0-9.eE]+)\s*;", text)
    if base is None:
        raise CaseError("no mpc.baseMVA", source, key="baseMVA")
    matrices = {name: _matrix(text, name, source) for name in ("bus", "gen", "branch")}
    name = re.search(r"function\s+\w+\s*=\s*(\w+)", text)
    return case_from_matpower(
        float(base.group(1)),
        matrices["bus"],
        matrices["gen"],
        matrices["branch"],
        source=source,
        name=name.group(1) if name else path.stem,
    )


def _matrix(text: str, name: str, source: str) -> NDArray[np.float64]:
    found = re.search(rf"mpc\.{name}\s*=\s*\[(.*?)\]\s*;", text, flags=re.S)
    if found is None:
        raise CaseError(f"no mpc.{name} matrix", source, name)
    rows = [row.replace(",", " ").split() for row in re.split(r"[;\n]", found.group(1))]
    rows = [row for row in rows if row]
    if not rows:
        raise CaseError(f"mpc.{name} is empty", source, name)
    width = len(rows[0])
    for number, row in enumerate(rows, start=1):
        if len(row) != width:
            raise CaseError(f"row {number} has {len(row)} columns, the first row {width}", source, name, str(number))
    if width < _MIN_COLUMNS[name]:
        raise CaseError(f"{width} columns, at least {_MIN_COLUMNS[name]} expected", source, name)
    try:
        return np.array(rows, dtype=float)
    except ValueError as exc:
        raise CaseError(f"not a number: {exc}", source, name) from None


def case_from_matpower(
    base_mva: float,
    bus: NDArray[np.float64],
    gen: NDArray[np.float64],
    branch: NDArray[np.float64],
    *,
    source: str = "<matpower>",
    name: str = "matpower",
) -> Case:
    """A Case from MATPOWER's arrays (also what pandapower's converters give)."""
    notes: list[str] = []
    isolated = {int(b) for b in bus[bus[:, BUS_TYPE] == NONE, BUS_I]}
    if isolated:
        notes.append(f"{len(isolated)} isolated (type 4) buses left out")
    kept = bus[bus[:, BUS_TYPE] != NONE]
    base_kv = next((float(kv) for kv in kept[:, BASE_KV] if kv > 0), 1.0)
    buses: list[dict[str, Any]] = []
    loads: list[dict[str, Any]] = []
    bus_type = {}
    bus_va = {}
    for row in kept:
        bid = str(int(row[BUS_I]))
        bus_type[int(row[BUS_I])] = int(row[BUS_TYPE])
        bus_va[int(row[BUS_I])] = float(row[VA])
        entry: dict[str, Any] = {"id": bid, "vmax_pu": float(row[VMAX]), "vmin_pu": float(row[VMIN])}
        if row[BASE_KV] > 0 and row[BASE_KV] != base_kv:
            entry["v_base_kv"] = float(row[BASE_KV])
        if row[GS] != 0:
            entry["gs_kw"] = float(row[GS]) * 1e3
        if row[BS] != 0:
            entry["bs_kvar"] = float(row[BS]) * 1e3
        if not (entry["vmin_pu"] > 0 and entry["vmax_pu"] > 0):
            del entry["vmin_pu"], entry["vmax_pu"]
        buses.append(entry)
        if row[PD] != 0 or row[QD] != 0:
            loads.append({"id": f"LD{bid}", "bus": bid, "p_kw": float(row[PD]) * 1e3, "q_kvar": float(row[QD]) * 1e3})

    sources: list[dict[str, Any]] = []
    off = int(np.sum(gen[:, GEN_STATUS] <= 0)) if len(gen) else 0
    if off:
        notes.append(f"{off} out-of-service generators left out")
    first_vg: dict[int, float] = {}
    for k, row in enumerate(gen, start=1):
        at = int(row[GEN_BUS])
        if row[GEN_STATUS] <= 0 or at in isolated:
            continue
        kind = {REF: "slack", PV: "pv"}.get(bus_type.get(at, PQ), "pq")
        src: dict[str, Any] = {"id": f"G{k}", "bus": str(at), "kind": kind}
        if kind in ("slack", "pv"):
            # MATPOWER holds a bus at the set-point of its first generator.
            src["v_pu"] = first_vg.setdefault(at, float(row[VG]))
        if kind == "slack":
            src["angle_deg"] = bus_va[at]
        else:
            src["p_kw"] = float(row[PG]) * 1e3
        if kind == "pv":
            src["q_min_kvar"] = float(row[QMIN]) * 1e3
            src["q_max_kvar"] = max(float(row[QMAX]), float(row[QMIN])) * 1e3
        if kind == "pq":
            src["q_kvar"] = float(row[QG]) * 1e3
        sources.append(src)

    lines: list[dict[str, Any]] = []
    off = 0
    for k, row in enumerate(branch, start=1):
        if row[BR_STATUS] <= 0 or int(row[F_BUS]) in isolated or int(row[T_BUS]) in isolated:
            off += 1
            continue
        line: dict[str, Any] = {
            "id": f"BR{k}",
            "from": str(int(row[F_BUS])),
            "to": str(int(row[T_BUS])),
            "r_pu": float(row[BR_R]),
            "x_pu": float(row[BR_X]),
        }
        if row[BR_B] != 0:
            line["b_pu"] = float(row[BR_B])
        if row[RATE_A] > 0:
            line["s_max_kva"] = float(row[RATE_A]) * 1e3
        if row[TAP] not in (0.0, 1.0):
            line["tap_ratio"] = float(row[TAP])
        if row[SHIFT] != 0:
            line["shift_deg"] = float(row[SHIFT])
        lines.append(line)
    if off:
        notes.append(f"{off} out-of-service branches left out")

    data = {
        "mgflow": 1,
        "name": name,
        "base": {"s_kva": base_mva * 1e3, "v_kv": base_kv, "f_hz": 50.0},
        "buses": buses,
        "lines": lines,
        "loads": loads,
        "sources": sources,
    }
    case = Case.from_dict(data, source)
    return Case(case.data, case.source, tuple(notes))
