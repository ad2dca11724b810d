"""Progress display on stderr for the long-running workflows (one line per stage, with elapsed time)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """Callable progress reporter: ``progress("fitting candidates")`` prints ``[  1.2 s] fitting candidates``.

    On a terminal, sub-steps (``progress.step(i, n)``) rewrite the current line; in a log they
    are not printed, so logs stay short.
    """

    def __init__(self, stream: TextIO | None = None, enabled: bool = True) -> None:
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.start = time.perf_counter()
        self.message = ""
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def __call__(self, message: str) -> None:
        self.message = message
        if self.enabled:
            start = "\r" if self.tty else ""  # overwrite a sub-step line on a terminal
            self.stream.write(f"{start}[{self.elapsed():6.1f} s] {message}\n")
            self.stream.flush()

    def step(self, i: int, n: int) -> None:
        if self.enabled and self.tty:
            self.stream.write(f"\r[{self.elapsed():6.1f} s] {self.message} ({i}/{n})")
            if i == n:
                self.stream.write("\n")
            self.stream.flush()


def silent() -> Progress:
    return Progress(enabled=False)
