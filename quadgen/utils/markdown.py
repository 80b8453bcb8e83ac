"""Markdown pipe tables: the one printer behind every Markdown table the project writes."""

from __future__ import annotations

from typing import Iterable, Sequence


def pipe_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    """The lines of a pipe table of cells already printed (escaping ``|`` is the caller's)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    return lines + ["| " + " | ".join(r) + " |" for r in rows]
