"""Run a study: serially, or on Dask distributed (a LocalCluster of processes, or a scheduler address).

Cases whose part file exists are skipped (resume). The parts are written by the calling process as
results arrive, each once: a batch Dask re-runs after a worker died still delivers one result per
case, keyed by its case id.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from esu.workflows.sweep.errors import StudyError
from esu.workflows.sweep.evaluate import evaluate_case
from esu.workflows.sweep.store import PartStore

__all__ = ["SweepResult", "run_study"]


@dataclass(frozen=True, eq=False)
class SweepResult:
    """``table`` (one row per case, pandas), ``evaluated`` (cases computed in this call),
    ``skipped`` (cases already done), ``path`` (the assembled results.parquet)."""

    table: Any
    evaluated: int
    skipped: int
    path: Path


def _evaluate_batch(study: Any, cases: list[Any], evaluate: Callable[[Any, Any], dict[str, Any]]) -> list[dict]:
    return [evaluate(study, c) for c in cases]


def _dask_client(workers: int | None, scheduler: str | None, memory_limit: str) -> tuple[Any, Any]:
    try:
        from distributed import Client, LocalCluster
    except ImportError as e:  # pragma: no cover - the sweep extra is missing
        from esu.core.errors import EsuDependencyError

        raise EsuDependencyError("a parallel sweep needs Dask distributed: pip install 'esu-toolkit[sweep]'") from e
    if scheduler:
        try:
            return Client(scheduler, timeout="10s"), None
        except OSError as e:
            raise StudyError(f"cannot connect to the Dask scheduler {scheduler}: {e}; check the address "
                             "(tcp://host:8786) and that the scheduler runs") from e
    cluster = LocalCluster(n_workers=int(workers or 1), threads_per_worker=1, processes=True,
                           memory_limit=memory_limit, dashboard_address=":0")
    return Client(cluster), cluster


def run_study(study: Any, out_dir: str | Path, *, workers: int | None = None, scheduler: str | None = None,
              client: Any = None, memory_limit: str = "1GiB",
              on_row: Callable[[dict[str, Any]], None] | None = None,
              progress: Callable[[int, int], None] | None = None,
              evaluate: Callable[[Any, Any], dict[str, Any]] = evaluate_case,
              batch_size: int | None = None) -> SweepResult:
    """Evaluate every case of ``study`` not yet in ``out_dir`` and assemble the table.

    Parameters
    ----------
    study : esu.workflows.sweep.Study
    out_dir : path
        Output directory (``parts/`` and ``results.parquet``); reused to resume.
    workers : int, optional
        Start a Dask ``LocalCluster`` of this many worker processes (1 thread each).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``) instead.
    client : distributed.Client, optional
        An existing client (e.g. the tests' cluster); not closed here.
    memory_limit : str
        Per-worker memory limit of the local cluster.
    on_row : callable, optional
        Called with each finished row after its part is written (an exception stops the study;
        the parts written so far stay).
    progress : callable, optional
        ``progress(done, total)`` after each case.
    evaluate : callable
        ``evaluate(study, case) -> row``; the default :func:`esu.workflows.sweep.evaluate_case`.
    batch_size : int, optional
        Cases per Dask task (default: about a quarter of the cases per worker, at most 32), in case
        order, so a worker reuses its read logs and fitted disturbances; the rows of a batch are
        written when the batch returns.
    """
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise StudyError(f"workers must be an integer >= 1; found {workers!r}")
    if batch_size is not None and (not isinstance(batch_size, int) or batch_size < 1):
        raise StudyError(f"batch_size must be an integer >= 1; found {batch_size!r}")
    store = PartStore(out_dir)
    cases = study.cases()
    done_ids = store.done(cases)
    todo = [c for c in cases if c.case_id not in done_ids]
    total, n_done = len(cases), len(cases) - len(todo)
    evaluated = 0

    def finish(row: dict[str, Any]) -> None:
        nonlocal evaluated, n_done
        store.write(row)
        evaluated += 1
        n_done += 1
        if progress is not None:
            progress(n_done, total)
        if on_row is not None:
            on_row(row)

    if todo and (workers or scheduler or client):
        own_client, cluster = (client, None) if client is not None else _dask_client(workers, scheduler, memory_limit)
        try:
            from distributed import as_completed

            import uuid

            # keys unique to this call: a second run on the same client must not meet the first run's
            # tasks or scattered study while the scheduler is still releasing them
            token = uuid.uuid4().hex[:12]
            remote_study = own_client.scatter(study, broadcast=True, hash=False)
            if batch_size is None:
                n_workers = max(1, len(own_client.scheduler_info().get("workers", {})))
                batch_size = max(1, min(32, len(todo) // (4 * n_workers)))
            batches = [todo[i : i + batch_size] for i in range(0, len(todo), batch_size)]
            futures = [own_client.submit(_evaluate_batch, remote_study, b, evaluate,
                                         key=f"esu-cases-{token}-{b[0].index}-{len(b)}", pure=False)
                       for b in batches]
            try:
                for fut in as_completed(futures):
                    for row in fut.result():
                        finish(row)
            finally:
                for f in futures:
                    f.cancel()
        finally:
            if client is None:
                own_client.close()
                if cluster is not None:
                    cluster.close()
    else:
        # one BLAS thread, as Dask's workers run: the small dense solves of the margins and the Kalman
        # fit gain nothing from threads, and on a loaded 2-core machine 2 threads made a case ~6x slower
        from sysid.identify import single_thread_blas

        with single_thread_blas():
            for c in todo:
                finish(evaluate(study, c))
    table = store.table(cases)
    path = store.root / "results.parquet"
    if len(table):
        tmp = path.with_suffix(".tmp")
        table.to_parquet(tmp, index=False)
        tmp.replace(path)
    return SweepResult(table, evaluated, total - len(todo), path)
