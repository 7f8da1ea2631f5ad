"""The methods of ``mgflow pss --method``: how Newton's transition matrix is obtained
(thesis ch. 2.1), each a small module on one period map, one integrator and one executor."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from mgflow.network import FloatArray
from mgflow.periodic.methods import ad, at, bf, dee, end, fd, nd, nk
from mgflow.periodic.methods.base import Machinery, SpectrumOf, multipliers_of, no_spectrum, spectrum_of_phi
from mgflow.periodic.shooting import NewtonReport


def _as_is(m: Machinery) -> Machinery:
    return m


@dataclass(frozen=True)
class Method:
    name: str
    title: str
    solve: Callable[[Machinery, FloatArray, float, int], NewtonReport]
    # (machinery, the converged report, how many) -> the orbit's Floquet multipliers
    spectrum: SpectrumOf
    # the compiled functions it calls besides the period map's (compiled on first use)
    needs: tuple[str, ...] = ()
    # what it reads of the case before its first iterate (end: the half-wave symmetry)
    setup: Callable[[Machinery], Machinery] = _as_is


def _all_of(transition: Callable[[Machinery, FloatArray], FloatArray]) -> SpectrumOf:
    return spectrum_of_phi(lambda m, x, phi: multipliers_of(transition(m, x) if phi is None else phi))


METHODS = {
    method.name: method
    for method in (
        Method("newton-krylov", "Newton-Krylov (GMRES on Phi v)", nk.solve, nk.spectrum),
        Method(
            "at",
            "Aprille & Trick (step Jacobians' product)",
            at.solve,
            _all_of(at.transition),
            ("carrier", "carrier_exact"),
        ),
        Method("nd", "numerical differentiation", nd.solve, _all_of(nd.transition)),
        Method("ad", "direct approximation (linearised system)", ad.solve, _all_of(ad.transition)),
        Method(
            "end",
            "enhanced numerical differentiation (half wave)",
            end.solve,
            spectrum_of_phi(end.multipliers),
            ("half_period",),
            end.setup,
        ),
        Method("dee", "discrete exponential expansion", dee.solve, _all_of(dee.transition), ("carrier", "carrier_dee")),
        Method("fd", "finite differences (all carriers at once)", fd.solve, no_spectrum, ("carrier", "carrier_exact")),
        Method("bf", "brute force", bf.solve, no_spectrum),
    )
}
