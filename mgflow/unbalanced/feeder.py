"""``mgflow solve FEEDER.dss``: read an OpenDSS script, run its regulators' loop on the phase
power flow, and report."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

from mgflow import defaults
from mgflow.dss import read_dss
from mgflow.unbalanced.from_dss import phase_circuit
from mgflow.unbalanced.regcontrol import solve_regulated
from mgflow.unbalanced.result import UnbalancedResult, build_result


def solve_feeder(path: str | Path, vuf_limit_pct: float = defaults.VUF_LIMIT_PCT) -> UnbalancedResult:
    """The power flow of the circuit an OpenDSS script builds (up to its first Solve)."""
    start = time.perf_counter()
    circuit = read_dss(path)
    read = time.perf_counter()
    regulated = solve_regulated(phase_circuit(circuit))
    notes = [f"{note.where}: {note.text}" for note in circuit.notes] + list(regulated.solution.network.notes)
    switches = frozenset(o.full_name.lower() for o in circuit.of_class("Line") if o.props.get("Switch") is True)
    result = build_result(circuit.name, regulated, circuit.base_frequency_hz, vuf_limit_pct, notes, switches)
    return replace(result, timings_s={"read": read - start, "solve": time.perf_counter() - read})
