"""The cyclic garbage collector held off while a feeder is mapped, stamped and solved.

A feeder's build allocates some 10^5 small objects (terminals, tuples, element models) that
form no reference cycles, so reference counting alone frees them; each allocation burst
triggers collections that walk every live object, the read circuit's included. On the
8500-node feeder those passes were a fifth of the time (545 against 433 ms CPU). Pausing the
collector changes no number; a caller's own disabled collector stays disabled.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def collector_paused() -> Iterator[None]:
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()
