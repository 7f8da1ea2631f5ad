"""The network seen at a frequency f: its admittance matrix at nu = f / f* for many
frequencies at once, the power flow's elements assembled by ``mgflow.network.Assembler``
(each by its law: ``mgflow.kinds.line_models``, ``shunt``, ``impedance_load``) with the
scan's own (power loads, filters) beside them.

What each element is in the scan (the usual harmonic-scan assumptions, documented in the
README):
- lines and feeders: each by its line model, as in the power flow (MATPOWER's branch:
  series RL, half its charging at each end; a distributed line's exact two-port);
- bus shunts and impedance loads: as in the power flow, at nu;
- power loads (``POWER_LOAD_LAWS``): ``impedance``, the impedance that draws their power at
  the power flow's voltage and frequency (series R with an inductance where Q > 0, with a
  capacitance where Q < 0), the usual harmonic-scan assumption; or ``admittance``, the law
  the time-domain and switched models carry: conj(S) / |V|^2 on the space vector at every
  frequency (for a negative-sequence phasor its conjugate);
- units (``passive``): the LC filter with the bridge a short circuit, the filter inductor
  from the capacitor node to ground beside the capacitor; a unit without a filter, a
  slack and a pv source are ideal voltage sources: their nodes are shorted (Z = 0).
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg
from numpy.typing import NDArray

from mgflow import elements, kinds
from mgflow.case.model import Case
from mgflow.dynamics.parameters import unit_filters_pu
from mgflow.kinds import line_models
from mgflow.network import (
    Assembler,
    ComplexArray,
    FloatArray,
    IntArray,
    Network,
    SparsePattern,
    compile_network,
    refuse_unsupported,
    scatter,
)
from mgflow.pf.result import PowerFlowResult
from mgflow.pf.solve import solve
from mgflow.scan.elimination import Elimination, dissection_order, elimination

DENSE_MAX = 300  # open nodes up to which the frequencies are solved together as dense matrices
POWER_LOAD_LAWS = ("impedance", "admittance")


@dataclass(frozen=True)
class ScanNetwork:
    net: Network
    open_nodes: IntArray  # the nodes that are not shorted, in the order of the scan's matrices
    load_y_pu: ComplexArray  # power loads' conj(S) / |V|^2 at the power flow's point, at f* (0: draws nothing)
    filter_node: IntArray  # units with a filter: their capacitor node
    filter_r_pu: FloatArray
    filter_x_pu: FloatArray
    filter_b_pu: FloatArray
    power_flow: PowerFlowResult  # the operating point the loads and the converters are read at
    power_loads_as: str = "impedance"  # one of POWER_LOAD_LAWS

    @functools.cached_property
    def position(self) -> IntArray:
        """Each node's place among the open nodes, -1 where it is shorted."""
        position = np.full(self.net.n_node, -1, dtype=np.int64)
        position[self.open_nodes] = np.arange(len(self.open_nodes))
        return position

    @functools.cached_property
    def assembler(self) -> Assembler:
        """The network's elements as the power flow has them (branches, shunts, impedance loads)."""
        return Assembler(self.net)

    @functools.cached_property
    def symmetric(self) -> bool:
        """Y = Y^T: every element is reciprocal, but a phase shifter (a complex tap) is not."""
        return bool(np.all(np.imag(self.net.branches.tap) == 0.0))

    @functools.cached_property
    def fill_order(self) -> tuple[IntArray, SparsePattern]:
        """Each open node's place in a fill-reducing order (SuperLU's column order for the
        pattern, COLAMD's, which depends on the pattern only) and the pattern in it: the
        refinement's one-point factorizations then skip the ordering (about 40 % of each)."""
        first = scipy.sparse.linalg.splu(next(sparse_admittances(self, np.ones(1))))
        place = np.empty(len(self.open_nodes), dtype=np.int64)
        place[first.perm_c] = np.arange(len(place))
        position = np.where(self.position >= 0, place[np.maximum(self.position, 0)], -1)
        return place, self.assembler.pattern(position, column_major=True)

    @functools.cached_property
    def dissection(self) -> tuple[IntArray, sp.csr_matrix, Elimination]:
        """Each open node's place in a nested-dissection order, the sparse product that sums
        the element entries into the pattern's lower triangle in it (``Pattern.assembly``'s
        rows there) and its symbolic L D L^T (``mgflow.scan.elimination``): the
        refinement's batches of points are factored together on it where Y is symmetric."""
        graph = self.pattern
        order = dissection_order(sp.csr_matrix((np.ones(len(graph.indices)), graph.indices, graph.indptr)))
        place = np.empty(len(self.open_nodes), dtype=np.int64)
        place[order] = np.arange(len(place))
        position = np.where(self.position >= 0, place[np.maximum(self.position, 0)], -1)
        pattern = self.assembler.pattern(position, column_major=True)
        plan = elimination(pattern.indptr, pattern.indices, pattern.n)
        return place, sp.csr_matrix(pattern.assembly[plan.lower]), plan

    @functools.cached_property
    def scatters(self) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """(elements, nodes) for the power loads and the filters: each element adds to its
        node (built once: a refinement asks for one frequency at a time)."""
        n = self.net.n_node
        return scatter(self.net.power_loads.node, n), scatter(self.filter_node, n)

    @functools.cached_property
    def branch_scatters(self) -> tuple[sp.csr_matrix, ...]:
        """(branches, nodes^2) for each part of the two-port (ff, ft, tf, tt): where it adds
        in the flattened dense matrix."""
        br, n = self.net.branches, self.net.n_node
        ends = ((br.f, br.f), (br.f, br.t), (br.t, br.f), (br.t, br.t))
        return tuple(scatter(rows * n + cols, n * n) for rows, cols in ends)

    @functools.cached_property
    def pattern(self) -> SparsePattern:
        """The pattern between the open nodes in column-major (CSC) order, built on the first
        sparse solve (large networks) and kept with the network."""
        return self.assembler.pattern(self.position, column_major=True)

    @property
    def z_base_ohm(self) -> FloatArray:
        return np.asarray(self.net.node_v_base_kv**2 / (self.net.s_base_va * 1e-6), dtype=float)

    @property
    def per_unit(self) -> bool:
        """A case without a voltage base (a p.u.-only MATPOWER file) has no ohm to report."""
        return bool(np.any(np.isnan(self.z_base_ohm)))

    @property
    def z_reported(self) -> FloatArray:
        """Each node's impedance base as the scan reports it: ohm, or 1 (p.u.) throughout."""
        return np.ones(self.net.n_node) if self.per_unit else self.z_base_ohm


def scan_network(case: Case, power_loads_as: str = "impedance") -> ScanNetwork:
    """The case's network with its loads read at the power flow's operating point."""
    net = compile_network(case)
    refuse_unsupported(net, line_models.SCAN)
    power_flow = solve(case)
    state = power_flow.single_state()
    pl = net.power_loads
    v = state.vm_pu[pl.node]
    g, b = kinds.load_admittances(pl, v, v * v, state.nu, pl.p_pu, pl.q_pu)
    filters = unit_filters_pu(net)
    has = ~np.isnan(filters.x_f_pu)
    shorted = np.zeros(net.n_node, dtype=bool)
    shorted[net.sources.node[np.isin(net.sources.kind, kinds.voltage_holders())]] = True
    shorted[net.units.node[~has]] = True
    return ScanNetwork(
        net=net,
        open_nodes=np.flatnonzero(~shorted),
        load_y_pu=np.asarray(g, dtype=float) + 1j * np.asarray(b, dtype=float),
        filter_node=net.units.node[has],
        filter_r_pu=filters.r_f_pu[has],
        filter_x_pu=filters.x_f_pu[has],
        filter_b_pu=filters.b_f_pu[has],
        power_flow=power_flow,
        power_loads_as=power_loads_as,
    )


def shunts(sn: ScanNetwork, nu: FloatArray, negative: NDArray[np.bool_] | None = None) -> ComplexArray:
    """(frequencies, nodes): every element to ground at each node at each nu, as phasors of
    the positive sequence, or of the negative one where ``negative``: the power flow's
    (``Assembler.nodes``), the power loads and the units' filters."""
    nu_col = nu[:, None]
    total = sn.assembler.nodes(nu_col)
    g_c, b_c = elements.capacitor_admittance(sn.filter_b_pu, nu_col)
    parts = (_power_loads(sn, nu_col, negative), _series(sn.filter_r_pu, sn.filter_x_pu, nu_col) + 1j * b_c + g_c)
    for values, element_scatter in zip(parts, sn.scatters, strict=True):
        if element_scatter.shape[0]:
            total += values @ element_scatter
    return total


def shunt_derivatives(sn: ScanNetwork, nu: FloatArray) -> ComplexArray:
    """(frequencies, nodes): d/dnu of ``shunts`` (positive sequence): the power flow's
    elements' (``Assembler.nodes``), the power loads' and the filters'."""
    nu_col = nu[:, None]
    total = sn.assembler.nodes(nu_col, derivative=True)
    _, db_c = elements.capacitor_admittance_derivative(sn.filter_b_pu)
    filters = _series_derivative(sn.filter_r_pu, sn.filter_x_pu, nu_col) + 1j * db_c
    parts = (_power_load_derivatives(sn, nu_col), filters)
    for values, element_scatter in zip(parts, sn.scatters, strict=True):
        if element_scatter.shape[0]:
            total += values @ element_scatter
    return total


def _power_load_derivatives(sn: ScanNetwork, nu_col: FloatArray) -> ComplexArray:
    """d/dnu of ``_power_loads`` (positive sequence): 0 for the admittance law (no frequency
    in it); the impedance law's series element seen at nu or, as a capacitor, at 1 / nu."""
    y = sn.load_y_pu
    if sn.power_loads_as == "admittance":
        return np.zeros((len(nu_col), len(y)), dtype=complex)
    drawing = y != 0.0
    z = 1.0 / np.where(drawing, y, 1.0)
    inductive = z.imag >= 0.0
    seen = np.where(inductive, nu_col, 1.0 / nu_col)
    chain = np.where(inductive, 1.0, -1.0 / (nu_col * nu_col))  # d(seen)/dnu
    return np.asarray(np.where(drawing, _series_derivative(z.real, z.imag, seen) * chain, 0.0), dtype=complex)


def _series_derivative(r: FloatArray, x: FloatArray, w: FloatArray) -> ComplexArray:
    g, b = elements.series_admittance_derivative(r, x, w)
    return np.asarray(g + 1j * b, dtype=complex)


def _power_loads(sn: ScanNetwork, nu_col: FloatArray, negative: NDArray[np.bool_] | None) -> ComplexArray:
    y = sn.load_y_pu
    if sn.power_loads_as == "admittance":
        flip = np.zeros(len(nu_col), dtype=bool) if negative is None else negative
        return np.asarray(np.where(flip[:, None], np.conj(y)[None, :], y[None, :]), dtype=complex)
    # A load of 0 kW and 0 kvar draws nothing at any voltage: no element (an open circuit),
    # where its impedance 1 / y would be infinite.
    drawing = y != 0.0
    z = 1.0 / np.where(drawing, y, 1.0)
    # a power load's reactance is an inductor's or, where it supplies vars, a capacitor's
    seen = np.where(z.imag >= 0.0, nu_col, 1.0 / nu_col)
    return np.asarray(np.where(drawing, _series(z.real, z.imag, seen), 0.0), dtype=complex)


def _series(r: FloatArray, x: FloatArray, w: FloatArray) -> ComplexArray:
    g, b = elements.series_admittance(r, x, w)
    return np.asarray(g + 1j * b, dtype=complex)


def admittance_stack(sn: ScanNetwork, nu: FloatArray, negative: NDArray[np.bool_] | None = None) -> ComplexArray:
    """(frequencies, open, open): the admittance matrix at each nu, shorted nodes removed."""
    n = sn.net.n_node
    parts = sn.assembler.branches(nu[:, None])
    flat = np.zeros((len(nu), n * n), dtype=complex)
    # Each part's sum, then the parts in turn: the order the scan's figures were made in.
    for part, part_scatter in zip((parts.yff, parts.yft, parts.ytf, parts.ytt), sn.branch_scatters, strict=True):
        flat += part @ part_scatter
    diagonal = np.arange(n) * (n + 1)
    flat[:, diagonal] += shunts(sn, nu, negative)
    full = flat.reshape(len(nu), n, n)
    return full[:, sn.open_nodes[:, None], sn.open_nodes[None, :]]


def solved(
    sn: ScanNetwork, nu: FloatArray, rhs: ComplexArray, negative: NDArray[np.bool_] | None = None
) -> ComplexArray:
    """(frequencies, open, k): Y(nu) X = rhs at each nu (of the negative sequence where
    ``negative``), rhs (open, k) for every frequency or (frequencies, open, k); the
    frequencies at once as dense matrices up to DENSE_MAX open nodes, else a sparse LU a
    frequency."""
    per_frequency = rhs if rhs.ndim == 3 else np.broadcast_to(rhs, (len(nu), *rhs.shape))
    if len(sn.open_nodes) <= DENSE_MAX:
        return np.asarray(np.linalg.solve(admittance_stack(sn, nu, negative), per_frequency))
    return np.array(
        [
            scipy.sparse.linalg.splu(y).solve(b)
            for y, b in zip(sparse_admittances(sn, nu, negative), per_frequency, strict=True)
        ]
    )


SPARSE_CHUNK = 128  # frequencies whose entries are formed at once (about 10 MB at 1000 buses)


def sparse_admittances(
    sn: ScanNetwork,
    nu: FloatArray,
    negative: NDArray[np.bool_] | None = None,
    pattern: SparsePattern | None = None,
    reused: bool = False,
) -> Iterator[sp.csc_matrix]:
    """The sparse admittance matrix at each nu, shorted nodes removed (large networks), its
    data by ``admittance_data``. ``reused``: one matrix whose data each frequency replaces
    (valid until the next; a matrix built a point costs a tenth of a one-RHS factorization)."""
    pattern = sn.pattern if pattern is None else pattern
    matrix: sp.csc_matrix | None = None
    for data in admittance_data(sn, nu, negative, pattern):
        for row in data:
            if matrix is None or not reused:
                matrix = sp.csc_matrix((row, pattern.indices, pattern.indptr), shape=(pattern.n, pattern.n))
            else:
                matrix.data = row
            yield matrix


def admittance_data(
    sn: ScanNetwork, nu: FloatArray, negative: NDArray[np.bool_] | None, pattern: SparsePattern
) -> Iterator[ComplexArray]:
    """(frequencies, stored entries): the pattern's data at each nu, SPARSE_CHUNK
    frequencies a piece: the element laws evaluated for the piece at once and summed into
    the pattern by one sparse product."""
    for start in range(0, len(nu), SPARSE_CHUNK):
        part = slice(start, start + SPARSE_CHUNK)
        parts = sn.assembler.branches(nu[part, None])
        values = np.hstack(
            [
                parts.yff,
                parts.yft,
                parts.ytf,
                parts.ytt,
                shunts(sn, nu[part], None if negative is None else negative[part]),
            ]
        )
        yield np.ascontiguousarray((pattern.assembly @ values.T).T)  # rows handed to SuperLU


def admittance_at(sn: ScanNetwork, nu: float, negative: bool = False) -> sp.csc_matrix:
    """The sparse admittance matrix at one nu (``sparse_admittances``)."""
    return next(sparse_admittances(sn, np.array([nu]), np.array([negative])))


def driving_points(sn: ScanNetwork, nu: FloatArray, at: IntArray) -> tuple[ComplexArray, ComplexArray]:
    """(Z, dZ/dnu) in p.u. at nu[j] of the open node at place ``at[j]`` (positive sequence),
    from one factorization a point: with z = Y^-1 e_k and w = Y^-T e_k (z itself where Y
    is symmetric), Z_kk = z_k and dZ_kk/dnu = -w^T (dY/dnu) z (``_quadratic``); SPARSE_CHUNK
    points at a time, so that their solutions stay in cache for the sums."""
    if len(nu) > SPARSE_CHUNK:
        parts = [
            driving_points(sn, nu[k : k + SPARSE_CHUNK], at[k : k + SPARSE_CHUNK])
            for k in range(0, len(nu), SPARSE_CHUNK)
        ]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
    m, points = len(sn.open_nodes), np.arange(len(nu))
    if m <= DENSE_MAX:
        unit = np.zeros((len(nu), m, 1), dtype=complex)
        unit[points, at, 0] = 1.0
        y = admittance_stack(sn, nu)
        z = np.linalg.solve(y, unit)[:, :, 0]
        w = z if sn.symmetric else np.linalg.solve(np.swapaxes(y, 1, 2), unit)[:, :, 0]
    elif sn.symmetric:
        z = w = _eliminated(sn, nu, at)
    else:
        z, w = _pivoted(sn, nu, at)
    return z[points, at], -_quadratic(sn, nu, w, z)


ELIMINATION_ENTRIES = 4_000_000  # factor entries held at once (64 MB complex): the points a batch


def _eliminated(sn: ScanNetwork, nu: FloatArray, at: IntArray) -> ComplexArray:
    """(points, open): z = Y^-1 e_k at each point, Y symmetric, the points factored together
    (``ScanNetwork.dissection``; the entries summed straight into the lower triangle, one
    column a point, as the factorization takes them), as many at once as ELIMINATION_ENTRIES
    allows; those whose elimination without pivoting is not stable by SuperLU's pivoted LU
    instead."""
    place, assembly, plan = sn.dissection
    batch = max(1, ELIMINATION_ENTRIES // plan.n_slots)
    if len(nu) > batch:
        return np.vstack([_eliminated(sn, nu[k : k + batch], at[k : k + batch]) for k in range(0, len(nu), batch)])
    parts = sn.assembler.branches(nu[:, None])
    values = np.vstack([parts.yff.T, parts.yft.T, parts.ytf.T, parts.ytt.T, shunts(sn, nu).T])
    factors = plan.factor(assembly @ values)
    rhs = np.zeros((len(place), len(nu)), dtype=complex)
    rhs[place[at], np.arange(len(nu))] = 1.0
    z = np.ascontiguousarray(plan.solve(factors, rhs)[place].T)
    unstable = np.flatnonzero(~factors.stable)
    if len(unstable):
        z[unstable] = _pivoted(sn, nu[unstable], at[unstable])[0]
    return z


def _pivoted(sn: ScanNetwork, nu: FloatArray, at: IntArray) -> tuple[ComplexArray, ComplexArray]:
    """(points, open) each: z = Y^-1 e_k and w = Y^-T e_k at each point by SuperLU, one
    point at a time on the pattern in its fill-reducing order (``ScanNetwork.fill_order``)."""
    m = len(sn.open_nodes)
    place, pattern = sn.fill_order
    z, w = np.empty((len(nu), m), dtype=complex), np.empty((len(nu), m), dtype=complex)
    for j, matrix in enumerate(sparse_admittances(sn, nu, pattern=pattern, reused=True)):
        lu = scipy.sparse.linalg.splu(matrix, permc_spec="NATURAL")  # already in fill order
        rhs = np.zeros(m, dtype=complex)
        rhs[place[at[j]]] = 1.0
        z[j] = lu.solve(rhs)[place]
        # Y^T's solve from the same factors (scipy's stubs leave out its trans argument)
        w[j] = z[j] if sn.symmetric else lu.solve(rhs, trans="T")[place]  # type: ignore[call-overload]
    return z, w


def _quadratic(sn: ScanNetwork, nu: FloatArray, w: ComplexArray, z: ComplexArray) -> ComplexArray:
    """w^T (dY/dnu) z at each nu, summed element by element of their laws' d/dnu (no matrix
    of dY/dnu is formed): each branch's two-port between its ends, each node's elements to
    ground. A shorted end reads a zero appended to w and z (place -1), so every branch
    takes part; where Y is symmetric (w is z) the ends are gathered once."""
    br, position = sn.net.branches, sn.position
    parts = sn.assembler.branches(nu[:, None], derivative=True)
    total = np.einsum("pn,pn,pn->p", w, shunt_derivatives(sn, nu)[:, sn.open_nodes], z)
    zero = np.zeros((len(nu), 1), dtype=complex)
    z_ends = np.hstack([z, zero])
    z_f, z_t = z_ends[:, position[br.f]], z_ends[:, position[br.t]]
    w_f, w_t = (z_f, z_t) if w is z else (np.hstack([w, zero])[:, position[end]] for end in (br.f, br.t))
    branches = w_f * (parts.yff * z_f + parts.yft * z_t) + w_t * (parts.ytf * z_f + parts.ytt * z_t)
    return np.asarray(total + np.sum(branches, axis=1), dtype=complex)
