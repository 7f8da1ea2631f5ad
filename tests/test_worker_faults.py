"""A local worker process of pss --workers that dies is an environment fault (exit 6) with a
message, as a batch's is, not a BrokenProcessPool traceback."""

from __future__ import annotations

import os

import pytest

from mgflow.errors import EnvironmentFaultError
from mgflow.periodic import tasks


def _die(library, calls):
    os._exit(9)


def test_a_killed_worker_of_the_methods_is_an_environment_fault(monkeypatch):
    monkeypatch.setattr(tasks, "run_calls", _die)  # the workers fork after this: they die on their first task
    pool = tasks.LocalProcesses(2)
    try:
        with pytest.raises(EnvironmentFaultError, match="worker process of --workers ended"):
            pool.run(None, [((), ())] * 4)
    finally:
        pool.close()
