"""$MGFLOW_COMPILE_OPT=vm: the tests of maps built for a solve or two evaluate them in
CasADi's virtual machine instead of compiling them. No compiler runs, the values are those
of a compiled library to the bit, and a worker process loads the saved function as it loads a
library."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor

import casadi as ca
import numpy as np

from mgflow.periodic import compiled
from mgflow.periodic.tasks import Library, run_calls


def _probe() -> ca.Function:
    """A straight-line function of the period map's kind (products, sums, a sine, a division,
    a fmin), called from an MX graph as the period map calls its steps."""
    x = ca.SX.sym("x", 4)
    y = x
    for k in range(12):
        y = ca.vertcat(
            y[1] * y[2] + 0.3 * y[0], y[2] - y[3] / (1.5 + y[0] ** 2), ca.sin(y[3]) + k * 1e-3, ca.fmin(y[0], y[1])
        )
    step = ca.Function("vm_step", [x], [y])
    z = ca.MX.sym("z", 4)
    return ca.Function("vm_probe", [z], [step(step(z))])


def test_the_vm_runs_no_compiler_and_gives_a_librarys_values_to_the_bit(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("MGFLOW_CACHE_DIR", str(tmp_path))
    points = np.random.default_rng(11).uniform(-2.0, 2.0, size=(4, 50))
    monkeypatch.setenv("MGFLOW_COMPILE_OPT", "-O0")
    library, _, ran = compiled.compile_functions([_probe()])
    assert ran
    monkeypatch.setenv("MGFLOW_COMPILE_OPT", "vm")
    monkeypatch.setenv("CC", str(tmp_path / "no-compiler"))  # a compile would be an EnvironmentFaultError
    vm, paths, made = compiled.compile_functions([_probe()])
    assert made and paths["vm_probe"].suffix == ".casadi" and not list(tmp_path.glob("compiled/*.part"))
    assert np.array_equal(np.asarray(vm["vm_probe"](points)), np.asarray(library["vm_probe"](points)))
    # the same function saved once: a second run names the same file
    assert compiled.compile_functions([_probe()])[1] == paths


def test_a_worker_process_loads_the_vms_function_from_its_file(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("MGFLOW_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("MGFLOW_COMPILE_OPT", "vm")
    vm, paths, _ = compiled.compile_functions([_probe()])
    calls = [(np.array([0.1 * k, -0.4, 0.7, 1.1 - 0.2 * k]),) for k in range(4)]
    with ProcessPoolExecutor(max_workers=1) as pool:
        remote = pool.submit(run_calls, Library("vm_probe", paths["vm_probe"]), calls).result()
    for call, (out,) in zip(calls, remote, strict=True):
        assert np.array_equal(out, np.asarray(vm["vm_probe"](*call)))
