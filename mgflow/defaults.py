"""The defaults the library's studies and the command line share, written once.

A leaf module (it imports nothing), so the command line reads its options' defaults here
without importing the studies: ``mgflow solve`` and ``--help`` stay light.
"""

from __future__ import annotations

from typing import Final

PF_TOL_PU: Final = 1e-8  # max |mismatch| of the power flow (solve, sweep)
PF_MAX_ITER: Final = 30
PF_INIT: Final = "file"  # the buses' start values, flat where absent
# EN 50160: the ten-minute voltage unbalance factor stays below 2 % for 95 % of a week.
VUF_LIMIT_PCT: Final = 2.0
BATCH_WORKERS: Final = 1
SIMULATE_INIT: Final = "pf"
SIMULATE_DT_OUT_S: Final = 1e-3
SIMULATE_RTOL: Final = 1e-8
VALIDATE_T_MAX_S: Final = 120.0
PSS_INIT: Final = "pf"
PSS_TOL_PU: Final = 1e-10  # max |P(x0) - x0|
PSS_MAX_ITER: Final = 20
FLOQUET_COUNT: Final = 10
PSS_METHOD: Final = "newton-krylov"
SCAN_F_MIN_HZ: Final = 10.0
SCAN_F_MAX_HZ: Final = 10_000.0
SCAN_POINTS: Final = 2000
SCAN_UNITS: Final = "passive"
SCAN_BAND_TOLERANCE: Final = 0.05  # a resonance this near a switching band's order is warned of
