"""The time-domain data of a case in per unit: filters, inner-loop gains, PLL, source controls.

Gains are given per phase in SI units (thesis Table 2.5) and turned into per unit on the
base impedance of the unit's bus; times stay in seconds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mgflow import elements, kinds
from mgflow.case import schema
from mgflow.case.model import Case
from mgflow.errors import CaseError
from mgflow.network import FloatArray, Network


def group_values(row: Mapping[str, Any], table: schema.Key, group: str) -> dict[str, float]:
    """The keys of a group of ``row``, with the schema's defaults where the group is absent."""
    key = table.child(group)
    given = row.get(group) or {}
    return {sub.name: float(given.get(sub.name, sub.default)) for sub in key.keys}


@dataclass(frozen=True)
class UnitDynamics:
    r_f_pu: FloatArray
    x_f_pu: FloatArray  # at f*
    b_f_pu: FloatArray  # at f*
    kpc_pu: FloatArray
    kic_pu_s: FloatArray  # 1/s
    kpv_pu: FloatArray
    kiv_pu_s: FloatArray
    kff: FloatArray
    power_filter_rad_s: FloatArray


@dataclass(frozen=True)
class Dynamics:
    units: UnitDynamics
    pll_kp: float  # rad/s per p.u. v_q
    pll_ki: float
    kp_w: float  # frequency restoration, proportional (rad/s per rad/s)
    kp_v: FloatArray  # voltage restoration, one per controller
    ki_v: FloatArray
    source_kp: FloatArray  # rad/s per p.u. power, pv sources (nan for others)
    source_ki: FloatArray
    load_time_constant_s: FloatArray  # power loads, in network order
    source_time_constant_s: FloatArray  # pq sources (nan for others)


def _or_default(value: float | None) -> float:
    return schema.POWER_LAG_S if value is None else float(value)


@dataclass(frozen=True)
class UnitFilters:
    """Each unit's LC filter in p.u. of its node's base, nan where the case gives none."""

    r_f_pu: FloatArray
    x_f_pu: FloatArray  # at f*
    b_f_pu: FloatArray  # at f*


def unit_filters_pu(net: Network) -> UnitFilters:
    return filters_pu(net.case.dgs, unit_z_base_ohm(net), net.omega_nom_rad_s)


def unit_z_base_ohm(net: Network) -> FloatArray:
    """Each unit's impedance base, its node's."""
    z: FloatArray = net.node_v_base_kv[net.units.node] ** 2 / (net.s_base_va * 1e-6)
    return z


def filters_pu(dgs: Sequence[Mapping[str, Any]], z_base_ohm: FloatArray, omega_nom_rad_s: float) -> UnitFilters:
    """The dgs rows' LC filters in p.u. of each one's ``z_base_ohm``, nan where a row gives none."""
    rows = []
    for dg in dgs:
        flt = dg.get("filter") or {}
        if flt.get("l_mh") is None or flt.get("c_uf") is None:
            rows.append((math.nan, math.nan, math.nan))
        else:
            rows.append(
                (flt.get("r_ohm") or 0.0, omega_nom_rad_s * 1e-3 * flt["l_mh"], omega_nom_rad_s * 1e-6 * flt["c_uf"])
            )
    r_ohm, x_ohm, b_s = np.array(rows, dtype=float).reshape(-1, 3).T
    return UnitFilters(r_ohm / z_base_ohm, x_ohm / z_base_ohm, b_s * z_base_ohm)


def unit_dynamics(
    dgs: Sequence[Mapping[str, Any]], z_base_ohm: FloatArray, omega_nom_rad_s: float, source: str, needed_by: str
) -> UnitDynamics:
    """The dgs rows' LC filters, inner-loop gains and power filters in p.u. of each one's
    ``z_base_ohm``; a row without a filter is refused, saying what needs it (``needed_by``)."""
    filters = filters_pu(dgs, z_base_ohm, omega_nom_rad_s)
    gains, cutoff = [], []
    for k, dg in enumerate(dgs):
        flt = dg.get("filter") or {}
        missing = [key for key in ("l_mh", "c_uf") if flt.get(key) is None]
        if np.isnan(filters.x_f_pu[k]):
            raise CaseError(
                f"{needed_by} needs the unit's LC filter: give filter.{' and filter.'.join(missing)}",
                source,
                "dgs",
                dg["id"],
                f"filter.{missing[0]}",
            )
        gains.append(group_values(dg, schema.DGS, "gains"))
        cutoff.append(2.0 * math.pi * float(dg["power_filter_hz"]))
    g = {name: np.array([row[name] for row in gains], dtype=float) for name in ("kpc", "kic", "kpv", "kiv", "kff")}
    return UnitDynamics(
        r_f_pu=filters.r_f_pu,
        x_f_pu=filters.x_f_pu,
        b_f_pu=filters.b_f_pu,
        kpc_pu=g["kpc"] / z_base_ohm,
        kic_pu_s=g["kic"] / z_base_ohm,
        kpv_pu=g["kpv"] * z_base_ohm,
        kiv_pu_s=g["kiv"] * z_base_ohm,
        kff=g["kff"],
        power_filter_rad_s=np.array(cutoff, dtype=float),
    )


def node_capacitance_pu(net: Network) -> FloatArray:
    """Susceptance at f* of every node's capacitors: the branches' charging as their two
    ends see it, and capacitive shunts (the filters are added by the caller). The time-domain
    model makes them the node's capacitance, so a unit measures its current past them."""
    br = net.branches
    b_from, b_to = elements.charging_at_ends(br.b_pu, br.tap.real, br.tap.imag)
    ends = np.bincount(br.f, weights=b_from, minlength=net.n_node) + np.bincount(
        br.t, weights=b_to, minlength=net.n_node
    )
    return np.asarray(ends + np.maximum(net.b_shunt_pu, 0.0), dtype=float)


def compile_dynamics(net: Network) -> Dynamics:
    """What the time-domain model needs beyond the power flow's network, in per unit of
    each unit's own impedance base: the LC filters and the inner-loop gains, the power
    filters' cut-off, the PLL and restoration PI gains, the pv sources' P controllers and
    the lags of power loads and pq sources (schema defaults where the case is silent).
    Refuses a unit without a filter and a voltage restoration without an integrator."""
    case = net.case
    units = unit_dynamics(case.dgs, unit_z_base_ohm(net), net.omega_nom_rad_s, case.source, "the time-domain model")

    secondary = case.secondary or {}
    freq = secondary.get("frequency") or {}
    frequency_key = schema.SECONDARY.child("frequency")
    pll = group_values(freq, frequency_key, "pll") if freq else {}
    controllers = list(secondary.get("voltage") or [])
    for c in controllers:
        if c["ki"] <= 0.0:
            raise CaseError(
                "the time-domain model needs the voltage-restoration integrator that the power flow "
                "assumes: give ki > 0",
                case.source,
                "secondary.voltage",
                c["bus"],
                "ki",
            )
    src_kp, src_ki, source_tau = _source_dynamics(case)
    by_id = {load["id"]: load for load in case.loads}
    load_tau = [_or_default(by_id[i].get("time_constant_s")) for i in net.power_loads.ids]
    return Dynamics(
        units=units,
        pll_kp=pll.get("kp", 0.0),
        pll_ki=pll.get("ki", 0.0),
        kp_w=float(freq.get("kp", 0.0)),
        kp_v=np.array([c["kp"] for c in controllers], dtype=float),
        ki_v=np.array([c["ki"] for c in controllers], dtype=float),
        source_kp=src_kp,
        source_ki=src_ki,
        load_time_constant_s=np.array(load_tau, dtype=float),
        source_time_constant_s=source_tau,
    )


def _source_dynamics(case: Case) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Each source's P controller (kp, ki) and lag (s) where its kind reads them (its keys:
    p_control, time_constant_s), with the schema's defaults; nan elsewhere."""
    kp, ki, tau = [], [], []
    for src in case.sources:
        keys = kinds.SOURCE_KINDS[src["kind"]].keys
        control = group_values(src, schema.SOURCES, "p_control") if "p_control" in keys else {}
        kp.append(control.get("kp", math.nan))
        ki.append(control.get("ki", math.nan))
        tau.append(_or_default(src.get("time_constant_s")) if "time_constant_s" in keys else math.nan)
    return np.array(kp, dtype=float), np.array(ki, dtype=float), np.array(tau, dtype=float)
