"""A one-line progress bar on stderr (generation, restart, best error, frontier size, time)."""

from __future__ import annotations

import sys
import time


class Progress:
    def __init__(self, total: int, label: str = "search", enabled: bool = True, stream=None):
        self.total, self.label, self.enabled = max(total, 1), label, enabled
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()
        self.done = 0

    def update(self, done: int, **fields) -> None:
        self.done = done
        if not self.enabled:
            return
        width = 24
        filled = int(width * min(done, self.total) / self.total)
        bar = "#" * filled + "-" * (width - filled)
        extras = " ".join(f"{k} {v}" for k, v in fields.items())
        elapsed = time.perf_counter() - self.start
        self.stream.write(f"\r{self.label} [{bar}] {done}/{self.total} {extras} {elapsed:5.0f}s ")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.start
