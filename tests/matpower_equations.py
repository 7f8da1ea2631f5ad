"""MATPOWER's power-flow equations written from its own definitions (makeYbus, makeSbus,
bustypes), in complex matrix arithmetic, to check a solution against the file's arrays
without going through mgflow's case conversion, network model or formulation."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph  # noqa: F401  (sp.csgraph)

# MATPOWER's columns, 1-based as in idx_bus / idx_gen / idx_brch.
BUS_I, BUS_TYPE, PD, QD, GS, BS, VM, VA = 1, 2, 3, 4, 5, 6, 8, 9
GEN_BUS, PG, QG, VG, GEN_STATUS = 1, 2, 3, 6, 8
F_BUS, T_BUS, BR_R, BR_X, BR_B, TAP, SHIFT, BR_STATUS = 1, 2, 3, 4, 5, 9, 10, 11


def col(matrix, one_based):
    return matrix[:, one_based - 1]


def mismatch_pu(base_mva, bus, gen, branch, v_pu_by_bus, angle_deg_by_bus):
    """max |equation residual| in p.u. of MATPOWER's power flow at the given voltages,
    over the buses given (the energised ones): P and Q at pq buses, P and |V| = VG at pv
    buses, |V| and angle at reference buses (angles compared as differences to it)."""
    numbers = col(bus, BUS_I).astype(int)
    solved = np.array([n in v_pu_by_bus for n in numbers])
    index = {n: k for k, n in enumerate(numbers)}
    n = len(numbers)
    on = col(gen, GEN_STATUS) > 0
    gen_at = col(gen, GEN_BUS).astype(int)
    has_gen = np.zeros(n, dtype=bool)
    for b in gen_at[on]:
        has_gen[index[b]] = True
    kind = col(bus, BUS_TYPE).astype(int).copy()
    kind[(kind != 1) & (kind != 4) & ~has_gen] = 1  # bustypes: a pv/ref bus needs a generator on

    live = (col(branch, BR_STATUS) > 0) & solved[[index[b] for b in col(branch, F_BUS).astype(int)]]
    br = branch[live]
    f = np.array([index[b] for b in col(br, F_BUS).astype(int)], dtype=int)
    t = np.array([index[b] for b in col(br, T_BUS).astype(int)], dtype=int)
    ys = 1.0 / (col(br, BR_R) + 1j * col(br, BR_X))
    ratio = np.where(col(br, TAP) == 0, 1.0, col(br, TAP))
    tap = ratio * np.exp(1j * np.pi / 180 * col(br, SHIFT))
    ytt = ys + 1j * col(br, BR_B) / 2
    yff = ytt / (tap * np.conj(tap))
    yft = -ys / np.conj(tap)
    ytf = -ys / tap
    ysh = (col(bus, GS) + 1j * col(bus, BS)) / base_mva
    # An island without a reference bus takes its first pv bus (bustypes' rule, per island).
    _, label = sp.csgraph.connected_components(sp.coo_matrix((np.ones(len(f)), (f, t)), shape=(n, n)), directed=False)
    for island in set(label[solved]):
        members = np.flatnonzero((label == island) & solved)
        if not np.any(kind[members] == 3):
            pv = members[kind[members] == 2]
            if len(pv):
                kind[pv[0]] = 3
    ybus = sp.csr_matrix(
        (np.concatenate([yff, yft, ytf, ytt]), (np.concatenate([f, f, t, t]), np.concatenate([f, t, f, t]))),
        shape=(n, n),
    ) + sp.diags(ysh)

    v = np.ones(n, dtype=complex)
    for k, b in enumerate(numbers):
        if solved[k]:
            v[k] = v_pu_by_bus[b] * np.exp(1j * np.radians(angle_deg_by_bus[b]))
    s_calc = v * np.conj(ybus @ v)
    s_spec = -(col(bus, PD) + 1j * col(bus, QD)) / base_mva
    vg = {}
    for k in np.flatnonzero(on):
        at = index[gen_at[k]]
        s_spec[at] += (gen[k, PG - 1] + 1j * gen[k, QG - 1]) / base_mva
        vg[at] = gen[k, VG - 1]  # runpf: the last generator of a bus sets its voltage
    worst = 0.0
    refs = [k for k in range(n) if solved[k] and kind[k] == 3]
    for k in range(n):
        if not solved[k] or kind[k] == 4:
            continue
        d = s_calc[k] - s_spec[k]
        if kind[k] == 1:
            worst = max(worst, abs(d.real), abs(d.imag))
        elif kind[k] == 2:
            worst = max(worst, abs(d.real), abs(abs(v[k]) - vg[k]))
        else:
            worst = max(worst, abs(abs(v[k]) - vg[k]))
    for k in refs:
        worst = max(worst, abs(np.radians(angle_deg_by_bus[numbers[k]] - col(bus, VA)[k])))
    return worst, sum(solved & (kind == 3)), int(np.sum(solved))
