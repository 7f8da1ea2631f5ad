"""The methods of ``mgflow pss --method``: how Newton's transition matrix is obtained
(thesis ch. 2.1), each a small module on one period map, one integrator and one executor."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mgflow.network import FloatArray
from mgflow.periodic.methods import ad, at, bf, dee, end, fd, nd, nk
from mgflow.periodic.methods.base import Machinery, multipliers_of
from mgflow.periodic.shooting import NewtonReport


@dataclass(frozen=True)
class Method:
    name: str
    title: str
    solve: Callable[[Machinery, FloatArray, float, int], NewtonReport]
    # every Floquet multiplier at x (from the Phi given, formed near x, else formed there),
    # largest first; None: the method forms no Phi
    multipliers: Callable[[Machinery, FloatArray, FloatArray | None], np.ndarray] | None
    # the compiled functions it calls besides the period map's (compiled on first use)
    needs: tuple[str, ...] = ()


def _all_of(
    transition: Callable[[Machinery, FloatArray], FloatArray],
) -> Callable[[Machinery, FloatArray, FloatArray | None], np.ndarray]:
    return lambda m, x, phi: multipliers_of(transition(m, x) if phi is None else phi)


METHODS = {
    method.name: method
    for method in (
        Method("newton-krylov", "Newton-Krylov (GMRES on Phi v)", nk.solve, None),
        Method(
            "at",
            "Aprille & Trick (step Jacobians' product)",
            at.solve,
            _all_of(at.transition),
            ("carrier", "carrier_exact"),
        ),
        Method("nd", "numerical differentiation", nd.solve, _all_of(nd.transition)),
        Method("ad", "direct approximation (linearised system)", ad.solve, _all_of(ad.transition)),
        Method("end", "enhanced numerical differentiation (half wave)", end.solve, end.multipliers, ("half_period",)),
        Method("dee", "discrete exponential expansion", dee.solve, _all_of(dee.transition), ("carrier", "carrier_dee")),
        Method("fd", "finite differences (all carriers at once)", fd.solve, None, ("carrier", "carrier_exact")),
        Method("bf", "brute force", bf.solve, None),
    )
}
