"""Stamping elements on named nodes: closed forms of small linear circuits."""

from __future__ import annotations

import numpy as np
import pytest

from mgflow.unbalanced import network, newton
from mgflow.unbalanced.network import Nodes, Stamp
from mgflow.unbalanced.newton import GROUND


def _series(y_s: np.ndarray) -> np.ndarray:
    """The primitive of a series element of admittance matrix y_s between two terminals."""
    return np.block([[y_s, -y_s], [-y_s, y_s]])


def test_nodes_are_named_once_and_the_earth_is_no_node() -> None:
    nodes = Nodes()
    assert nodes.nodes("650", [1, 2, 3]) == [0, 1, 2]
    assert nodes.nodes("650", [3, 0]) == [2, GROUND]
    assert nodes.names == ["650.1", "650.2", "650.3"]


def test_divider_of_a_source_and_a_load_on_one_phase() -> None:
    """A Vsource (EMF behind Zs, second terminal earthed) feeding Zl on phase 1 through a
    three-phase line with mutual impedance: V = E Zl / (Zs + Zline_aa + Zl) on phase 1, and the
    unloaded phases 2, 3 of the far bus carry the mutual drop's zero current: their voltage
    is the source's."""
    nodes = Nodes()
    e = 7200.0 * np.exp(-2j * np.pi / 3 * np.arange(3))
    z_s, z_l = 0.2 + 1.5j, 40.0 + 10.0j
    z_line = np.full((3, 3), 0.1 + 0.4j) + np.diag([0.3 + 0.6j] * 3)
    src = Stamp(_series(np.eye(3) / z_s), tuple(nodes.nodes("src", [1, 2, 3]) + [GROUND] * 3), np.r_[e, 0, 0, 0])
    line = Stamp(_series(np.linalg.inv(z_line)), tuple(nodes.nodes("src", [1, 2, 3]) + nodes.nodes("far", [1, 2, 3])))
    load = Stamp(np.array([[1 / z_l, -1 / z_l], [-1 / z_l, 1 / z_l]]), (nodes.node("far", 1), GROUND))
    n = len(nodes.names)
    eq = network.equations([src, line, load], [], n, np.full(n, 7200.0), 1e6)
    sol = newton.solve(eq, np.zeros(n, dtype=complex), 1e-12, 3)
    v = dict(zip(nodes.names, sol.v, strict=True))
    current = e[0] / (z_s + z_line[0, 0] + z_l)
    assert v["far.1"] == pytest.approx(current * z_l, rel=1e-12)
    # the far phases 2, 3 see the source's EMF less the mutual drop of phase 1's current
    assert v["far.2"] == pytest.approx(e[1] - z_line[1, 0] * current, rel=1e-12)
    assert v["src.2"] == pytest.approx(e[1], rel=1e-12)


def test_a_stamp_of_the_wrong_shape_is_refused() -> None:
    with pytest.raises(ValueError, match="shape"):
        Stamp(np.eye(2), (0, 1, 2))
