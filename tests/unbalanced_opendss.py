"""OpenDSS (through dss-python) solving a shipped feeder: the truth of tests/test_unbalanced_feeders.py.

The feeder's script runs in OpenDSS up to its first Solve (``dss_opendss.run_until_solve``, on a
copy of its folder with the Windows spellings linked), then OpenDSS solves it with a tight
tolerance; its node voltages, bus bases and transformer taps are read back.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from dss_opendss import engine, run_until_solve, windows_copy


@dataclass(frozen=True)
class OpenDssSolution:
    voltages_v: dict[str, complex]  # node name -> voltage to ground
    base_v: dict[str, float]  # node name -> its bus's base (line to neutral), V
    taps: dict[str, tuple[float, ...]]  # transformer name -> each winding's tap
    iterations: int
    solve_s: float  # OpenDSS's Solve (its Y build, iterations and control loop)
    converged: bool


def _taps(dss: object) -> dict[str, tuple[float, ...]]:
    xf = dss.ActiveCircuit.Transformers  # type: ignore[attr-defined]
    out: dict[str, tuple[float, ...]] = {}
    k = xf.First
    while k > 0:
        taps = []
        for w in range(1, xf.NumWindings + 1):
            xf.Wdg = w
            taps.append(float(xf.Tap))
        out[xf.Name.lower()] = tuple(taps)
        k = xf.Next
    return out


def opendss_solve(script: Path, tmp: Path, extra: tuple[str, ...] = ()) -> OpenDssSolution:
    """OpenDSS's solution of ``script`` at its first Solve, tolerance 1e-12."""
    copy = windows_copy(script.parent, tmp)
    dss = engine()
    run_until_solve(dss, copy / script.name)
    for command in ("set tolerance=1e-12", "set maxiterations=200", "set maxcontroliter=200", *extra):
        dss.Text.Command = command
    start = time.perf_counter()
    dss.ActiveCircuit.Solution.Solve()
    solve_s = time.perf_counter() - start
    circuit = dss.ActiveCircuit
    names = [n.lower() for n in circuit.AllNodeNames]
    flat = np.asarray(circuit.AllBusVolts, dtype=float)
    volts = flat[0::2] + 1j * flat[1::2]
    base: dict[str, float] = {}
    for bus_name in circuit.AllBusNames:
        circuit.SetActiveBus(bus_name)
        for node in circuit.ActiveBus.Nodes:
            base[f"{bus_name.lower()}.{node}"] = float(circuit.ActiveBus.kVBase) * 1000.0
    return OpenDssSolution(
        dict(zip(names, volts.tolist(), strict=True)),
        base,
        _taps(dss),
        int(circuit.Solution.Iterations),
        solve_s,
        bool(circuit.Solution.Converged),
    )


def two_bus_script(element_lines: str) -> str:
    """A 12.47 kV source, a 3 km line to b2 and a 3 MW load there, with ``element_lines`` added:
    the small circuit an element form or a source form is solved in against OpenDSS."""
    return (
        "clear\nnew circuit.g basekv=12.47 pu=1.0 mvasc3=200 mvasc1=210\n"
        "new line.l1 bus1=sourcebus bus2=b2 length=3 units=km\n"
        "new load.l bus1=b2 kw=3000 kvar=1500 kv=12.47 model=1\n"
        f"{element_lines}\nset voltagebases=[12.47]\ncalcvoltagebases\nsolve\n"
    )
