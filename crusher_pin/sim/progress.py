"""A run's progress bar on stderr."""

from __future__ import annotations

import sys
import time


class Progress:
    """A progress bar on stderr: one redrawn line on a terminal, ten whole lines elsewhere."""

    def __init__(self, total: int, label: str, enabled: bool) -> None:
        self.total, self.label, self.enabled = total, label, enabled
        self.t0 = time.perf_counter()
        self.next = 0
        self.tty = sys.stderr.isatty()
        self.every = max(1, total // (100 if self.tty else 10))

    def update(self, k: int) -> None:
        """Show k of the total done (a redraw at most every hundredth or tenth)."""
        if self.enabled and k >= self.next:
            frac = k / self.total
            bar = "#" * int(30 * frac)
            el = time.perf_counter() - self.t0
            eta = el / frac - el if frac > 0 else 0.0
            text = f"{self.label} [{bar:<30}] {100 * frac:5.1f}%  eta {eta:5.1f}s"
            # a terminal redraws one line; a file or pipe gets whole lines
            print("\r" + text if self.tty else text, end="" if self.tty else "\n",
                  file=sys.stderr, flush=True)
            self.next = k + self.every

    def close(self) -> None:
        """The last line: how long it took."""
        if self.enabled:
            text = f"{self.label} done in {time.perf_counter() - self.t0:.1f}s"
            print("\r" + text + " " * 40 if self.tty else text, file=sys.stderr)
