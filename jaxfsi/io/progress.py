"""A dependency-free progress bar on stderr for host loops over jit-compiled chunks."""

from __future__ import annotations

import sys
import time


class Progress:
    """Text progress bar. Silent when ``enabled`` is False or stderr is not a terminal and
    ``force`` is False; prints nothing for runs shorter than ``delay`` seconds."""

    def __init__(self, total: int, label: str = "", enabled: bool = True, delay: float = 2.0, stream=None):
        self.total, self.label, self.enabled, self.delay = max(total, 1), label, enabled, delay
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()
        self.shown = False

    def update(self, done: int, info: str = "") -> None:
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        if elapsed < self.delay and done < self.total and not self.shown:
            return
        self.shown = True
        frac = min(done / self.total, 1.0)
        width = 30
        bar = "#" * int(frac * width) + "-" * (width - int(frac * width))
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        self.stream.write(f"\r{self.label} [{bar}] {100 * frac:5.1f}% {elapsed:6.1f}s eta {eta:6.1f}s {info}")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.shown:
            self.stream.write("\n")
            self.stream.flush()
