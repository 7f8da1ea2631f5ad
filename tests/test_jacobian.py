"""The analytic Jacobian against central finite differences, and quadratic convergence."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import CASES, central_jacobian

import mgflow
from mgflow.network import compile_network
from mgflow.pf.formulation import Formulation

# Each shipped case exercises a set of modes: droop with nu unknown and feeders (lab_3dg,
# droop_12bus), hierarchical with u_v and a pv source (hierarchical_12bus), slack, pv,
# pq, exponential, frequency-dependent and impedance loads, line capacitance and a droop
# unit under a stiff grid (grid_feeder), transformer taps (case14).
CASE_FILES = ["lab_3dg.yaml", "hierarchical_12bus.yaml", "droop_12bus.yaml", "grid_feeder.yaml", "case14.m"]


def _freq_dependent_droop_case():
    case = mgflow.load_case(CASES / "lab_3dg.yaml")
    data = case.to_dict()
    data["loads"][1].update({"alpha": 1.3, "beta": 2.2, "kpf": 1.5, "kqf": -0.8})
    data["buses"][1]["bs_kvar"] = 0.3
    data["lines"][0]["c_uf"] = 50.0
    return mgflow.Case.from_dict(data)


def _mixed_case():
    data = mgflow.load_case(CASES / "hierarchical_12bus.yaml").to_dict()
    data["dgs"][4]["control"] = "droop"
    data["secondary"]["voltage"][2]["dgs"] = ["DG4"]
    return mgflow.Case.from_dict(data)


def _cases():
    yield from ((name, mgflow.load_case(CASES / name)) for name in CASE_FILES)
    yield "droop with frequency-dependent loads and shunts", _freq_dependent_droop_case()
    yield "droop and hierarchical mixed", _mixed_case()


@pytest.mark.parametrize(("label", "case"), list(_cases()), ids=lambda v: v if isinstance(v, str) else "")
def test_jacobian_matches_finite_differences(label, case):
    form = Formulation(compile_network(case))
    state = form.initial_state()
    rng = np.random.default_rng(7)
    # Away from flat start and from the solution, so that every term is exercised.
    state.theta_rad = state.theta_rad + rng.normal(0, 0.05, state.theta_rad.shape)
    state.vm_pu = state.vm_pu * (1 + rng.normal(0, 0.03, state.vm_pu.shape))
    state.nu = 0.997
    state.u_v_pu = rng.normal(0, 0.02, state.u_v_pu.shape)
    x = form.pack(state)
    analytic = form.jacobian(state).toarray()
    assert analytic.shape == (form.layout.size, form.layout.size)
    numeric = central_jacobian(form, state, x)
    scale = np.maximum(1.0, np.abs(analytic).max())
    assert np.max(np.abs(analytic - numeric)) / scale < 1e-7


@pytest.mark.parametrize("name", CASE_FILES)
def test_mismatch_converges_quadratically(name):
    result = mgflow.solve(mgflow.load_case(CASES / name), tol=1e-10)
    history = result.mismatch_history
    # In the quadratic regime e_{k+1} <= C e_k^2 with a modest C (thesis Table 2.7 has
    # C of 2 to 4); a linearly converging iteration breaks any fixed C as e_k shrinks.
    # Steps ending below 1e-12 are at round-off and are left out.
    steps = [(a, b) for a, b in itertools.pairwise(history) if a < 1e-2 and b > 1e-12]
    assert steps, history
    for a, b in steps:
        assert b <= 10.0 * a**2, history
