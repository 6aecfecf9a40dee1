"""A live progress line on a terminal (rich), and nothing in a pipe, in CI or with --quiet."""

from __future__ import annotations

import os
import sys
import time
from types import TracebackType


class Progress:
    """Shows the current stage and, during a solve, the iteration count and objective."""

    def __init__(self, quiet: bool = False) -> None:
        self.enabled = not quiet and not os.environ.get("CI") and sys.stderr.isatty()
        self.console = None
        if self.enabled:  # rich only for a terminal: importing it costs a command in a pipe time
            from rich.console import Console

            self.console = Console(stderr=True)
            self.enabled = self.console.is_terminal
        self._status = None
        self._stage = ""
        self._start = time.perf_counter()

    def __enter__(self) -> Progress:
        if self.enabled and self.console is not None:
            self._status = self.console.status("starting", spinner="dots")
            self._status.start()
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._status is not None:
            self._status.stop()
            self._status = None

    def stage(self, text: str) -> None:
        self._stage = text
        self._show(text)

    def iteration(self, k: int, objective: float) -> None:
        self._show(f"{self._stage}: iteration {k}, objective {objective:.4g}")

    def _show(self, text: str) -> None:
        if self._status is not None:
            self._status.update(f"{text}  [{time.perf_counter() - self._start:.1f} s]")
