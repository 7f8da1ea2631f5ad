"""OpenDSS (through dss-python) as the second implementation of the phase-element Yprims.

A helper for tests/test_phase_*.py: builds a tiny circuit from OpenDSS commands, builds its Y
matrix (at another frequency where asked: ``Set Frequency=`` invalidates every Yprim and the
next Y build recomputes them there) and returns the named element's Yprim.
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
from collections.abc import Sequence

import numpy as np
import pytest

dss_module = pytest.importorskip("dss")
# A harmonics solution saves the snapshot's voltages to a file in the data path: one per process
_DATA_PATH = tempfile.mkdtemp(prefix="phase_dss_")
atexit.register(shutil.rmtree, _DATA_PATH, ignore_errors=True)


def opendss_yprim(
    commands: Sequence[str], element: str, f_hz: float | None = None, harmonic: float | None = None
) -> np.ndarray:
    """The Yprim (complex, S) OpenDSS computes for ``element`` after ``commands``, at ``f_hz``, or
    after a harmonics solution at ``harmonic`` times the base frequency (after a snapshot)."""
    engine = dss_module.DSS
    engine.AllowForms = False
    engine.DataPath = _DATA_PATH
    text = engine.Text
    text.Command = "clear"
    # it outlives a clear (so does the earth model, which needs a circuit: geometry tests set theirs)
    text.Command = "set defaultbasefrequency=60"
    for command in commands:
        text.Command = command
    solution = engine.ActiveCircuit.Solution
    if harmonic is not None:
        text.Command = "solve"
        text.Command = f"solve mode=harmonics harmonics=[{harmonic!r}]"
    else:
        if f_hz is not None:
            text.Command = f"set frequency={f_hz!r}"
        solution.BuildYMatrix(1, 0)  # 1: the whole system Y, every Yprim recomputed where invalid
    engine.ActiveCircuit.SetActiveElement(element)
    flat = np.asarray(engine.ActiveCircuit.ActiveCktElement.Yprim, dtype=float)
    y = flat[0::2] + 1j * flat[1::2]
    n = round(np.sqrt(y.size))
    assert n * n == y.size, f"{element}: no Yprim ({flat.size} values)"
    return y.reshape(n, n).T  # OpenDSS's matrices are stored by columns


def rel_diff(mine: np.ndarray, theirs: np.ndarray) -> float:
    """||mine - theirs|| / ||theirs|| (Frobenius)."""
    assert mine.shape == theirs.shape, (mine.shape, theirs.shape)
    return float(np.linalg.norm(mine - theirs) / np.linalg.norm(theirs))


def central_difference(fun, f_hz: float, step_hz: float) -> np.ndarray:  # type: ignore[no-untyped-def]
    """(fun(f + h) - fun(f - h)) / 2h."""
    return (fun(f_hz + step_hz) - fun(f_hz - step_hz)) / (2.0 * step_hz)


def dss_matrix(m: np.ndarray) -> str:
    """A matrix as OpenDSS reads it: lower triangle, rows separated by ``|``."""
    n = m.shape[0]
    return "[" + " | ".join(" ".join(repr(float(m[i, j])) for j in range(i + 1)) for i in range(n)) + "]"
