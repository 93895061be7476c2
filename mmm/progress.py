"""Progress of long work: a tqdm bar with ETA on a terminal, plain lines with ETA when piped.

:class:`Progress` is what every long command of mmm shows (``mmm plan``, ``simulate``, ``view``,
``reproduce``, ``sweep``, the examples) and what ``mmm.simulate(..., progress=True)`` uses.
An instance is a callable ``progress(done, total[, note])``, so it can be passed to every
function of mmm that reports progress (:func:`mmm.plan`, :func:`mmm.view`,
:func:`mmm.reproduce.run`).  Library *messages* go through :mod:`logging` (the ``mmm``
logger); a progress bar is not a message and is drawn only when asked for.
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

__all__ = ["Progress"]


class Progress:
    """Progress of a long command on stderr: a tqdm bar with ETA on a terminal, a plain line
    every ``interval`` s (with the ETA) when the stream is piped; silent when ``quiet``.

    Call it as ``progress(done, total)`` (or ``progress(done, total, note)``): it can be passed
    to functions that report progress (:func:`mmm.plan`, :func:`mmm.reproduce.run`).

    Args:
        label: the text before the bar.
        quiet: print nothing.
        stream: where to print (default: ``sys.stderr``).
        interval: seconds between two plain lines when the stream is not a terminal.
    """

    def __init__(
        self,
        label: str,
        quiet: bool = False,
        stream: TextIO | None = None,
        interval: float = 5.0,
    ) -> None:
        self.label = label
        self.quiet = quiet
        self.stream = stream if stream is not None else sys.stderr
        self.interval = float(interval)
        self.start = time.perf_counter()
        self._last_line = -float("inf")
        self._first: tuple[float, int] | None = None  # (time, done) of the first report
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._bar: Any = None

    def __call__(self, done: Any, total: int | None = None, note: str | None = None) -> None:
        """Show the progress.

        Args:
            done: items done (a number, with ``total``), or anything shown after the label.
            total: items in all, or ``None``.
            note: what was just done (shown beside the bar).
        """
        if self.quiet:
            return
        if not total:
            print(f"{self.label} ... {done}", file=self.stream, flush=True)
            return
        done = int(done)
        if self._first is None:
            self._first = (time.perf_counter(), done)
        if self._tty:
            if self._bar is None:
                from tqdm import tqdm

                self._bar = tqdm(total=int(total), desc=self.label, file=self.stream,
                                 leave=False, dynamic_ncols=True)  # fmt: skip
                self._bar.start_t = self._bar._time() - (time.perf_counter() - self.start)
            self._bar.update(done - self._bar.n)
            if note:
                self._bar.set_postfix_str(note, refresh=True)
            return
        now = time.perf_counter()
        if now - self._last_line < self.interval and done < total:
            return
        self._last_line = now
        elapsed = now - self.start
        # the rate since the first report (the set-up before it is not work per item)
        t1, d1 = self._first
        eta = (now - t1) * (total - done) / (done - d1) if done > d1 else float("nan")
        eta_text = f", ETA {eta:.0f} s" if eta == eta and done < total else ""
        tail = f": {note}" if note else ""
        print(
            f"{self.label}: {done}/{total} ({100 * done / total:.0f} %), "
            f"{elapsed:.0f} s elapsed{eta_text}{tail}",
            file=self.stream,
            flush=True,
        )

    def done(self, message: str = "") -> None:
        """Close the bar; print the label, the time since construction (s) and ``message``.

        Args:
            message: appended after the time.
        """
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        if self.quiet:
            return
        dt = time.perf_counter() - self.start
        print(f"{self.label}: done in {dt:.1f} s{message}", file=self.stream, flush=True)
