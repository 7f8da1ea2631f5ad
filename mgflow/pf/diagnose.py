"""What to say when Newton diverges from the first step: the usual causes are numbers in
the wrong unit (a base voltage in volts, loads in W), which show as a network that
cannot carry its loads, or loads far beyond what the units can give."""

from __future__ import annotations

import numpy as np

from mgflow import elements, kinds
from mgflow.network import Network

# A load times the line impedance it flows through, in p.u.: the voltage drop. Past about
# a quarter the power flow is near its nose; far past it, there is no solution.
DROP_LIMIT_PU = 0.5
IMPEDANCE_RANGE_PU = (1e-5, 10.0)  # line impedances outside this are most likely a wrong base


def implausible(net: Network) -> list[str]:
    """Reasons a case may have no solution, as a user would check them."""
    hints: list[str] = []
    kw = net.s_base_va / 1e3
    br = net.branches
    z = np.abs(br.r_pu + 1j * br.x_pu)
    bases_kv = net.node_v_base_kv[~np.isnan(net.node_v_base_kv)]
    if len(z):
        median = float(np.median(z))
        if not IMPEDANCE_RANGE_PU[0] <= median <= IMPEDANCE_RANGE_PU[1]:
            # a case without a voltage base (MATPOWER's baseKV 0) has its impedances in p.u.
            base = f"{float(np.median(bases_kv)):g} kV and " if len(bases_kv) else ""
            hints.append(
                f"the lines' median impedance is {median:.3g} p.u. on a base of {base}{kw:g} kVA: is base.v_kv "
                "in kV (400 V is 0.4) and base.s_kva in kVA?"
            )
    pl, il = net.power_loads, net.impedance_loads
    load_pu = float(np.sum(np.abs(pl.p_pu + 1j * pl.q_pu)))
    load_pu += float(np.sum(np.hypot(*elements.series_admittance(il.r_pu, il.x_pu, 1.0))))
    if len(z) and load_pu * float(np.median(z)) > DROP_LIMIT_PU:
        hints.append(
            f"the loads, {load_pu * kw:.4g} kVA, through lines of median impedance {float(np.median(z)):.3g} p.u. "
            f"would drop about {load_pu * float(np.median(z)):.2g} p.u. of voltage: more than any network carries "
            "(loads in kW? impedances in ohm?)"
        )
    capacity = net.units.s_max_pu
    stiff = any(kind.fixes_angle for kind in kinds.source_kinds(net.sources.kind))  # a slack carries the rest
    if len(capacity) and not np.isnan(capacity).any() and not stiff:
        total = float(capacity.sum())
        if load_pu > 2.0 * total:
            hints.append(
                f"the loads, {load_pu * kw:.4g} kVA, are {load_pu / total:.1f} times the units' capacity "
                f"{total * kw:.4g} kVA"
            )
    return hints
