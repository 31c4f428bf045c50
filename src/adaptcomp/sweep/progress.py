"""Progress of a sweep: a tqdm bar (tqdm.auto: a widget in a notebook, text elsewhere), or plain log lines.

Which one: a bar when asked for one (``bar=True``: ``sweep(progress=True)`` in a script or a notebook), on
a terminal and in a Jupyter kernel; otherwise (``adaptcomp sweep`` writing to a log file) a plain line
every few seconds, which a log keeps readable where a bar's carriage returns would not.
"""

from __future__ import annotations

import math
import sys
import time
import warnings

__all__ = ["Progress", "in_notebook"]


def in_notebook() -> bool:
    """Running in a Jupyter kernel (as tqdm.auto decides: ipykernel's shell is loaded)."""
    return "ipykernel.zmqshell" in sys.modules


def _tqdm():
    """tqdm.auto's bar class: the notebook widget in a kernel with ipywidgets, else the text bar (without the
    warning tqdm gives when a kernel lacks ipywidgets: the text bar works there too)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from tqdm.auto import tqdm
    return tqdm


class Progress:
    """A tqdm bar, or a plain log line every ``every`` seconds.

    Parameters
    ----------
    total, done : int
        The runs of the sweep, and those done before this start (a resumed store).
    enabled : bool
        Show anything at all.
    stream : file, optional
        Where the text goes (stderr by default).
    every : float
        Seconds between two log lines.
    bar : bool, optional
        True: a bar wherever (tqdm.auto); False: log lines; None (the default): a bar on a terminal or in a
        notebook, log lines otherwise.
    """

    def __init__(self, total: int, done: int, *, enabled: bool = True, stream=None, every: float = 5.0,
                 bar: bool | None = None):  # fmt: skip
        self.total, self.done, self.start_done = total, done, done
        self.stream = stream or sys.stderr
        self.enabled, self.every = enabled, every
        self.t0 = self.last = time.perf_counter()
        self.bar = None
        if bar is None:
            bar = getattr(self.stream, "isatty", lambda: False)() or in_notebook()
        if enabled and bar:
            self.bar = _tqdm()(total=total, initial=done, unit="run", file=self.stream, dynamic_ncols=True,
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
