"""Work estimated before it is started. Each cap guards against a typo (a step of 1e-9, an
m_f of 1e6) that would fill the memory or run for days: an estimate above it is refused as
bad input, with the estimate, what made it and the option that raises the cap. The caps
are far above every shipped case's figure (``docs``: the table of caps)."""

from __future__ import annotations

from dataclasses import dataclass

from mgflow.errors import CaseError


@dataclass(frozen=True)
class Cap:
    """A bound on one count of work, raised by ``option``."""

    option: str
    default: int
    unit: str  # what is counted, plural: "points", "output rows"

    def check(
        self,
        estimate: float,
        made_by: str,
        remedy: str,
        cap: int | None = None,
        *,
        file: str | None = None,
        table: str | None = None,
        row: str | None = None,
        key: str | None = None,
    ) -> None:
        """Refuse ``estimate`` above ``cap`` (the default where None): "``made_by`` makes N
        unit, more than OPTION CAP: ``remedy``, or raise OPTION"."""
        limit = self.default if cap is None else cap
        if estimate > limit:
            raise CaseError(
                f"{made_by} makes {_count(estimate)} {self.unit}, more than {self.option} {limit}: {remedy}, "
                f"or raise {self.option}",
                file,
                table,
                row,
                key,
            )


def _count(estimate: float) -> str:
    return f"{estimate:.0f}" if estimate < 1e6 else f"{estimate:.3g}"


SWEEP_POINTS = Cap("--max-points", 100_000, "points")
SIMULATE_ROWS = Cap("--max-rows", 10_000_000, "output rows")
# Every frequency's admittance matrix: (points) x (nodes)^2 complex entries to form and solve.
SCAN_ENTRIES = Cap("--max-entries", 200_000_000, "matrix entries (points x nodes^2)")
# The switched bridges' pieces of one carrier period are unrolled into the period map's C
# code (about 3 kB a step for three units): past a few thousand the build and the
# compiler take minutes.
PSS_CARRIER_STEPS = Cap("--max-carrier-steps", 2_000, "RK4 steps a carrier period")
# A period's RK4 steps times the states each carries: the time of one period map and
# the size of the orbit's record (waveforms.csv).
PSS_STATE_STEPS = Cap("--max-state-steps", 20_000_000, "state-steps a period (RK4 steps x carriers x states)")
PSS_CYCLES = Cap("--max-cycles", 20_000, "periods")
