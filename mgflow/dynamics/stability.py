"""The one verdict on small-signal stability that ``modes`` and ``pss`` share.

Both measure how fast the slowest disturbance grows: ``modes`` by the rightmost real part of
the state matrix's eigenvalues, ``pss`` by the rightmost Floquet exponent ln|mu| / T of the
orbit's multipliers (a mode lambda of an averaged model is the multiplier exp(lambda T)). A
rate within MARGINAL_RATE_PER_S of zero either way is *marginal*: such a disturbance changes
by a factor e in more than 1e6 s (11.6 days), on no time scale the model stands for, and its
sign is not the model's to give (a resistance of 1e-9 p.u. in a lossless branch moves a mode by
about that much). The structural modes, which sit at exactly zero (Kirchhoff's law at the
nodes where only inductors meet, the flux of a loop of lossless branches, the secondary
control's angle reference), are removed before the verdict; what is left within the margin is
reported as marginal (exit 0), never as unstable.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

MARGINAL_RATE_PER_S = 1e-6

Verdict = Literal["stable", "marginal", "unstable"]


def verdict(rate_per_s: float, margin_per_s: float = MARGINAL_RATE_PER_S) -> Verdict:
    """stable below -margin, unstable above +margin, marginal between (both ends included)."""
    if rate_per_s < -margin_per_s:
        return "stable"
    return "marginal" if rate_per_s <= margin_per_s else "unstable"


def floquet_rate_per_s(abs_multiplier: float, period_s: float) -> float:
    """The growth rate of a Floquet multiplier of modulus |mu| over a period T: ln|mu| / T."""
    return math.log(abs_multiplier) / period_s if abs_multiplier > 0.0 else -math.inf


def growth(rate_per_s: float) -> str:
    """How long a disturbance growing at this rate takes to grow by a factor e."""
    seconds = 1.0 / rate_per_s
    for unit, size in (("d", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= 2 * size:
            return f"a factor e in {seconds / size:.3g} {unit}"
    return f"a factor e in {seconds:.3g} s"


def growing_multipliers(multipliers: np.ndarray, period_s: float) -> str:
    """Which Floquet multipliers an unstable verdict is about: those whose rate is above
    the margin, by their rank in the table (largest modulus first)."""
    rates = [floquet_rate_per_s(float(abs(mu)), period_s) for mu in multipliers]
    ranks = [k + 1 for k, rate in enumerate(rates) if verdict(rate) == "unstable"]
    shown = ", ".join(f"#{k}" for k in ranks[:10]) + (f" and {len(ranks) - 10} more" if len(ranks) > 10 else "")
    grow = f"{len(ranks)} of the {len(rates)} multipliers computed grow: {shown}"
    return f"ln|mu| / T = {rates[0]:.4g} 1/s, {growth(rates[0])}; {grow}"
