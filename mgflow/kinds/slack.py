"""The slack source (``kind: slack``): a stiff grid holding |V|, the angle and omega*; its P
and Q are what the network leaves over."""

from __future__ import annotations

from typing import Any

from mgflow.kinds.source_base import SourceKind


def injection(p_pu: Any, q_pu: Any) -> tuple[Any, Any]:
    """Nothing fixed: its power is an outcome."""
    return 0.0, 0.0


KIND = SourceKind("slack", "fixes |V| and angle", ("v_pu", "angle_deg"), (), True, True, injection)
