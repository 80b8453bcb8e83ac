"""A progress callback that logs one rate-and-ETA line every few seconds (long generations).

Beside :mod:`quadgen.utils.progress` (bars and plain lines for step loops): this one is a
``progress(done, total)`` callable the generator's rollout calls per frame.
"""

from __future__ import annotations

import logging
import time
from typing import Callable

log = logging.getLogger(__name__)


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
