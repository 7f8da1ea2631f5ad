"""Cases made by program: a synthetic islanded droop microgrid of any size."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mgflow.case.model import Case


def synthetic(n_bus: int, n_dg: int, seed: int = 0, feeder_x_pu: float | None = None) -> Case:
    """An islanded 11 kV droop microgrid: radial feeders with a few meshes, random loads.

    Buses join a random one of the buses before them (random recursive tree, so feeders
    stay a few tens of buses deep), one extra line per 50 buses closes a mesh. About 70 %
    of the buses carry a load of 20-120 kW at power factor 0.90-0.99, one in five of them
    an impedance load. The units sit on distinct random buses behind a feeder; their
    capacities add up to 1.4 times the load, kp gives 0.5 Hz at full capacity and kq 5 %
    voltage at full capacity; each has thesis Table 3.3's eta_1 curve scaled to its size, and
    the LC filter and inner-loop gains of thesis Table 2.5 scaled to its rating (the same
    values in per unit of the unit's own impedance base as there, 16 ohm for 10 kVA at 0.4 kV).

    Each feeder is 0.05 + j0.5 ohm, or with ``feeder_x_pu`` a reactance of that share of the
    unit's own impedance base with r = x / 10: the fixed 0.5 ohm is a fraction of a percent
    of the base of a unit of several hundred kVA at 11 kV, too stiff a coupling for its
    droop loop (its power-sharing modes are unstable, about +74 +- 71j 1/s at 300 buses),
    while 0.05 of the base gives stable units (rightmost modes near -2 1/s, the current
    loops' integrators).
    """
    if n_bus < 2 or not 1 <= n_dg <= n_bus:
        raise ValueError("synthetic needs n_bus >= 2 and 1 <= n_dg <= n_bus")
    rng = np.random.default_rng(seed)
    v_kv, s_kva, f_hz = 11.0, 1000.0, 50.0
    lines = _lines(n_bus, rng)
    loads, total_kw = _loads(n_bus, v_kv, rng)
    data = {
        "mgflow": 1,
        "name": f"synthetic-{n_bus}bus-{n_dg}dg-seed{seed}",
        "base": {"s_kva": s_kva, "v_kv": v_kv, "f_hz": f_hz},
        "buses": [{"id": f"N{i}"} for i in range(n_bus)],
        "lines": lines,
        "loads": loads,
        "dgs": _units(n_bus, n_dg, 1.4 * max(total_kw, 1.0) / n_dg, v_kv, feeder_x_pu, rng),
    }
    return Case.from_dict(data, f"<synthetic {n_bus} buses>")


def _lines(n_bus: int, rng: np.random.Generator) -> list[dict[str, Any]]:
    """A random recursive tree of cables, and one cable more per 50 buses closing a mesh."""
    parents = [int(rng.integers(0, i)) for i in range(1, n_bus)]
    lines = [_cable(f"L{i}", parent, i, rng) for i, parent in enumerate(parents, start=1)]
    for k in range(n_bus // 50):
        a, b = (int(v) for v in rng.choice(n_bus, size=2, replace=False))
        lines.append(_cable(f"M{k}", a, b, rng))
    return lines


def _loads(n_bus: int, v_kv: float, rng: np.random.Generator) -> tuple[list[dict[str, Any]], float]:
    """The loads of about 70 % of the buses (one in five an impedance), and their kW."""
    loads: list[dict[str, Any]] = []
    total_kw = 0.0
    for i in np.flatnonzero(rng.random(n_bus) < 0.7).tolist():
        p_kw = float(rng.uniform(20, 120))
        pf = float(rng.uniform(0.90, 0.99))
        q_kvar = p_kw * math.tan(math.acos(pf))
        total_kw += p_kw
        if rng.random() < 0.2:
            # The same power at 1 p.u. as a wye RL impedance.
            s_va = complex(p_kw, q_kvar) * 1e3
            z_ohm = (v_kv * 1e3) ** 2 / s_va.conjugate()
            loads.append({"id": f"Z{i}", "bus": f"N{i}", "r_ohm": z_ohm.real, "x_ohm": z_ohm.imag})
        else:
            loads.append({"id": f"P{i}", "bus": f"N{i}", "p_kw": p_kw, "q_kvar": q_kvar})
    return loads, total_kw


def _units(
    n_bus: int, n_dg: int, s_max_kva: float, v_kv: float, feeder_x_pu: float | None, rng: np.random.Generator
) -> list[dict[str, Any]]:
    """``n_dg`` droop units of ``s_max_kva`` each on distinct random buses (see ``synthetic``)."""
    # The efficiency curve eta_1 of thesis Table 3.3 (a 2.5 kVA unit) stretched to this size:
    # eta(P) = eta_1(P / s) with s = s_max / 2.5 kVA.
    s = s_max_kva / 2.5
    efficiency = {"a1": 7.317 * s, "a0": -0.081 * s**2, "b1": 5.85 * s, "b0": 0.77 * s**2}
    z_unit_ohm = (v_kv * 1e3) ** 2 / (s_max_kva * 1e3)
    z = z_unit_ohm / 16.0  # unit impedance base / Table 2.5's
    lc_filter = {"r_ohm": 0.1 * z, "l_mh": 1.8 * z, "c_uf": 27.0 / z}
    gains = {"kpc": 20.0 * z, "kic": 40.0 * z, "kpv": 0.024 / z, "kiv": 4.5 / z}
    feeder = (
        {"r_ohm": 0.05, "x_ohm": 0.5}
        if feeder_x_pu is None
        else {"r_ohm": 0.1 * feeder_x_pu * z_unit_ohm, "x_ohm": feeder_x_pu * z_unit_ohm}
    )
    return [
        {
            "id": f"DG{k}",
            "bus": f"N{int(at)}",
            "control": "droop",
            "kp": 2 * math.pi * 0.5 / (s_max_kva * 1e3),
            "kq": 0.05 * v_kv * 1e3 / (s_max_kva * 1e3),
            "s_max_kva": s_max_kva,
            "feeder": feeder,
            "efficiency": efficiency,
            "filter": lc_filter,
            "gains": gains,
        }
        for k, at in enumerate(rng.choice(n_bus, size=n_dg, replace=False))
    ]


def _cable(line_id: str, a: int, b: int, rng: np.random.Generator) -> dict[str, Any]:
    length_km = float(rng.uniform(0.1, 0.6))
    return {"id": line_id, "from": f"N{a}", "to": f"N{b}", "r_ohm": 0.16 * length_km, "x_ohm": 0.11 * length_km}
