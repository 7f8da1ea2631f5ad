"""Two processes that want the same period map compile it once: the second waits for the
first's library and loads it (a test run's workers, or two runs of one case)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

PROGRAM = textwrap.dedent(
    """
    import casadi as ca
    from mgflow.periodic.compiled import compile_functions

    x = ca.SX.sym("x", 3)
    f = ca.Function("lock_probe", [x], [ca.sin(x) * 2.0 + x**3])
    loaded, _, _ = compile_functions([f])
    print(float(loaded["lock_probe"]([0.1, 0.2, 0.3])[2]))
    """
)


def test_two_processes_wanting_one_library_run_the_compiler_once(tmp_path):
    log = tmp_path / "compiler.log"
    wrapper = tmp_path / "cc"
    # a compiler that says each time it runs and takes long enough for the two to overlap
    wrapper.write_text(f'#!/bin/sh\necho run >> "{log}"\nsleep 1\nexec gcc "$@"\n')
    wrapper.chmod(0o755)
    env = {**os.environ, "CC": str(wrapper), "MGFLOW_CACHE_DIR": str(tmp_path / "cache")}
    runs = [
        subprocess.Popen([sys.executable, "-c", PROGRAM], env=env, stdout=subprocess.PIPE, text=True) for _ in range(2)
    ]
    # a guard against a hang, not a bound on the time: on a loaded machine two imports of casadi
    # and a compile take minutes
    outputs = [run.communicate(timeout=900)[0] for run in runs]
    assert [run.returncode for run in runs] == [0, 0]
    expected = 2.0 * __import__("math").sin(0.3) + 0.3**3
    assert all(abs(float(out) - expected) <= 1e-15 for out in outputs)
    assert log.read_text().splitlines() == ["run"]
