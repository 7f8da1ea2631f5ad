"""What every grid-forming unit kind (``dgs[].control``) has, face by face.

A unit kind is its active-power law, P of one unknown of the power flow (``variable``: nu,
the network's frequency, for droop; delta_m, the angle of the frequency-restoration bus, for
hierarchical), with one written derivative; the reactive-power law, Q of |V| and the
restoration's u_v, is every unit's (thesis eq. 2.31 / 2.41). Both are plain arithmetic, so
the power flow (numpy) and the EOPF (CasADi) evaluate the same functions; Newton's share of
the Jacobian is the written derivatives (checked against central differences of the laws in
tests/test_kinds.py).

Its time-domain faces (``mgflow.dynamics.builder``) are its outer control, on the grid-forming
inverter every unit shares (power filter, voltage and current loops, LC filter; Pogaku et al.
2007): ``frequency``, the frequency its angle turns at, from the filtered P and the
secondary's frequency-restoration output u_w; ``voltage_reference``, the voltage its loops
hold, from the filtered Q and its voltage controller's output u_v. Its equilibrium is the
inverter's at the power flow's solution (``mgflow.dynamics.operating_point``), where these
laws give the power flow's frequency and voltage because they are its P and Q laws solved
for them: a control with states of its own would add them there.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from mgflow.case.keys import Key

NU, DELTA_M = "nu", "delta_m"  # the unknowns a unit's P law reads


@dataclass(frozen=True)
class UnitKind:
    name: str  # its dgs[].control
    code: int  # its value in network.Units.control
    doc: str
    keys: tuple[Key, ...]  # keys only this control reads (the dgs table's others are every unit's)
    variable: str  # NU or DELTA_M
    # P from (variable, its reference, p_set, gain) and dP/d(variable); the gain is the
    # kind's (``gain``): p.u. power per p.u. frequency or per radian.
    p_law: Callable[[Any, Any, Any, Any], Any]
    p_derivative: Callable[[Any, Any, Any, Any], Any]
    gain: Callable[[Any, float, float, float], Any]  # from (kp rad/s/W, omega* rad/s, ki_w, S_base VA)
    studies: frozenset[str]  # the studies that take it (mgflow.kinds.line_models' names)
    # The time domain's frequency (p.u.) from (filtered P, p_set, droop slope mp, all p.u.;
    # u_w rad/s, omega* rad/s)
    frequency: Callable[[Any, Any, Any, Any, float], Any]
    # Its voltage reference (p.u.) from (filtered Q, v_set, q_set, droop slope nq; its voltage
    # controller's u_v, None where none drives it)
    voltage_reference: Callable[[Any, Any, Any, Any, Any], Any]

    @property
    def restored(self) -> bool:
        """Its P reads the secondary control's angle (delta_m): it needs the case's secondary
        section, and its island the secondary's frequency bus."""
        return self.variable == DELTA_M


def q_law(v_pu: Any, v_set_pu: Any, u_v_pu: Any, q_set_pu: Any, g_q: Any) -> Any:
    """Thesis eq. 2.31 / 2.41: Q = q_set + (V* - |V| + u_v) V_base / kq (u_v = 0 for droop)."""
    return q_set_pu + g_q * (v_set_pu - v_pu + u_v_pu)


def q_derivative(g_q: Any) -> tuple[Any, Any]:
    """(dQ/d|V|, dQ/du_v) of ``q_law``."""
    return -g_q, g_q
