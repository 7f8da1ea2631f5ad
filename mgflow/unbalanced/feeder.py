"""``mgflow solve FEEDER.dss`` (and an unbalanced YAML case): read the circuit, run its
regulators' loop on the phase power flow, and report."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

from mgflow import defaults
from mgflow.unbalanced.build import NetworkSolution
from mgflow.unbalanced.circuit import PhaseCircuit
from mgflow.unbalanced.island import solve_circuit_island
from mgflow.unbalanced.newton import PhaseSolution
from mgflow.unbalanced.parts import circuit_parts
from mgflow.unbalanced.regcontrol import RegulatedSolution, solve_regulated
from mgflow.unbalanced.result import UnbalancedResult, build_result, merge_results, unit_rows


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


def _island_result(circuit: PhaseCircuit, vuf_limit_pct: float, notes: list[str]) -> UnbalancedResult:
    """A circuit with grid-forming units, solved as an island (its frequency an unknown unless a
    slack or the secondary holds it), reported at its frequency with its units' rows."""
    solved = solve_circuit_island(circuit)
    sol, isl, net = solved.solution, solved.equations, solved.network
    as_network = NetworkSolution(
        net, PhaseSolution(sol.v, sol.iterations, sol.mismatch_pu, sol.history_pu, sol.elapsed_s)
    )
    regulated = RegulatedSolution(as_network, {}, (), 0)
    units = unit_rows(isl.units.ids, [u.terminal.bus for u in circuit.units], sol.v[isl.units.nodes],
                      sol.unit_currents_a, isl.units.v_base_v)  # fmt: skip
    return build_result(
        circuit.name, regulated, net.f_hz, vuf_limit_pct, notes + list(net.notes) + list(isl.notes), units
    )


def _part_result(circuit: PhaseCircuit, vuf_limit_pct: float, notes: list[str]) -> UnbalancedResult:
    if circuit.units:
        return _island_result(circuit, vuf_limit_pct, notes)
    regulated = solve_regulated(circuit)
    notes = notes + list(regulated.solution.network.notes)
    return build_result(circuit.name, regulated, circuit.base_frequency_hz, vuf_limit_pct, notes)


def solve_feeder(path: str | Path, vuf_limit_pct: float = defaults.VUF_LIMIT_PCT) -> UnbalancedResult:
    """The power flow of the circuit an OpenDSS script builds (up to its first Solve) or an
    unbalanced YAML case describes; with grid-forming units, of its island; a circuit of parts no
    branch joins, part by part, each island at its own frequency."""
    start = time.perf_counter()
    circuit, notes = read_circuit(path)
    read = time.perf_counter()
    parts = circuit_parts(circuit)
    if len(parts) == 1:
        result = _part_result(circuit, vuf_limit_pct, notes)
    else:
        results = [_part_result(part, vuf_limit_pct, notes if k == 0 else []) for k, part in enumerate(parts)]
        result = merge_results(circuit.name, results)
    return replace(result, timings_s={"read": read - start, "solve": time.perf_counter() - read})
