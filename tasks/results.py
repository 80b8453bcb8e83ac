"""What the tasks and flows hand each other: small frozen records instead of ``dict[str, Any]``.

A stage's own summary (the ``_SUCCESS`` file of :mod:`tasks.stage`) stays JSON; these are the values a
task returns to the flow that called it, and a flow to its caller (a parent flow, the command line, a
schedule). Fields hold plain values only (paths as strings, numbers, lists and dicts of them), so a
record pickles for Prefect's result store and :meth:`FlowResult.summary` is the JSON the command line
prints, with the keys in field order.

Kept as mappings, not records: one policy's evaluation (:func:`tasks.evaluate.evaluate_policy_task`
returns its ``metrics.json`` document with ``dir`` and ``mlflow_run_id`` added; the library reads it as a
mapping: :func:`quadgen.stages.evaluation.comparison_rows`, the report builders), the benchmark's rows,
Table I's document (:func:`quadgen.reports.table1.build_table1`) and a stage's summary, which are
documents of the library or of the stage store rather than hand-offs.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

#: field metadata: leave the field out of :meth:`FlowResult.summary` while it is None
OMIT_IF_NONE = {"omit_if_none": True}


class FlowResult:
    """Base of the records below: :meth:`summary` is the record as JSON-able nested dicts."""

    def summary(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)  # type: ignore[call-overload]
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            if f.metadata.get("omit_if_none") and out[f.name] is None:
                del out[f.name]
        return out


@dataclass(frozen=True)
class BenchmarkRun(FlowResult):
    """One method's in-between benchmark on the test windows (:func:`quadgen.metrics.inbetween.evaluate_inbetween`).

    ``rows``: one row per gait and transition length; ``csv`` / ``markdown``: the tables written;
    ``mlflow_run_id``: the run that logged them."""

    rows: list[dict[str, Any]]
    csv: str
    markdown: str
    mlflow_run_id: str


@dataclass(frozen=True)
class DataPrepRun(FlowResult):
    """:func:`flows.data_prep.data_prep_flow`: the retargeted clips and the dataset built from them.

    ``manifest``: the dataset's ``manifest.json``; ``out_dir``: where ``--out`` copied the dataset (None:
    not copied, and absent from the summary)."""

    retarget_dir: str
    dataset_dir: str
    manifest: str
    mlflow_run_id: str
    mlflow_parent_run_id: str
    seconds: float
    out_dir: str | None = field(default=None, metadata=OMIT_IF_NONE)


@dataclass(frozen=True)
class GeneratorRun(FlowResult):
    """:func:`flows.train_generator.train_generator_flow`: the trained generator and its benchmark
    (the ``evaluation_*`` fields: :class:`BenchmarkRun`'s)."""

    dataset_dir: str
    generator_dir: str
    evaluation_csv: str
    evaluation_markdown: str
    evaluation_rows: list[dict[str, Any]]
    evaluation_run_id: str
    mlflow_parent_run_id: str
    seconds: float


@dataclass(frozen=True)
class RsmtRun(FlowResult):
    """:func:`flows.train_rsmt.train_rsmt_flow`: the trained RSMT baseline and its benchmark."""

    dataset_dir: str
    rsmt_dir: str
    evaluation_csv: str
    evaluation_rows: list[dict[str, Any]]
    evaluation_run_id: str
    mlflow_parent_run_id: str
    seconds: float


@dataclass(frozen=True)
class Table1Run(FlowResult):
    """:func:`flows.table1.table1_flow`: Table I over the profile's seeds.

    ``table``: format (``md``, ``csv``, ``tex``, ...) -> file written; ``table_data``: the document of
    :func:`quadgen.reports.table1.build_table1`; ``generator_dirs``: seed -> the generator it trained;
    ``generator_dir``: the one the AMP flow uses (the profile's own seed when Table I trained it)."""

    table: dict[str, str]
    mlflow_run_id: str
    provenance: dict[str, Any]
    table_data: dict[str, Any]
    dataset_dir: str
    generator_dirs: dict[int, str]
    generator_dir: str


@dataclass(frozen=True)
class AmpRun(FlowResult):
    """:func:`flows.train_amp.train_amp_flow`: one policy folder per (gait, arm, seed), by policy name.

    Also built by ``quadgen report amp --policies latest`` from the policies found on disk; then
    nothing was trained here (``mlflow_parent_run_id`` and ``seconds`` None)."""

    dataset_dir: str
    generator_dir: str | None
    generated_dir: str | None
    policies: dict[str, str]
    mlflow_parent_run_id: str | None = None
    seconds: float | None = None


@dataclass(frozen=True)
class EvaluationRun(FlowResult):
    """:func:`flows.evaluate.evaluate_flow`: every policy in every simulator and the arm comparison.

    ``results``: one evaluation document per (policy, simulator) (a mapping: see the module docstring);
    ``comparison_rows``: the comparison table; ``comparison``: format -> file written."""

    results: list[dict[str, Any]]
    comparison_rows: list[dict[str, Any]]
    comparison: dict[str, str]
    comparison_run_id: str
    amp: AmpRun
    mlflow_parent_run_id: str
    seconds: float


@dataclass(frozen=True)
class ReportBuild(FlowResult):
    """:func:`tasks.report.build_report_task` (and the report flow): the paper report's files.

    ``figures``: path relative to the report folder -> caption; ``tables``: the tables' names."""

    markdown: str
    html: str
    json: str
    figures: dict[str, str]
    tables: list[str]
    mlflow_run_id: str


@dataclass(frozen=True)
class AmpReportBuild(FlowResult):
    """:func:`tasks.report.build_amp_report_task` (and the AMP report flow, which adds its parent run)."""

    markdown: str
    html: str
    tables: list[str]
    figures: dict[str, str]
    mlflow_run_id: str
    mlflow_parent_run_id: str | None = field(default=None, metadata=OMIT_IF_NONE)


@dataclass(frozen=True)
class PaperRun(FlowResult):
    """:func:`flows.paper.paper_flow`: every stage of the paper, one profile.

    ``table1`` / ``comparison``: format -> file written (:attr:`Table1Run.table`,
    :attr:`EvaluationRun.comparison`)."""

    report: ReportBuild
    table1: dict[str, str]
    comparison: dict[str, str]
    evaluation_results: list[dict[str, Any]]
    policies: dict[str, str]
    mlflow_parent_run_id: str
    seconds: float
