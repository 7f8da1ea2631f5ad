"""What every source kind (``sources[].kind``, a source that is not a grid-forming unit) has.

A source kind is what it holds (its node's |V|; its angle and with it the frequency) and what
it injects where it holds nothing (a fixed P, Q): the power flow's node roles and fixed
injections, the EOPF's, and whether the time domain and the scan take it as a voltage source
(``fixes_v``) or as a current source following its power with a lag (``time_constant_s``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class SourceKind:
    name: str  # its sources[].kind
    doc: str
    keys: tuple[str, ...]  # the sources table's keys it reads (the others are errors on its rows)
    required: tuple[str, ...]  # of which these must be given
    fixes_v: bool  # holds its node's |V|: a voltage source in the time domain and the scan
    fixes_angle: bool  # holds its node's angle, and the frequency at omega* (a stiff grid)
    # (P, Q) it injects in the power flow from its p_kw, q_kvar in p.u. (nan where not given)
    injection: Callable[[Any, Any], tuple[Any, Any]]
