"""What the executors of independent tasks share: a local worker that ends with its parent,
and a Dask client that connects within a bounded time or says why not."""

from __future__ import annotations

import os
import re
import threading
import time
from typing import Any

from mgflow.errors import CaseError, EnvironmentFaultError

_ADDRESS = re.compile(r"(tcp|tls|ucx)://[^\s/:]+:\d{1,5}")
CONNECT_S = 15.0  # the longest wait for a scheduler's answer
WORKERS_S = 15.0  # the longest wait for a scheduler's first worker (a cluster may be starting)
HANDSHAKE_GRACE_S = 5.0  # past CONNECT_S, how long Dask's own timeout error is waited for


def check_scheduler_address(address: str) -> None:
    if not _ADDRESS.fullmatch(address):
        raise CaseError(f"--scheduler: expected tcp://host:port (a Dask scheduler's address), got {address!r}")


def exit_with_parent(parent_pid: int) -> None:
    """A worker whose parent was killed (SIGKILL leaves no chance to stop the pool) would
    otherwise wait on its queue for ever: it ends within a second of the parent."""
    while os.getppid() == parent_pid:
        time.sleep(1.0)
    os._exit(1)


def connect(client_class: Any, scheduler: str) -> Any:
    """A Dask client, or an EnvironmentFaultError within CONNECT_S: Dask's own timeout
    does not bound the handshake, and a port served by something else (an HTTP server)
    would hang it for ever."""
    outcome: dict[str, Any] = {}

    def attempt() -> None:
        try:
            outcome["client"] = client_class(scheduler, timeout=f"{CONNECT_S:g}s")
        except Exception as exc:  # whatever the connection raised is reported, not re-raised in a thread
            outcome["error"] = exc

    thread = threading.Thread(target=attempt, daemon=True)
    thread.start()
    bound_s = CONNECT_S + HANDSHAKE_GRACE_S
    thread.join(bound_s)
    if "client" in outcome:
        return _with_workers(outcome["client"], scheduler)
    reason = str(outcome["error"]) if "error" in outcome else f"no Dask handshake within {bound_s:g} s"
    raise EnvironmentFaultError(f"cannot reach the Dask scheduler at {scheduler}: {reason}")


def _with_workers(client: Any, scheduler: str) -> Any:
    """The client once its scheduler has a worker: without one, every task would wait for
    ever (or a scatter time out with a bare TimeoutError)."""
    try:
        client.wait_for_workers(1, timeout=WORKERS_S)
    except TimeoutError:
        client.close()
        raise EnvironmentFaultError(
            f"the Dask scheduler at {scheduler} has no workers (none joined within {WORKERS_S:g} s): start one "
            f"(dask worker {scheduler}) or run without --scheduler"
        ) from None
    return client
