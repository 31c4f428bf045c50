"""Progress of a sweep: a bar on a terminal (tqdm), a plain log line every few seconds otherwise."""

from __future__ import annotations

import math
import sys
import time

__all__ = ["Progress"]


class Progress:
    """A bar on a terminal (tqdm); a plain log line every few seconds otherwise."""

    def __init__(self, total: int, done: int, *, enabled: bool = True, stream=None, every: float = 5.0):
        self.total, self.done, self.start_done = total, done, done
        self.stream = stream or sys.stderr
        self.enabled, self.every = enabled, every
        self.t0 = self.last = time.perf_counter()
        self.bar = None
        if enabled and getattr(self.stream, "isatty", lambda: False)():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=done, unit="run", file=self.stream, dynamic_ncols=True,
                            desc="sweep", smoothing=0.1)  # fmt: skip
        elif enabled:
            print(f"sweep: {done}/{total} runs done before this start", file=self.stream, flush=True)

    def update(self, n: int) -> None:
        """n more runs are done."""
        self.done += n
        if self.bar is not None:
            self.bar.update(n)
        elif self.enabled:
            now = time.perf_counter()
            if now - self.last >= self.every or self.done >= self.total:
                self.last = now
                rate = (self.done - self.start_done) / max(now - self.t0, 1e-9)
                left = (self.total - self.done) / rate if rate > 0 else math.inf
                print(f"sweep: {self.done}/{self.total} runs ({100 * self.done / self.total:.0f} %), "
                      f"{rate:.0f} runs/s, about {left:.0f} s left", file=self.stream, flush=True)  # fmt: skip

    def close(self) -> None:
        """Close the bar."""
        if self.bar is not None:
            self.bar.close()
