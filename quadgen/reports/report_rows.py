"""The report's flat tables from its inputs: Table I's rows, the dataset manifest, provenance; JSON values.

Each function checks what it is given and names the input and field when it
is not what the report needs (``ValueError`` / ``TypeError``), before the
report writes anything.
"""

from __future__ import annotations

import csv
import io
import json
import math
from typing import Any, Mapping, Sequence

import pandas as pd

from quadgen.reports.table1 import table1_csv

__all__ = ["TABLE1_REPORT_COLUMNS", "columns", "json_ready", "manifest_rows", "provenance_rows", "records",
           "table1_rows"]


def _coerce(text: str) -> Any:
    """A CSV cell back to int / float / str ('' -> None)."""
    if text == "":
        return None
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def records(obj: Any, what: str) -> list[dict[str, Any]]:
    """Row dicts from a DataFrame or an iterable of mappings."""
    if isinstance(obj, pd.DataFrame):
        return [{str(k): (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()}
                for r in obj.to_dict("records")]
    if isinstance(obj, Mapping) or isinstance(obj, (str, bytes)):
        raise TypeError(f"report: {what} must be a list of row dicts or a pandas DataFrame, got {type(obj).__name__}")
    rows = []
    for i, r in enumerate(obj):
        if not isinstance(r, Mapping):
            raise TypeError(f"report: {what} row {i} is a {type(r).__name__}, not a dict")
        rows.append(dict(r))
    return rows


def columns(rows: Sequence[Mapping[str, Any]], first: Sequence[str] = ()) -> tuple[str, ...]:
    cols = list(first)
    for r in rows:
        cols += [k for k in r if k not in cols]
    return tuple(cols)



#: the Table I columns the report shows (every method's mean, the references and verdicts)
TABLE1_REPORT_COLUMNS = ("block", "block_key", "gait", "lengths", "hold_mean", "lerp_mean", "rsmt_mean", "rsmt_std", "ours_mean",
                         "ours_std", "ground_truth", "ours_better", "ours_beats_lerp",
                         "paper_reference_not_measured_rsmt", "paper_reference_not_measured_ours")


def table1_rows(table1: Any) -> list[dict[str, Any]]:
    """Table I rows: the CSV rows of a :func:`build_table1` dict (numbers typed), or the given rows."""
    if isinstance(table1, Mapping) and "blocks" in table1:
        return [{k: _coerce(v) for k, v in r.items()} for r in csv.DictReader(io.StringIO(table1_csv(table1)))]
    return records(table1, "table1")



def manifest_rows(manifest: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Per gait and split: segments, frames, seconds, real and synthetic frames (a dataset manifest's ``gaits``)."""
    gaits = manifest.get("gaits")
    if not isinstance(gaits, Mapping):
        raise ValueError("report: the manifest has no 'gaits' mapping (expected GaitDataset.manifest())")
    rows = []
    for g, entry in gaits.items():
        for split in ("train", "test"):
            s = entry.get(split) if isinstance(entry, Mapping) else None
            if not isinstance(s, Mapping):
                raise ValueError(f"report: manifest gaits.{g} has no '{split}' entry")
            frames = s.get("frames")
            syn = (s.get("synthetic") or {}).get("frames")
            rows.append({"gait": g, "split": split, "segments": s.get("segments"), "frames": frames,
                         "seconds": s.get("seconds"), "real_frames": (s.get("real") or {}).get("frames"),
                         "synthetic_frames": syn,
                         "synthetic_share": (syn / frames) if frames and syn is not None else None})
    return rows


def _flatten(d: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    out = []
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, Mapping) and v:
            out += _flatten(v, name + ".")
        else:
            out.append((name, json.dumps(v) if isinstance(v, (list, tuple, Mapping)) else v))
    return out


def provenance_rows(provenance: Mapping[str, Any], profile: str) -> list[dict[str, Any]]:
    items = _flatten(provenance)
    if not any(k == "profile" for k, _ in items):
        items.insert(0, ("profile", profile))
    return [{"key": k, "value": v} for k, v in items]



def json_ready(v: Any) -> Any:
    """Plain JSON values: NaN -> None (JSON has no NaN), numpy scalars -> Python, paths and others -> str."""
    if isinstance(v, Mapping):
        return {str(k): json_ready(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_ready(x) for x in v]
    if hasattr(v, "item") and not isinstance(v, (str, bytes)):
        try:
            v = v.item()
        except (TypeError, ValueError):
            pass
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    return str(v)
