"""The pv source (``kind: pv``): injects p_kw and holds |V| at v_pu; its Q is an outcome."""

from __future__ import annotations

from typing import Any

from mgflow.kinds.source_base import SourceKind


def injection(p_pu: Any, q_pu: Any) -> tuple[Any, Any]:
    return p_pu, 0.0


KIND = SourceKind(
    "pv",
    "fixes P and |V|",
    ("p_kw", "v_pu", "q_min_kvar", "q_max_kvar", "p_control"),
    ("p_kw", "v_pu"),
    True,
    False,
    injection,
)
