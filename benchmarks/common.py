"""Timing and table helpers shared by the benchmark scripts."""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable


def median_time(fn: Callable[[], object], repeat: int) -> float:
    fn()  # warm caches and imports
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def seconds(value: float) -> str:
    return f"{value * 1e3:.2f} ms" if value < 1 else f"{value:.3f} s"


class Table:
    HEADERS = ("benchmark", "median", "target", "anchor (same run)", "ratio")

    def __init__(self) -> None:
        self.rows: list[tuple[str, str, str, str, str]] = []

    def add(self, name: str, measured: float | str, target: str, anchor: str = "-", ratio: str = "-") -> None:
        shown = seconds(measured) if isinstance(measured, float) else measured
        self.rows.append((name, shown, target, anchor, ratio))
        print(f"  {name}: {shown}", file=sys.stderr)

    def print(self) -> None:
        widths = [max(len(h), *(len(r[i]) for r in self.rows)) for i, h in enumerate(self.HEADERS)]
        print(" | ".join(h.ljust(w) for h, w in zip(self.HEADERS, widths, strict=True)))
        print("-|-".join("-" * w for w in widths))
        for r in self.rows:
            print(" | ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)))
