"""Progress that reads well both on a terminal and in a log file: every progress report of the project.

On a TTY it is a tqdm bar. Anywhere else (a log file, a pipe, Prefect's log
capture) a bar redraws with carriage returns and becomes one giant line, so
:class:`Progress` prints a plain line instead at most every ``interval_s``
seconds (and at the end)::

    cmoe: 120/400 steps (30%), 4.1 steps/s, elapsed 29 s, ETA 68 s

:class:`ProgressLine` is the same idea as a ``progress(done, total)`` callback
(the generator's frames); :class:`StageProgress` reports a flow's stages.
"""

from __future__ import annotations

import logging
import sys
import time
from typing import Callable, TextIO

from tqdm import tqdm

log = logging.getLogger(__name__)


def format_seconds(seconds: float) -> str:
    """``42 s``, ``3 min 05 s``, ``2 h 07 min``."""
    seconds = max(0.0, float(seconds))
    if seconds < 60:
        return f"{seconds:.0f} s"
    if seconds < 3600:
        return f"{int(seconds // 60)} min {int(seconds % 60):02d} s"
    return f"{int(seconds // 3600)} h {int(seconds % 3600 // 60):02d} min"


class Progress:
    """``update(n)`` as work is done; ``close()`` (or the context manager) at the end.

    ``tty``: force the bar (True) or the plain lines (False); default: whether
    ``stream`` is a terminal. ``enabled=False`` prints nothing.
    """

    def __init__(self, total: int, desc: str, unit: str = "step", initial: int = 0, interval_s: float = 30.0,
                 enabled: bool = True, stream: TextIO | None = None, tty: bool | None = None):
        self.total, self.desc, self.unit = int(total), desc, unit
        self.n = self._start_n = int(initial)
        self.interval_s = float(interval_s)
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.postfix = ""
        self._started = self._last = time.perf_counter()
        self._bar = None
        if enabled and (tty if tty is not None else _isatty(self.stream)):
            self._bar = tqdm(total=self.total, initial=self.n, desc=desc, file=self.stream, mininterval=2.0,
                             dynamic_ncols=True, unit=unit)

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def set_postfix(self, **values) -> None:
        self.postfix = ", ".join(f"{k} {v}" for k, v in values.items())
        if self._bar is not None:
            self._bar.set_postfix(**values)

    def update(self, n: int = 1) -> None:
        self.n += n
        if self._bar is not None:
            self._bar.update(n)
            return
        now = time.perf_counter()
        if self.enabled and now - self._last >= self.interval_s:
            self._last = now
            self._print()

    def line(self) -> str:
        """The plain progress line for the current count."""
        elapsed = time.perf_counter() - self._started
        done = self.n - self._start_n
        rate = done / elapsed if elapsed > 0 else 0.0
        parts = [f"{self.desc}: {self.n}/{self.total} {self.unit}s"]
        if self.total > 0:
            parts[0] += f" ({100 * self.n / self.total:.0f}%)"
        parts.append(f"{rate:.3g} {self.unit}s/s")
        parts.append(f"elapsed {format_seconds(elapsed)}")
        left = self.total - self.n
        if left > 0:
            parts.append(f"ETA {format_seconds(left / rate)}" if rate > 0 else "ETA unknown")
        if self.postfix:
            parts.append(self.postfix)
        return ", ".join(parts)

    def _print(self) -> None:
        print(self.line(), file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif self.enabled and self.n > self._start_n:
            self._print()
        self.enabled = False


def _isatty(stream) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


class ProgressLine:
    """A ``progress(done, total)`` callback that logs rate and ETA lines, one every ``every_s`` seconds.

    One line each, never a redrawn bar, so a log file reads as well as a terminal."""

    def __init__(self, what: str, every_s: float, say: Callable[[str], None] | None = None) -> None:
        self.what, self.every_s, self.say = what, every_s, say or (lambda m: log.info("%s", m))
        self.clock = time.monotonic
        self.started = self.last = self.clock()

    def __call__(self, done: int, total: int) -> None:
        now = self.clock()
        if now - self.last < self.every_s and done < total:
            return
        if done == total and now - self.started < self.every_s:
            return  # a short run: no line at all
        self.last = now
        rate = done / max(now - self.started, 1e-9)
        eta = (total - done) / rate if rate > 0 else float("inf")
        self.say(f"{self.what}: {done}/{total} frames ({100 * done / total:.0f} %), {rate:.1f} frames/s, "
                 f"{'done' if done == total else f'ETA {eta:.0f} s'}")


class StageProgress:
    """Progress of a flow over its stages: one line per finished stage with elapsed time and ETA.

    ``previous``: seconds each stage took in an earlier finished run of the same
    flow (empty on a first run: no ETA). The ETA is the earlier run's time of the
    stages still to come, scaled by how this run's finished stages compare with
    the earlier ones (a cached rerun is faster; a cold one after a cached one slower).
    """

    def __init__(self, name: str, stages: list[str], previous: dict[str, float] | None = None,
                 stream: TextIO | None = None):
        self.name, self.stages = name, list(stages)
        self.previous = dict(previous or {})
        self.stream = stream or sys.stdout
        self.started = time.perf_counter()
        self.seconds: dict[str, float] = {}

    def done(self, stage: str) -> str:
        now = time.perf_counter() - self.started
        self.seconds[stage] = round(now - sum(self.seconds.values()), 2)
        index = self.stages.index(stage) + 1 if stage in self.stages else len(self.seconds)
        line = f"[{self.name}] {index}/{len(self.stages)} stages done ({stage}), elapsed {format_seconds(now)}"
        left = [s for s in self.stages if s not in self.seconds]
        if not left:
            line += ", finished"
        elif all(s in self.previous for s in left):
            before = sum(self.previous.get(s, 0.0) for s in self.seconds)
            scale = sum(self.seconds.values()) / before if before > 0 else 1.0
            line += f", ETA {format_seconds(scale * sum(self.previous[s] for s in left))} (from the last finished run)"
        else:
            line += ", ETA unknown (no finished run to compare)"
        print(line, file=self.stream, flush=True)
        return line
