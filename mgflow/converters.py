"""The converters of a case as the periodic steady state and the harmonic scan read them:
which units switch, their DC link, the common carrier and the integration step."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mgflow import devices
from mgflow.case.model import Case
from mgflow.case.schema import AVERAGED_M_F, DGS
from mgflow.errors import CaseError
from mgflow.network import Network

DEFAULT_STEPS_PER_CARRIER = int(DGS.child("converter").child("steps_per_carrier").default)  # type: ignore[call-overload]


@dataclass(frozen=True)
class Bridges:
    """The bridges of a case's units and the carrier that clocks the switched ones."""

    switched: tuple[bool, ...]  # per unit: its legs commute
    half_dc_pu: tuple[float, ...]  # per unit: v_dc / 2 in p.u. of its phase peak (inf: no DC link given)
    v_dc_v: tuple[float, ...]
    m_f: int  # carrier periods per fundamental period
    steps_per_carrier: int
    period_s: float
    carrier_offset: tuple[float, ...] = ()  # per unit: its carrier's phase, in carrier periods [0, 1)

    @property
    def carrier_s(self) -> float:
        return self.period_s / self.m_f

    @property
    def any_switched(self) -> bool:
        return any(self.switched)

    @property
    def switched_offsets_s(self) -> list[float]:
        """Each switched unit's sampling instant within a carrier period, s."""
        offsets = self.carrier_offset or (0.0,) * len(self.switched)
        return [o * self.carrier_s for o, s in zip(offsets, self.switched, strict=True) if s]

    @property
    def interleaved(self) -> bool:
        return any(o > 0.0 for o in self.switched_offsets_s)


def read_bridges(case: Case, net: Network) -> Bridges:
    """Every unit's bridge; the switched ones share one carrier, an integer multiple of f*."""
    f_nom = net.omega_nom_rad_s / (2.0 * math.pi)
    switched, half_dc, v_dc, offsets = [], [], [], []
    carriers: dict[int, str] = {}
    steps: list[int] = []
    for u, dg in enumerate(case.dgs):
        conv = dg.get("converter")
        if conv is None:
            switched.append(False)
            half_dc.append(math.inf)
            v_dc.append(math.inf)
            offsets.append(0.0)
            continue
        dg_id = str(dg["id"])
        switched.append(conv["model"] == "switched")
        v_dc.append(float(conv["v_dc_v"]))
        offsets.append(float(conv["carrier_phase_deg"]) / 360.0 % 1.0)
        half_dc.append(float(devices.half_dc_pu(conv["v_dc_v"], net.units.v_base_v[u])))
        carriers[carrier_ratio(case, dg_id, conv, f_nom)] = dg_id
        steps.append(_integer(case, dg_id, "steps_per_carrier", float(conv["steps_per_carrier"])))
    if len(carriers) > 1:
        named = ", ".join(f"{unit}: m_f {m}" for m, unit in sorted(carriers.items()))
        raise CaseError(
            f"the converters of a case share one carrier in this version ({named})",
            case.source,
            "dgs",
            None,
            "converter",
        )
    return Bridges(
        switched=tuple(switched),
        half_dc_pu=tuple(half_dc),
        v_dc_v=tuple(v_dc),
        m_f=next(iter(carriers), AVERAGED_M_F),
        steps_per_carrier=max(steps, default=DEFAULT_STEPS_PER_CARRIER),
        period_s=1.0 / f_nom,
        carrier_offset=tuple(offsets),
    )


def check_modulation(case: Case, bridges: Bridges, reference_pu: np.ndarray) -> None:
    """Refuse a switched bridge asked for more than v_dc / 2 (|m| > 1) at the operating point;
    reference_pu: alpha, beta of each switched unit's reference, in the order of the units."""
    switched = [u for u, s in enumerate(bridges.switched) if s]
    for k, u in enumerate(switched):
        check_modulation_index(case, bridges, u, float(np.hypot(*reference_pu[2 * k : 2 * k + 2])))


def check_modulation_index(case: Case, bridges: Bridges, u: int, bridge_pu: float) -> float:
    """The modulation index |m| of unit u's bridge asked for bridge_pu (p.u. of its phase
    peak), refused above 1: the rule of ``mgflow pss`` and ``mgflow scan --harmonics`` both."""
    index = bridge_pu / bridges.half_dc_pu[u]
    if index > 1.0:
        needed = bridges.v_dc_v[u] * index
        raise CaseError(
            f"overmodulation: the unit's modulation index is {index:.3f} at the power-flow point; "
            f"sine-triangle PWM needs |m| <= 1, i.e. v_dc_v >= {math.ceil(needed)} V",
            case.source,
            "dgs",
            str(case.dgs[u]["id"]),
            "converter.v_dc_v",
        )
    return index


def carrier_ratio(case: Case, dg_id: str, conv: dict[str, object], f_nom_hz: float) -> int:
    m_f, f_c = conv.get("m_f"), conv.get("f_carrier_hz")
    if (m_f is None) == (f_c is None):
        raise CaseError(
            "give the carrier as m_f or as f_carrier_hz (one of them)", case.source, "dgs", dg_id, "converter"
        )
    if m_f is not None:
        return _integer(case, dg_id, "m_f", float(m_f))  # type: ignore[arg-type]
    ratio = float(f_c) / f_nom_hz  # type: ignore[arg-type]
    if abs(ratio - round(ratio)) > 1e-9 * ratio:
        low, high = math.floor(ratio) * f_nom_hz, math.ceil(ratio) * f_nom_hz
        raise CaseError(
            f"the carrier {float(f_c):g} Hz is not an integer multiple of f* = {f_nom_hz:g} Hz, so the "  # type: ignore[arg-type]
            f"steady state would not repeat every period; the nearest valid carriers are {low:g} Hz and {high:g} Hz",
            case.source,
            "dgs",
            dg_id,
            "converter.f_carrier_hz",
        )
    return round(ratio)


def _integer(case: Case, dg_id: str, key: str, value: float) -> int:
    if value != round(value) or value < 1:
        raise CaseError(f"must be a positive integer, got {value:g}", case.source, "dgs", dg_id, f"converter.{key}")
    return round(value)
