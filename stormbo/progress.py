r"""Progress of long work: a tqdm bar on a terminal, a plain line now and then elsewhere.

A run in a pipe or a batch log (``nohup``, SLURM) gets no bar (tqdm's carriage returns
make a log unreadable) but a line about every 10% of the work or every minute, whichever
comes first, so a piped run does not stay silent until it ends.

    >>> with Progress(total=30, desc="bo") as bar:
    ...     for _ in range(30):
    ...         bar.update(1, best=1088.0)
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO


class Progress:
    r"""``update`` / ``close`` like tqdm, on a terminal or as plain lines.

    Args:
        total: Units of work (simulations, runs, iterations).
        desc: What is counted, e.g. ``"gamma runs"``.
        enabled: True: always report; False: never; None (default): report on a terminal
            (a bar) and in a pipe or a log file (plain lines) alike, unless ``file`` is
            closed.
        initial: Units already done (e.g. runs read back from disk).
        file: Where to write (default ``sys.stderr``).
        every_seconds: Longest silence of the plain-line mode.
        every_fraction: Plain line at least at each such share of ``total``.
    """

    def __init__(
        self,
        total: int,
        desc: str = "",
        enabled: bool | None = None,
        initial: int = 0,
        file: TextIO | None = None,
        every_seconds: float = 60.0,
        every_fraction: float = 0.1,
    ):
        self.total, self.desc, self.n = int(total), desc, int(initial)
        self.file = file if file is not None else sys.stderr
        self.enabled = enabled is not False
        self.postfix: dict[str, Any] = {}
        self.every_seconds, self.every_fraction = float(every_seconds), float(every_fraction)
        self._t0 = self._last_time = time.monotonic()
        self._last_n = self.n
        self._bar = None
        if self.enabled and _is_terminal(self.file):
            from tqdm import tqdm

            self._bar = tqdm(total=self.total, initial=self.n, desc=desc, file=self.file, leave=False,
                             dynamic_ncols=True)

    def update(self, n: int = 1, **postfix: Any) -> None:
        """Count ``n`` more units; keyword values are shown beside the count (e.g. ``best``)."""
        self.n += n
        self.postfix.update(postfix)
        if not self.enabled:
            return
        if self._bar is not None:
            if postfix:
                self._bar.set_postfix({k: _fmt(v) for k, v in self.postfix.items()}, refresh=False)
            self._bar.update(n)
            return
        now = time.monotonic()
        step = max(1, int(round(self.every_fraction * self.total)))
        if self.n >= self.total or self.n - self._last_n >= step or now - self._last_time >= self.every_seconds:
            self._line(now)

    def _line(self, now: float) -> None:
        self._last_n, self._last_time = self.n, now
        extra = "".join(f", {k} {_fmt(v)}" for k, v in self.postfix.items())
        pct = f" ({100 * self.n / self.total:.0f}%)" if self.total else ""
        print(f"{self.desc}: {self.n}/{self.total}{pct}{extra}, {now - self._t0:.0f} s", file=self.file, flush=True)

    def close(self) -> None:
        """End the bar (a terminal) or write the last line if it was not written (a log)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif self.enabled and self.n != self._last_n:
            self._line(time.monotonic())
        self.enabled = False

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _is_terminal(file: TextIO) -> bool:
    try:
        return file.isatty()
    except (AttributeError, ValueError):
        return False


def _fmt(value: Any) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)
