"""A dependency-free progress bar on stderr for host loops over jit-compiled chunks."""

from __future__ import annotations

import sys
import time


class Progress:
    """Text progress bar on stderr: redrawn in place on a terminal, one line per 10 % when
    the stream is a file or a pipe; nothing for runs shorter than ``delay`` seconds or when
    ``enabled`` is False."""

    def __init__(self, total: int, label: str = "", enabled: bool = True, delay: float = 2.0, stream=None):
        self.total, self.label, self.enabled, self.delay = max(total, 1), label, enabled, delay
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()
        self.shown = False
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.last_decile = -1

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
        line = f"{self.label} [{bar}] {100 * frac:5.1f}% {elapsed:6.1f}s eta {eta:6.1f}s {info}"
        if self.tty:
            self.stream.write("\r" + line)
        else:
            decile = int(frac * 10)
            if decile == self.last_decile:
                return
            self.last_decile = decile
            self.stream.write(line + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.shown and self.tty:
            self.stream.write("\n")
            self.stream.flush()
