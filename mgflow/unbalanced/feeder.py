"""``mgflow solve FEEDER.dss`` (and an unbalanced YAML case): read the circuit, run its
regulators' loop on the phase power flow, and report."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

from mgflow import defaults
from mgflow.unbalanced.circuit import PhaseCircuit
from mgflow.unbalanced.regcontrol import solve_regulated
from mgflow.unbalanced.result import UnbalancedResult, build_result


def read_circuit(path: str | Path) -> tuple[PhaseCircuit, list[str]]:
    """The phase circuit of an OpenDSS script (up to its first Solve) or of an unbalanced YAML
    case, and the reader's notes."""
    if Path(path).suffix.lower() == ".dss":
        from mgflow.dss import read_dss
        from mgflow.unbalanced.from_dss import phase_circuit

        circuit = read_dss(path)
        return phase_circuit(circuit), [f"{note.where}: {note.text}" for note in circuit.notes]
    from mgflow.case.unbalanced import read_unbalanced

    return read_unbalanced(path), []


def solve_feeder(path: str | Path, vuf_limit_pct: float = defaults.VUF_LIMIT_PCT) -> UnbalancedResult:
    """The power flow of the circuit an OpenDSS script builds (up to its first Solve) or an
    unbalanced YAML case describes."""
    start = time.perf_counter()
    circuit, notes = read_circuit(path)
    read = time.perf_counter()
    regulated = solve_regulated(circuit)
    notes += list(regulated.solution.network.notes)
    result = build_result(circuit.name, regulated, circuit.base_frequency_hz, vuf_limit_pct, notes)
    return replace(result, timings_s={"read": read - start, "solve": time.perf_counter() - read})
