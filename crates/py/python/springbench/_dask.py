"""Distributed sweeps: the cells of a sweep plan as tasks on a ``dask.distributed`` client.

``springbench.sweep(..., client=client)`` and ``springbench.stability_map(..., client=client)``
call :func:`run_plan` with the plan the Rust core made (JSON of its contexts and cells).
Each context (exact equilibrium, study base, reference) is one task; each cell is a task
that depends on its context's, so a context is computed once and sent to the workers that
need it. Everything crosses the wire as JSON text (no pickled Rust objects), and a
worker only needs the same ``springbench`` wheel installed.

A worker that dies mid-task (a killed process) loses its running tasks and the results
it held; the scheduler reruns them elsewhere (up to ``distributed.scheduler.allowed-failures``
times), and ``retries`` reruns a task that raised. Rows are collected by their cell's grid
index, so a rerun cell can neither be lost nor counted twice.
"""

import sys
import uuid

from . import _core

#: Reruns of a task that raised (on top of the scheduler's reruns of a dead worker's tasks).
RETRIES = 3


def _context(spec):
    """Task: one sweep context (JSON) from its spec (JSON)."""
    return _core._sweep_context(spec)


def _cell(index, context, cell):
    """Task: (grid index, row JSON) of one cell, run against its computed context."""
    return index, _core._sweep_cell(context, cell)


class _Progress:
    """A one-line progress bar on stderr, drawn only when stderr is a terminal."""

    def __init__(self, total):
        self.total = total
        self.done = 0
        self.shown = sys.stderr.isatty()

    def step(self):
        self.done += 1
        if self.shown:
            width = 40
            filled = width * self.done // max(self.total, 1)
            bar = "#" * filled + "-" * (width - filled)
            sys.stderr.write(f"\rsweep (dask) [{bar}] {self.done}/{self.total} cells")
            sys.stderr.flush()

    def close(self):
        if self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()


def run_plan(client, contexts, cells, retries=RETRIES):
    """Runs a plan on ``client``: ``contexts`` is the JSON of each context spec (in context
    order), ``cells`` (grid index, context index, cell JSON) in submission order. Returns the
    row JSON of every cell in grid order, streaming them in as they finish."""
    from dask.distributed import as_completed

    # Unique keys per call: two sweeps on one client must not share results by name.
    run = uuid.uuid4().hex[:12]
    context_futures = [
        client.submit(_context, spec, key=f"springbench-context-{run}-{i}", retries=retries, pure=False)
        for i, spec in enumerate(contexts)
    ]
    futures = [
        client.submit(
            _cell,
            index,
            context_futures[context],
            cell,
            key=f"springbench-cell-{run}-{index}",
            retries=retries,
            pure=False,
        )
        for index, context, cell in cells
    ]
    rows = {}
    progress = _Progress(len(futures))
    try:
        for _, (index, row) in as_completed(futures, with_results=True):
            # Keyed by grid index: a cell rerun after a worker died is kept once.
            if index not in rows:
                rows[index] = row
                progress.step()
    finally:
        progress.close()
        for f in futures + context_futures:
            f.release()
    missing = [i for i, _, _ in cells if i not in rows]
    if missing:
        raise RuntimeError(f"dask returned no row for cells {missing[:10]}")
    return [rows[i] for i in range(len(cells))]
