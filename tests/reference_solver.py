"""A second, deliberately different solver of the extended power flow, for tests only.

It shares nothing with mgflow's network compiler or formulation: it reads the validated
case data itself, does its own per-unit conversion, writes the voltages in rectangular
coordinates, sums branch currents element by element (no admittance matrix), states the
droop and restoration laws again, replaces the Q balance of pv/slack nodes by |V|^2
equations, and hands everything to scipy.optimize.root (MINPACK's hybrid method).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import root

from mgflow.case.model import Case

METHOD, OPTIONS = "lm", {"xtol": 1e-15, "ftol": 1e-15, "maxiter": 20000}


@dataclass
class Reference:
    node_ids: list[str]
    v: np.ndarray  # complex node voltages, p.u.
    nu: float
    u_v: dict[str, float]
    p_dg_kw: dict[str, float]
    q_dg_kvar: dict[str, float]


def _series(row, z_base, w0):
    r = row.get("r_pu") if row.get("r_pu") is not None else (row.get("r_ohm") or 0.0) / z_base
    if row.get("x_pu") is not None:
        x = row["x_pu"]
    elif row.get("x_ohm") is not None:
        x = row["x_ohm"] / z_base
    else:
        x = w0 * (row.get("l_mh") or 0.0) / 1000.0 / z_base
    b = row.get("b_pu") if row.get("b_pu") is not None else w0 * (row.get("c_uf") or 0.0) * 1e-6 * z_base
    return r, x, b


def solve_reference(case: Case, start: Reference | None = None) -> Reference:
    d = case.data
    s_base = d["base"]["s_kva"]  # kVA
    w0 = 2 * math.pi * d["base"]["f_hz"]
    kv = {b["id"]: b.get("v_base_kv") or d["base"]["v_kv"] for b in d["buses"]}
    nodes = [b["id"] for b in d["buses"]]
    dgs = list(d.get("dgs") or [])
    cap = {}
    for dg in dgs:
        if dg.get("feeder"):
            nodes.append(dg["id"] + ".c")
            kv[dg["id"] + ".c"] = kv[dg["bus"]]
        cap[dg["id"]] = dg["id"] + ".c" if dg.get("feeder") else dg["bus"]
    idx = {n: i for i, n in enumerate(nodes)}
    n = len(nodes)
    # kV^2 / MVA; a bus without a voltage base has only p.u. values: its z base is unused
    zb = {node: (kv[node] ** 2 * 1000.0 / s_base if kv[node] else 1.0) for node in nodes}

    branches = []  # (f, t, r, x, b, tap)
    for line in d.get("lines") or []:
        r, x, b = _series(line, zb[line["from"]], w0)
        tap = (line.get("tap_ratio") or 1.0) * complex(
            math.cos(math.radians(line.get("shift_deg") or 0.0)), math.sin(math.radians(line.get("shift_deg") or 0.0))
        )
        branches.append((idx[line["from"]], idx[line["to"]], r, x, b, tap))
    for dg in dgs:
        if dg.get("feeder"):
            r, x, b = _series(dg["feeder"], zb[dg["bus"]], w0)
            branches.append((idx[cap[dg["id"]]], idx[dg["bus"]], r, x, b, 1.0))

    sources = list(d.get("sources") or [])
    slack_nodes = {idx[s["bus"]]: s for s in sources if s["kind"] == "slack"}
    pv_nodes = {idx[s["bus"]]: s for s in sources if s["kind"] == "pv"}
    sec = d.get("secondary")
    controllers = list(sec.get("voltage") or []) if sec else []
    freq_free = not slack_nodes and sec is None
    ref_node = idx[cap[dgs[0]["id"]]] if freq_free else None

    # Unknown layout: e and f of every node not a slack; for the reference node only e.
    free_e = [i for i in range(n) if i not in slack_nodes]
    free_f = [i for i in range(n) if i not in slack_nodes and i != ref_node]

    def unpack(z):
        v = np.zeros(n, dtype=complex)
        for i, s in slack_nodes.items():
            v[i] = (s.get("v_pu") or 1.0) * np.exp(1j * math.radians(s.get("angle_deg") or 0.0))
        e = np.zeros(n)
        f = np.zeros(n)
        e[free_e] = z[: len(free_e)]
        f[free_f] = z[len(free_e) : len(free_e) + len(free_f)]
        for i in free_e:
            v[i] = complex(e[i], f[i])
        k = len(free_e) + len(free_f)
        nu = z[k] if freq_free else 1.0
        k += int(freq_free)
        u = z[k : k + len(controllers)]
        return v, nu, u

    def unit_powers(v, nu, u):
        p, q = {}, {}
        u_of = {dg_id: u[c] for c, ctrl in enumerate(controllers) for dg_id in ctrl["dgs"]}
        for dg in dgs:
            node = idx[cap[dg["id"]]]
            vb = kv[dg["bus"]] * 1000.0
            if dg["control"] == "droop":
                p_w = dg["p_set_kw"] * 1e3 + (w0 - nu * w0) / dg["kp"]
            else:
                delta = np.angle(v[idx[sec["frequency"]["bus"]]])
                # angles are compared modulo 2 pi near angle0
                delta0 = math.radians(sec["frequency"]["angle0_deg"])
                delta = delta0 + (delta - delta0 + math.pi) % (2 * math.pi) - math.pi
                p_w = dg["p_set_kw"] * 1e3 - sec["frequency"]["ki"] * (delta - delta0) / dg["kp"]
            q_var = dg["q_set_kvar"] * 1e3 + (dg["v_set_pu"] - abs(v[node]) + u_of.get(dg["id"], 0.0)) * vb / dg["kq"]
            p[dg["id"]] = p_w / 1e3
            q[dg["id"]] = q_var / 1e3
        return p, q

    def equations(z):
        v, nu, u = unpack(z)
        current = np.zeros(n, dtype=complex)  # current leaving each node into the network
        for f, t, r, x, b, tap in branches:
            y = 1.0 / complex(r, nu * x)
            vf_ideal = v[f] / tap
            i_series = (vf_ideal - v[t]) * y
            current[f] += (i_series + 0.5j * nu * b * vf_ideal) / np.conj(tap)
            current[t] += -i_series + 0.5j * nu * b * v[t]
        for bus in d["buses"]:
            i = idx[bus["id"]]
            current[i] += v[i] * ((bus.get("gs_kw") or 0.0) + 1j * nu * (bus.get("bs_kvar") or 0.0)) / s_base
        demand = np.zeros(n, dtype=complex)  # kVA drawn
        for load in d.get("loads") or []:
            i = idx[load["bus"]]
            vm = abs(v[i])
            if load.get("p_kw") is not None or load.get("q_kvar") is not None:
                df = nu - 1.0
                demand[i] += (load.get("p_kw") or 0.0) * vm ** load["alpha"] * (1 + load["kpf"] * df)
                demand[i] += 1j * (load.get("q_kvar") or 0.0) * vm ** load["beta"] * (1 + load["kqf"] * df)
            else:
                x = load.get("x_ohm") if load.get("x_ohm") is not None else w0 * (load.get("l_mh") or 0.0) / 1000.0
                z_ohm = complex(load.get("r_ohm") or 0.0, nu * x)
                demand[i] += vm**2 * s_base / np.conj(z_ohm / zb[load["bus"]])
        supply = np.zeros(n, dtype=complex)
        for s in sources:
            if s["kind"] == "pq":
                supply[idx[s["bus"]]] += s["p_kw"] + 1j * s["q_kvar"]
            elif s["kind"] == "pv":
                supply[idx[s["bus"]]] += s["p_kw"]
        p_dg, q_dg = unit_powers(v, nu, u)
        for dg in dgs:
            supply[idx[cap[dg["id"]]]] += p_dg[dg["id"]] + 1j * q_dg[dg["id"]]
        balance = (v * np.conj(current)) * s_base + demand - supply  # kVA
        res = []
        for i in range(n):
            if i in slack_nodes:
                continue
            res.append(balance[i].real / s_base)
            if i in pv_nodes:
                res.append(abs(v[i]) ** 2 - pv_nodes[i]["v_pu"] ** 2)
            else:
                res.append(balance[i].imag / s_base)
        for ctrl in controllers:
            res.append(abs(v[idx[ctrl["bus"]]]) ** 2 - ctrl["v_ref_pu"] ** 2)
        return np.array(res)

    if start is None:
        angle = math.radians(sec["frequency"]["angle0_deg"]) if sec else 0.0
        if slack_nodes:
            angle = math.radians(next(iter(slack_nodes.values())).get("angle_deg") or 0.0)
        v0 = np.full(n, np.exp(1j * angle))
        for i, s in pv_nodes.items():
            v0[i] *= s["v_pu"]
        nu0, u0 = 1.0, np.zeros(len(controllers))
    else:
        v0, nu0 = start.v.copy(), start.nu
        u0 = np.array([start.u_v[c["bus"]] for c in controllers])
    z0 = np.concatenate([v0.real[free_e], v0.imag[free_f], [nu0] if freq_free else [], u0])
    sol = root(equations, z0, method=METHOD, options=OPTIONS)
    if not sol.success or np.max(np.abs(equations(sol.x))) > 1e-10:
        raise RuntimeError(f"reference solver failed: {sol.message}, residual {np.max(np.abs(equations(sol.x))):.2e}")
    v, nu, u = unpack(sol.x)
    p_dg, q_dg = unit_powers(v, nu, u)
    return Reference(nodes, v, float(nu), {c["bus"]: float(u[k]) for k, c in enumerate(controllers)}, p_dg, q_dg)
