"""$MGFLOW_COMPILE_OPT: the tests compile their short runs' period maps at -O0 (a quarter of
the compile); a level is part of the library's hash and changes no value."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from mgflow.errors import EnvironmentFaultError
from mgflow.periodic import compiled


def _probe() -> ca.Function:
    """A straight-line function of the period map's kind (products, sums, a sine, a
    division), whose rounding -O1 could change if it reordered the arithmetic."""
    x = ca.SX.sym("x", 4)
    y = x
    for k in range(12):
        y = ca.vertcat(y[1] * y[2] + 0.3 * y[0], y[2] - y[3] / (1.5 + y[0] ** 2), ca.sin(y[3]) + k * 1e-3, y[0] - y[1])
    return ca.Function("opt_probe", [x], [y])


def test_unset_is_the_default_flags_of_every_earlier_library(monkeypatch) -> None:
    monkeypatch.delenv("MGFLOW_COMPILE_OPT", raising=False)
    assert compiled.compiler_flags() == compiled.FLAGS


def test_each_level_is_its_own_library_with_the_same_values_to_the_bit(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("MGFLOW_CACHE_DIR", str(tmp_path))
    points = np.random.default_rng(7).uniform(-2.0, 2.0, size=(4, 50))
    values, paths = {}, {}
    for level in ("-O0", "-O1"):
        monkeypatch.setenv("MGFLOW_COMPILE_OPT", level)
        loaded, path, ran = compiled.compile_functions([_probe()])
        assert ran
        values[level], paths[level] = np.asarray(loaded["opt_probe"](points)), path["opt_probe"]
    assert paths["-O0"] != paths["-O1"]
    assert np.array_equal(values["-O0"], values["-O1"])
    # and the virtual machine's values, the ones with no compiler at all
    assert np.allclose(values["-O0"], np.asarray(_probe()(points)), rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("level", ["-O9", "O0", "", "-Ofast"])
def test_another_level_is_an_environment_fault_that_names_the_variable(monkeypatch, level) -> None:
    monkeypatch.setenv("MGFLOW_COMPILE_OPT", level)
    with pytest.raises(EnvironmentFaultError, match="MGFLOW_COMPILE_OPT: expected one of -O0, -O1, -O2"):
        compiled.compiler_flags()
