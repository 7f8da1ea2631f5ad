"""The pq source (``kind: pq``, a grid-feeding inverter): injects p_kw and q_kvar at any
voltage; in the time domain a current source following conj(S / V) with a lag."""

from __future__ import annotations

from typing import Any

from mgflow.kinds.source_base import SourceKind


def injection(p_pu: Any, q_pu: Any) -> tuple[Any, Any]:
    return p_pu, q_pu


KIND = SourceKind(
    "pq", "injects fixed P and Q", ("p_kw", "q_kvar", "time_constant_s"), ("p_kw", "q_kvar"), False, False, injection
)
