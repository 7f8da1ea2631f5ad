"""The phase-coordinate network: nodes named ``<bus>.<k>`` and the elements stamped on them.

Each element is its primitive admittance matrix over its terminals' conductors (in the order
the element lists them) and the node each conductor lands on; conductor 0 is the earth, not
a node. A source is an element with an internal voltage behind its primitive admittance: its
Norton current is Yprim e, with e its internal voltages on its conductors (zero on the
conductors it shares with the network's side, e.g. a Vsource's grounded second terminal).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from mgflow.unbalanced.newton import GROUND, LoadGroup, PhaseEquations

EARTH = 0  # the conductor number OpenDSS gives the earth: ``bus.1.0`` grounds a winding's end


@dataclass
class Nodes:
    """Node indices in the order the nodes are first named."""

    names: list[str] = field(default_factory=list)
    index: dict[str, int] = field(default_factory=dict)
    bus_of: list[str] = field(default_factory=list)
    conductor_of: list[int] = field(default_factory=list)
    _at: dict[tuple[str, int], int] = field(default_factory=dict)  # (bus, conductor): its name unbuilt

    def node(self, bus: str, conductor: int) -> int:
        if conductor == EARTH:
            return GROUND
        found = self._at.get((bus, conductor))
        if found is None:
            name = f"{bus}.{conductor}"
            found = self._at[bus, conductor] = self.index[name] = len(self.names)
            self.names.append(name)
            self.bus_of.append(bus)
            self.conductor_of.append(conductor)
        return found

    def nodes(self, bus: str, conductors: Sequence[int]) -> list[int]:
        return [self.node(bus, k) for k in conductors]


@dataclass(frozen=True)
class Stamp:
    """An element's primitive admittance (siemens) and the node of each of its conductors."""

    yprim_s: np.ndarray
    nodes: tuple[int, ...]
    emf_v: np.ndarray | None = None  # a source's internal voltage on each conductor

    def __post_init__(self) -> None:
        m = len(self.nodes)
        if self.yprim_s.shape != (m, m):
            raise ValueError(f"a primitive admittance of shape {self.yprim_s.shape} on {m} conductors")
        if self.emf_v is not None and self.emf_v.shape != (m,):
            raise ValueError(f"an internal voltage of shape {self.emf_v.shape} on {m} conductors")


def _entries(on: Sequence[Sequence[int]]) -> tuple[np.ndarray, np.ndarray]:
    """The (row, column) nodes of every primitive's entries on the nodes ``on``, row by row,
    primitives in turn (so duplicates sum in the order they always did), their nodes found in
    one gather instead of a repeat and a tile per primitive."""
    size = np.fromiter((len(t) for t in on), dtype=np.int64, count=len(on))
    nodes = np.fromiter(itertools.chain.from_iterable(on), dtype=np.int64, count=int(size.sum()))
    entries = size * size
    first_node = np.repeat(np.cumsum(size) - size, entries)
    local = np.arange(int(entries.sum())) - np.repeat(np.cumsum(entries) - entries, entries)
    width = np.repeat(size, entries)
    return nodes[first_node + local // width], nodes[first_node + local % width]


def admittance(stamps: Iterable[Stamp], n_node: int) -> sp.csr_array:
    """Y = sum of the primitives, earth rows and columns dropped (duplicates summed)."""
    stamps = list(stamps)
    if not stamps:
        return sp.csr_array((n_node, n_node), dtype=complex)
    r, c = _entries([s.nodes for s in stamps])
    x = np.concatenate([s.yprim_s.ravel() for s in stamps]).astype(complex)
    keep = (r != GROUND) & (c != GROUND)
    return sp.csr_array((x[keep], (r[keep], c[keep])), shape=(n_node, n_node))


@dataclass(frozen=True)
class Assembly:
    """Where each entry of primitives on fixed nodes lands in Y (CSR): Y at another frequency
    (an island's Newton) is refilled by one sum per entry instead of being built anew."""

    indptr: np.ndarray
    indices: np.ndarray
    slot: np.ndarray  # the kept entries' places in Y's data
    keep: np.ndarray  # the entries off the earth, in stamps' row-by-row order
    n_node: int

    def matrix(self, yprims: Sequence[np.ndarray]) -> sp.csr_array:
        x = np.concatenate([y.ravel() for y in yprims])[self.keep]
        size = self.indices.size
        data = np.bincount(self.slot, x.real, size) + 1j * np.bincount(self.slot, x.imag, size)
        return sp.csr_array((data, self.indices, self.indptr), shape=(self.n_node, self.n_node))


def assembly(on: Sequence[Sequence[int]], n_node: int) -> Assembly:
    """The assembly of primitives on the nodes ``on`` (one tuple a stamp)."""
    rows, cols = _entries(on)
    keep = (rows != GROUND) & (cols != GROUND)
    linear = rows[keep] * n_node + cols[keep]
    unique, slot = np.unique(linear, return_inverse=True)
    indptr = np.searchsorted(unique // n_node, np.arange(n_node + 1)).astype(np.int32)
    return Assembly(indptr, (unique % n_node).astype(np.int32), slot, keep, n_node)


def norton_currents(stamps: Iterable[Stamp], n_node: int) -> np.ndarray:
    """The sources' Norton currents Yprim e into the nodes, A."""
    current = np.zeros(n_node, dtype=complex)
    for stamp in stamps:
        if stamp.emf_v is None:
            continue
        nodes = np.asarray(stamp.nodes, dtype=np.int64)
        injected = stamp.yprim_s @ stamp.emf_v
        on = nodes != GROUND
        np.add.at(current, nodes[on], injected[on])
    return current


def equations(
    stamps: Sequence[Stamp],
    loads: Sequence[LoadGroup],
    n_node: int,
    v_base_v: np.ndarray,
    s_base_va: float,
) -> PhaseEquations:
    return PhaseEquations(
        admittance(stamps, n_node), norton_currents(stamps, n_node), v_base_v, s_base_va, tuple(loads)
    )
