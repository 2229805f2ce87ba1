"""Batch processing of many recordings: one report folder each, a summary, resumable,
on a local process pool or a Dask cluster through one ``concurrent.futures`` code path.

``run_batch(inputs, out=..., signals=...)`` is the library call behind ``ptoid batch``;
see :mod:`pipelines.products.batch.runner`.
"""

from pipelines.products.batch.files import BatchError
from pipelines.products.batch.job import JobSpec, run_job, warm_worker
from pipelines.products.batch.runner import BatchResult, run_batch
from pipelines.products.batch.summary import build_table, robust_z

__all__ = ["BatchError", "BatchResult", "JobSpec", "build_table", "robust_z", "run_batch",
           "run_job", "warm_worker"]
