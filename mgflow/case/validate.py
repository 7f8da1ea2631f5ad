"""Rules across keys and rows that the per-key schema cannot state (see Key.rules)."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from typing import Any

import numpy as np

from mgflow import kinds
from mgflow.case.schema import ID_TABLES
from mgflow.devices import MIN_M_F
from mgflow.errors import CaseError
from mgflow.kinds.unit_base import DELTA_M

Data = Mapping[str, Any]
Rule = Callable[[Data, str], Iterator[CaseError]]


def validate(data: Data, source: str) -> None:
    """Raise the first problem found, with every other one attached to it."""
    errors = [error for rule in RULES for error in rule(data, source)]
    if errors:
        first = errors[0]
        first.also = errors[1:]
        raise first


def rows(data: Data, table: str) -> list[Mapping[str, Any]]:
    return list(data.get(table) or [])


def internal_node_id(dg_id: str) -> str:
    """The filter-capacitor node of a unit that has a feeder."""
    return f"{dg_id}.c"


def control_node(dg: Mapping[str, Any]) -> str:
    return internal_node_id(dg["id"]) if dg.get("feeder") else str(dg["bus"])


def _ids(data: Data, source: str) -> Iterator[CaseError]:
    if not rows(data, "buses"):
        yield CaseError("a case needs at least one bus", source, "buses")
    seen: dict[str, str] = {}
    for table in ID_TABLES:
        for row in rows(data, table):
            other = seen.get(row["id"])
            if other is not None:
                yield CaseError(
                    f"duplicate id; {row['id']!r} is already used in {other}", source, table, row["id"], "id"
                )
            seen[row["id"]] = table
    for dg in rows(data, "dgs"):
        node = internal_node_id(dg["id"])
        if dg.get("feeder") and node in seen:
            yield CaseError(
                f"the unit's internal node {node!r} clashes with the id of a row in {seen[node]}",
                source,
                "dgs",
                dg["id"],
                "id",
            )


def _references(data: Data, source: str) -> Iterator[CaseError]:
    buses = {row["id"] for row in rows(data, "buses")}
    for table, keys in (("lines", ("from", "to")), ("loads", ("bus",)), ("sources", ("bus",)), ("dgs", ("bus",))):
        for row in rows(data, table):
            for key in keys:
                if row[key] not in buses:
                    yield CaseError(f"unknown bus {row[key]!r}", source, table, row["id"], key)
    for line in rows(data, "lines"):
        if line["from"] == line["to"]:
            yield CaseError(
                f"a line must join two different buses; both ends are {line['from']!r}",
                source,
                "lines",
                line["id"],
                "to",
            )


def _impedance(row: Mapping[str, Any], source: str, table: str, row_id: str, prefix: str = "") -> Iterator[CaseError]:
    def error(key: str, message: str) -> CaseError:
        return CaseError(message, source, table, row_id, prefix + key)

    if row.get("r_ohm") is not None and row.get("r_pu") is not None:
        yield error("r_pu", "give r_ohm or r_pu, not both")
    given_x = [k for k in ("l_mh", "x_ohm", "x_pu") if row.get(k) is not None]
    if len(given_x) > 1:
        yield error(given_x[1], f"give one of l_mh, x_ohm, x_pu, not {' and '.join(given_x)}")
    r = row.get("r_ohm") or row.get("r_pu") or 0.0
    x = sum(row.get(k) or 0.0 for k in ("l_mh", "x_ohm", "x_pu"))
    if r == 0.0 and x == 0.0:
        yield error("r_ohm", "the series impedance is zero: give a resistance or a reactance")
    if row.get("c_uf") is not None and row.get("b_pu") is not None:
        yield error("b_pu", "give c_uf or b_pu, not both")


_LUMPED_KEYS = ("r_ohm", "r_pu", "l_mh", "x_ohm", "x_pu", "c_uf", "b_pu")
_PER_KM_KEYS = ("length_km", "r_ohm_per_km", "l_mh_per_km", "c_uf_per_km")


def _line_model(line: Mapping[str, Any], source: str) -> Iterator[CaseError]:
    """The keys each line model takes (the lumped ones are checked by ``_impedance``)."""

    def error(key: str, message: str) -> CaseError:
        return CaseError(message, source, "lines", line["id"], key)

    model = line.get("model")
    if model == "distributed":
        for key in ("length_km", "l_mh_per_km", "c_uf_per_km"):
            if line.get(key) is None:
                yield error(key, f"a distributed line needs {key}")
        lumped = [key for key in _LUMPED_KEYS if line.get(key) is not None]
        if lumped:
            yield error(lumped[0], f"a distributed line is given per km: {lumped[0]} is for a lumped line")
        return
    per_km = [key for key in _PER_KM_KEYS if line.get(key) is not None]
    if per_km:
        yield error(per_km[0], f"{per_km[0]} is for model: distributed (this line is {model or 'lumped'})")
    if model == "short":
        charged = [key for key in ("c_uf", "b_pu") if line.get(key) is not None]
        if charged:
            yield error(charged[0], "a short line has no charging: give model: pi, or leave the model out")
    yield from _impedance(line, source, "lines", line["id"])


def _lines(data: Data, source: str) -> Iterator[CaseError]:
    for line in rows(data, "lines"):
        yield from _line_model(line, source)
    for dg in rows(data, "dgs"):
        if dg.get("feeder"):
            yield from _impedance(dg["feeder"], source, "dgs", dg["id"], "feeder.")


def _loads(data: Data, source: str) -> Iterator[CaseError]:
    for load in rows(data, "loads"):
        power = [k for k in ("p_kw", "q_kvar") if load.get(k) is not None]
        impedance = [k for k in ("r_ohm", "l_mh", "x_ohm") if load.get(k) is not None]
        model = kinds.load_model(load)
        if model in kinds.LOAD_KINDS:
            yield from kinds.LOAD_KINDS[model].validate(load, source)
        if model == kinds.IMPEDANCE_LOAD and power and not impedance:
            yield CaseError(
                "model: impedance takes r_ohm/l_mh/x_ohm, not p_kw/q_kvar", source, "loads", load["id"], power[0]
            )
        elif power and impedance:
            yield CaseError(
                f"a load is a power load or an impedance load, not both ({power[0]} and {impedance[0]} given)",
                source,
                "loads",
                load["id"],
                impedance[0],
            )
        elif not power and not impedance:
            yield CaseError(
                "give p_kw/q_kvar (power load) or r_ohm/l_mh/x_ohm (impedance load)",
                source,
                "loads",
                load["id"],
                "p_kw",
            )
        elif impedance:
            if load.get("l_mh") is not None and load.get("x_ohm") is not None:
                yield CaseError("give l_mh or x_ohm, not both", source, "loads", load["id"], "x_ohm")
            if sum(load.get(k) or 0.0 for k in impedance) == 0.0:
                yield CaseError(
                    "the load impedance is zero (a short circuit)", source, "loads", load["id"], impedance[0]
                )
            if load.get("time_constant_s") is not None:
                yield CaseError(
                    "time_constant_s applies to power loads only", source, "loads", load["id"], "time_constant_s"
                )
            for key in ("alpha", "beta", "kpf", "kqf"):
                if load[key] != 0.0:
                    yield CaseError(f"{key} applies to power loads only", source, "loads", load["id"], key)


def _sources(data: Data, source: str) -> Iterator[CaseError]:
    fixed_v: dict[str, tuple[float, float | None, str]] = {}
    for src in rows(data, "sources"):
        kind = kinds.SOURCE_KINDS[src["kind"]]
        allowed, required = kind.keys, kind.required
        for key in ("v_pu", "angle_deg", "p_kw", "q_kvar", "q_min_kvar", "q_max_kvar", "p_control", "time_constant_s"):
            if src.get(key) is not None and key not in allowed:
                yield CaseError(f"{key} does not apply to a {src['kind']} source", source, "sources", src["id"], key)
            if src.get(key) is None and key in required:
                yield CaseError(f"a {src['kind']} source needs {key}", source, "sources", src["id"], key)
        q_min, q_max = src.get("q_min_kvar"), src.get("q_max_kvar")
        if q_min is not None and q_max is not None and q_min > q_max:
            yield CaseError(
                f"q_min_kvar {q_min:g} is above q_max_kvar {q_max:g}", source, "sources", src["id"], "q_min_kvar"
            )
        if kind.fixes_v:
            v = src.get("v_pu") or 1.0
            angle = (src.get("angle_deg") or 0.0) if kind.fixes_angle else None
            other = fixed_v.get(src["bus"])
            if other is not None and (
                other[0] != v or (angle is not None and other[1] is not None and other[1] != angle)
            ):
                yield CaseError(
                    f"bus {src['bus']!r} already has its voltage fixed by {other[2]} at another value",
                    source,
                    "sources",
                    src["id"],
                    "v_pu",
                )
            fixed_v[src["bus"]] = (v, angle if angle is not None else (other[1] if other else None), src["id"])


def _connected(data: Data, source: str) -> Iterator[CaseError]:
    used = {line[k] for line in rows(data, "lines") for k in ("from", "to")}
    used |= {row["bus"] for t in ("loads", "sources", "dgs") for row in rows(data, t)}
    for bus in rows(data, "buses"):
        if bus["id"] not in used:
            yield CaseError(
                "the bus is connected to nothing (no line, load, source or unit)", source, "buses", bus["id"], "id"
            )


def one_network(parts: list[list[str]], source: str, what: str) -> None:
    """Refuse a case of several islands where ``what`` takes one synchronous network."""
    if len(parts) > 1:
        raise CaseError(
            f"the network falls into {len(parts)} islands (first buses: {', '.join(p[0] for p in parts)}); "
            f"{what} takes one synchronous network: split it into one case per island "
            "(only the power flow, mgflow solve, solves each island on its own)",
            source,
            "lines",
        )


def islands(data: Data) -> list[list[str]]:
    """Bus ids of each connected part of the network, in bus order (the parts in the order
    of their first bus). Lines with an end that is not a bus join nothing here (``_references``
    refuses them). Found by scipy's connected components: a union-find in Python was a
    fifth of validating an 82k-bus case."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    order = list(dict.fromkeys(bus["id"] for bus in rows(data, "buses")))
    if not order:
        return []
    index = {bus: k for k, bus in enumerate(order)}
    ends = [
        (index[line["from"]], index[line["to"]])
        for line in rows(data, "lines")
        if line["from"] in index and line["to"] in index
    ]
    joined = np.array(ends, dtype=np.int64).reshape(-1, 2)
    graph = coo_matrix((np.ones(len(joined)), (joined[:, 0], joined[:, 1])), shape=(len(order), len(order)))
    _, labels = connected_components(graph, directed=False)
    groups: dict[int, list[str]] = {}
    for bus, label in zip(order, labels.tolist(), strict=True):
        groups.setdefault(label, []).append(bus)
    return list(groups.values())


def _islands(data: Data, source: str) -> Iterator[CaseError]:
    forming = {dg["bus"] for dg in rows(data, "dgs")}
    forming |= {src["bus"] for src in rows(data, "sources") if kinds.SOURCE_KINDS[src["kind"]].fixes_angle}
    parts = islands(data)
    for part in parts:
        if not forming & set(part):
            shown = ", ".join(part[:8]) + (" ..." if len(part) > 8 else "")
            yield CaseError(
                f"island without a grid-forming unit or slack source (buses {shown}): "
                "nothing sets its voltage and frequency",
                source,
                "buses",
                part[0],
            )


def _hierarchical(data: Data, source: str) -> Iterator[CaseError]:
    dgs = {dg["id"]: dg for dg in rows(data, "dgs")}
    hierarchical = [dg["id"] for dg in dgs.values() if kinds.UNIT_KINDS[dg["control"]].variable == DELTA_M]
    secondary = data.get("secondary")
    slacks = [src["id"] for src in rows(data, "sources") if kinds.SOURCE_KINDS[src["kind"]].fixes_angle]
    if hierarchical and slacks:
        yield CaseError(
            f"a slack source cannot be combined with hierarchical units ({', '.join(hierarchical)}): "
            "the secondary control sets the angle reference and the frequency",
            source,
            "sources",
            slacks[0],
            "kind",
        )
    if hierarchical and secondary is None:
        yield CaseError(
            f"units {', '.join(hierarchical)} have control: hierarchical but the case has no secondary section",
            source,
            "dgs",
            hierarchical[0],
            "control",
        )
    if secondary is None:
        return
    if not hierarchical:
        yield CaseError("a secondary section needs at least one unit with control: hierarchical", source, "secondary")
    buses = {row["id"] for row in rows(data, "buses")}
    frequency = secondary["frequency"]
    if frequency["bus"] not in buses:
        yield CaseError(f"unknown bus {frequency['bus']!r}", source, "secondary", "frequency", "bus")
    fixed = {src["bus"] for src in rows(data, "sources") if kinds.SOURCE_KINDS[src["kind"]].fixes_v}
    driven: dict[str, str] = {}
    restored: set[str] = set()
    for controller in secondary.get("voltage") or []:
        bus = controller["bus"]
        if bus not in buses:
            yield CaseError(f"unknown bus {bus!r}", source, "secondary.voltage", bus, "bus")
        if bus in restored:
            yield CaseError(
                "this bus is already restored by another voltage controller", source, "secondary.voltage", bus, "bus"
            )
        if bus in fixed:
            yield CaseError(
                "a pv or slack source already fixes this bus voltage", source, "secondary.voltage", bus, "bus"
            )
        restored.add(bus)
        if not controller["dgs"]:
            yield CaseError(
                "a voltage controller must drive at least one unit", source, "secondary.voltage", bus, "dgs"
            )
        for dg_id in controller["dgs"]:
            if dg_id not in dgs:
                yield CaseError(f"unknown unit {dg_id!r}", source, "secondary.voltage", bus, "dgs")
            elif dgs[dg_id]["control"] != "hierarchical":
                yield CaseError(
                    f"unit {dg_id!r} has control: droop; only hierarchical units take u_v",
                    source,
                    "secondary.voltage",
                    bus,
                    "dgs",
                )
            elif dg_id in driven:
                yield CaseError(
                    f"unit {dg_id!r} is already driven by the controller of bus {driven[dg_id]!r}",
                    source,
                    "secondary.voltage",
                    bus,
                    "dgs",
                )
            else:
                driven[dg_id] = bus


_PHYSICAL_KEYS = ("r_ohm", "l_mh", "x_ohm", "c_uf", "r_ohm_per_km", "l_mh_per_km", "c_uf_per_km")


def _voltage_base(data: Data, source: str) -> Iterator[CaseError]:
    """Ohm, mH and uF values, and the units' volts, need the voltage base of their bus."""
    if data["base"].get("v_kv") is not None:
        return
    based = {bus["id"] for bus in rows(data, "buses") if bus.get("v_base_kv") is not None}

    def error(table: str, row_id: str, key: str, bus: str) -> CaseError:
        return CaseError(
            f"{key} needs the voltage base of bus {bus!r}: give base.v_kv (or that bus's v_base_kv)",
            source,
            table,
            row_id,
            key,
        )

    for line in rows(data, "lines"):
        for key in _PHYSICAL_KEYS:
            bus = next((line[end] for end in ("from", "to") if line[end] not in based), None)
            if line.get(key) is not None and bus is not None:
                yield error("lines", line["id"], key, bus)
    for load in rows(data, "loads"):
        for key in _PHYSICAL_KEYS[:3]:
            if load.get(key) is not None and load["bus"] not in based:
                yield error("loads", load["id"], key, load["bus"])
    for dg in rows(data, "dgs"):
        if dg["bus"] not in based:
            yield error("dgs", dg["id"], "bus", dg["bus"])


Z_BASE_RANGE_OHM = (1e-12, 1e12)  # far outside any network; past it per-unit values under/overflow


def _bases(data: Data, source: str) -> Iterator[CaseError]:
    """Bases whose impedance base v^2 / s is so small or large that the per-unit values
    would underflow or overflow (a typo: kVA given in VA times a million)."""
    s_mva = float(data["base"]["s_kva"]) / 1e3
    low, high = Z_BASE_RANGE_OHM
    places = [("base", None, "v_kv", data["base"].get("v_kv"))]
    places += [("buses", bus["id"], "v_base_kv", bus.get("v_base_kv")) for bus in rows(data, "buses")]
    for table, row, key, v_kv in places:
        if v_kv is None:
            continue
        z_base = float(v_kv) * float(v_kv) / s_mva  # * not **: an overflow is inf, not an error
        if not low <= z_base <= high:
            yield CaseError(
                f"the impedance base {v_kv:g}^2 kV^2 / {s_mva:g} MVA = {z_base:.3g} ohm is outside "
                f"[{low:g}, {high:g}]: check the units of base.s_kva (kVA) and {key} (kV)",
                source,
                table,
                row,
                key,
            )


def _voltage_limits(data: Data, source: str) -> Iterator[CaseError]:
    for bus in rows(data, "buses"):
        low, high = bus.get("vmin_pu"), bus.get("vmax_pu")
        if low is not None and high is not None and low > high:
            yield CaseError(f"vmin_pu {low:g} is above vmax_pu {high:g}", source, "buses", bus["id"], "vmin_pu")


def _efficiency(data: Data, source: str) -> Iterator[CaseError]:
    """eq. 3.3 must be an efficiency over the unit's range: 0 < eta <= 1 wherever it
    delivers power, and a denominator that never vanishes (b0 = 0 divides eq. 3.4 by 0)."""
    s_kva = float(data["base"]["s_kva"])
    for dg in rows(data, "dgs"):
        curve = dg.get("efficiency")
        if not curve:
            continue
        a1, a0, b1, b0 = (float(curve[k]) for k in ("a1", "a0", "b1", "b0"))
        if b0 <= 0:
            yield CaseError(
                f"b0 must be > 0 (the denominator P_in^2 + b1 P_in + b0 at no load), got {b0:g}",
                source,
                "dgs",
                dg["id"],
                "efficiency.b0",
            )
            continue
        top = 1.5 * float(dg.get("s_max_kva") or s_kva)
        for k in range(1, 401):
            p_in = top * k / 400
            denominator = p_in * p_in + b1 * p_in + b0
            if denominator <= 0:
                yield CaseError(
                    f"the denominator of eta vanishes at P_in = {p_in:.4g} kW", source, "dgs", dg["id"], "efficiency"
                )
                break
            eta = (a1 * p_in + a0) / denominator
            if eta > 1.0:
                yield CaseError(
                    f"eta = {eta:.4f} > 1 at P_in = {p_in:.4g} kW (within 1.5 s_max): the curve would create power",
                    source,
                    "dgs",
                    dg["id"],
                    "efficiency",
                )
                break


def _carriers(data: Data, source: str) -> Iterator[CaseError]:
    """A converter's carrier ratio at least ``devices.MIN_M_F``, given as m_f or f_carrier_hz."""
    f_nom = float(data["base"]["f_hz"])
    for dg in rows(data, "dgs"):
        conv = dg.get("converter") or {}
        if conv.get("m_f") is not None:
            key, m_f = "m_f", float(conv["m_f"])
            value, smallest = f"{m_f:g}", f"{MIN_M_F}"
        elif conv.get("f_carrier_hz") is not None:
            key, m_f = "f_carrier_hz", float(conv["f_carrier_hz"]) / f_nom
            value = f"{float(conv['f_carrier_hz']):g} Hz (m_f = {m_f:g})"
            smallest = f"{MIN_M_F * f_nom:g} Hz (m_f = {MIN_M_F})"
        else:
            continue
        if m_f < MIN_M_F:
            yield CaseError(
                f"{value} is below the smallest carrier allowed, {smallest}: below it the SPWM sidebands "
                "m_f - 4 and 2 m_f - 5 reach the fundamental and below, or two carrier groups' sidebands "
                "fall on one order",
                source,
                "dgs",
                dg["id"],
                f"converter.{key}",
            )


def _opf_settings(data: Data, source: str) -> Iterator[CaseError]:
    opf = data.get("opf")
    if not opf:
        return
    for key in ("kp", "kq", "v_set_pu"):
        pair = (opf.get("bounds") or {}).get(key)
        if pair is not None and pair[0] <= 0:
            yield CaseError(f"the lower bound must be > 0, got {pair[0]:g}", source, "opf", "bounds", key)
    band = opf.get("f_hz")
    f_nom = float(data["base"]["f_hz"])
    if band is not None and (band[1] < 0.9 * f_nom or band[0] > 1.1 * f_nom):
        yield CaseError(
            f"the band [{band[0]:g}, {band[1]:g}] Hz is far from the case's f* = {f_nom:g} Hz (base.f_hz)",
            source,
            "opf",
            None,
            "f_hz",
        )


RULES: tuple[Rule, ...] = (
    _bases,
    _ids,
    _references,
    _voltage_base,
    _lines,
    _loads,
    _sources,
    _connected,
    _islands,
    _hierarchical,
    _voltage_limits,
    _efficiency,
    _carriers,
    _opf_settings,
)
