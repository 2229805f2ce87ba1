"""Report of one recording: ingest → fit → fatigue, written as a self-contained folder.

``make_report(recording, signals, out_dir)`` writes ``report.html``, ``result.json``,
``cycles.csv`` and ``signals.parquet``; ``ReportResult.summary_row()`` is the batch summary's
row. The building blocks (:mod:`.analysis` numbers, :mod:`.figures` PNGs, :mod:`.html` page,
:mod:`.io` atomic writes) are reusable.
"""

from pipelines.products.report.core import FILES, ReportError, ReportResult, jsonable, make_report

__all__ = ["FILES", "ReportError", "ReportResult", "jsonable", "make_report"]
