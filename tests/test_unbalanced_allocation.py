"""The collector's pause around a feeder's build leaves the collector as the caller had it."""

from __future__ import annotations

import gc

import pytest

from mgflow.unbalanced.allocation import collector_paused


@pytest.mark.parametrize("enabled", [True, False])
def test_the_collector_is_as_the_caller_had_it_after_a_pause_and_after_an_error(enabled: bool) -> None:
    was = gc.isenabled()
    try:
        (gc.enable if enabled else gc.disable)()
        with collector_paused():
            assert not gc.isenabled()
        assert gc.isenabled() is enabled
        with pytest.raises(ZeroDivisionError), collector_paused():
            _ = 1 / 0
        assert gc.isenabled() is enabled
    finally:
        (gc.enable if was else gc.disable)()
