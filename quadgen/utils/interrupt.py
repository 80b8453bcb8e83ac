"""Cooperative stop for long loops that may run in worker threads.

A signal (SIGTERM) only interrupts the main thread, but Prefect runs tasks in
worker threads, and the interpreter waits for those at exit. So the CLI's
SIGTERM handler calls :func:`request_stop`, and every training loop calls
:func:`check` once per step/iteration: the loop then ends through the normal
exception path (its MLflow run ends FAILED, its checkpoints stay for the
resume) instead of running on after the user asked it to stop.
"""

from __future__ import annotations

import threading

_stop = threading.Event()


class StopRequested(BaseException):
    """Raised by :func:`check` after :func:`request_stop`; a BaseException so that
    ``except Exception`` retry logic does not swallow it."""


def request_stop(reason: str = "stop requested") -> None:
    global _reason
    _reason = reason
    _stop.set()


def stop_requested() -> bool:
    return _stop.is_set()


def check() -> None:
    if _stop.is_set():
        raise StopRequested(_reason)


def reset() -> None:
    _stop.clear()


_reason = "stop requested"
