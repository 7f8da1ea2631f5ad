"""What a long step says on stderr while it runs: one line when stderr is a file or a pipe,
the same line with a spinner and the seconds elapsed on a terminal, ended by how long it took."""

from __future__ import annotations

import sys
import threading
import time
from typing import TextIO

SPINNER = "|/-\\"
TICK_S = 0.2


class Progress:
    """``start`` writes ``message``; on a terminal a spinner turns after it until ``stop``,
    which ends the line with the time taken. Nothing is written unless ``start`` is called."""

    def __init__(self, message: str, stream: TextIO | None = None) -> None:
        self.message = message
        self.stream = stream if stream is not None else sys.stderr
        self.started_at: float | None = None
        self._done = threading.Event()
        self._spinner: threading.Thread | None = None

    @property
    def terminal(self) -> bool:
        isatty = getattr(self.stream, "isatty", None)
        return bool(isatty is not None and isatty())

    def start(self) -> None:
        self.started_at = time.perf_counter()
        if not self.terminal:
            self._write(self.message + "\n")
            return
        self._spinner = threading.Thread(target=self._spin, daemon=True)
        self._spinner.start()

    def stop(self) -> None:
        if self.started_at is None or self._spinner is None:
            return
        self._done.set()
        self._spinner.join()
        self._write(f"\r{self.message}: {time.perf_counter() - self.started_at:.0f} s\x1b[K\n")

    def _spin(self) -> None:
        turn = 0
        while not self._done.wait(0.0 if turn == 0 else TICK_S):
            assert self.started_at is not None
            elapsed = time.perf_counter() - self.started_at
            self._write(f"\r{self.message} {SPINNER[turn % len(SPINNER)]} {elapsed:.0f} s\x1b[K")
            turn += 1

    def _write(self, text: str) -> None:
        _write(self.stream, text)


def notice(message: str, stream: TextIO | None = None) -> None:
    """One line on stderr."""
    _write(stream if stream is not None else sys.stderr, message + "\n")


def _write(stream: TextIO, text: str) -> None:
    try:
        stream.write(text)
        stream.flush()
    except OSError:
        pass  # a notice on a closed or full stderr is not worth failing the run for
