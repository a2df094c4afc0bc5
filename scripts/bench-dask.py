#!/usr/bin/env python3
"""Measures distributed sweeps on this machine (needs `pip install "./crates/py[dask]"`):

1. Dask's overhead per cell on the default rope: the same grid of short cells run locally
   on one thread and on a LocalCluster of one single-threaded worker process;
   (dask wall - local wall) / cells.
2. The speed-up of a 1 000-cell grid on 2 local worker processes against one.

    python scripts/bench-dask.py            # prints the numbers and the load average

Each number is the best of `--repeat` runs (default 3), after a warm-up run that starts
the workers and imports springbench there. Rows are checked equal to the local ones.
"""

import argparse
import math
import os
import time

import dask.distributed as distributed

import springbench as sb

WALL = {"wall_s", "wall_per_step_s", "wall_per_simulated_s"}

# 100 short cells on the default 10-node rope: XPBD with 1..100 iterations, 2 s each.
OVERHEAD_GRID = dict(methods=["xpbd"], iterations={"xpbd": list(range(1, 101))}, time_steps=[0.01],
                     stiffnesses=[1e3], horizon=2.0, reference_window=0.0, static_bias=False)
# 1 000 cells: 4 methods x 25 iteration counts x 2 time steps x 5 stiffnesses on a
# 30-node rope, 10 s each (about 10 ms a cell: long enough that the split, not Dask's
# per-task cost, dominates).
COUNTS = list(range(1, 26))
BIG_GRID = dict(methods=["xpbd", "pbd", "admm-pd", "fast-mass-spring"],
                iterations={m: COUNTS for m in ["xpbd", "pbd", "admm-pd", "fast-mass-spring"]},
                time_steps=[0.01, 0.005], stiffnesses=[1e3, 3e3, 1e4, 3e4, 1e5], nodes=[30], horizon=10.0,
                reference_window=0.0, static_bias=False)


def same(a, b):
    return all(k in WALL or a[k] == b[k] or (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k]))
               for k in a)


def best(repeat, f):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        rows = f()
        times.append(time.perf_counter() - t)
    return min(times), rows


def cluster(workers):
    c = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                 dashboard_address=None)
    return c, distributed.Client(c)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()}, {os.cpu_count()} cores")

    local_t, local_rows = best(args.repeat, lambda: sb.sweep(jobs=1, **OVERHEAD_GRID))
    c, client = cluster(1)
    sb.sweep(client=client, **OVERHEAD_GRID)  # warm-up
    dask_t, dask_rows = best(args.repeat, lambda: sb.sweep(client=client, **OVERHEAD_GRID))
    assert all(same(a, b) for a, b in zip(dask_rows, local_rows)) and len(dask_rows) == len(local_rows)
    n = len(local_rows)
    print(f"overhead grid: {n} cells; local 1 thread {local_t:.2f} s, dask 1 worker {dask_t:.2f} s; "
          f"overhead {1e3 * (dask_t - local_t) / n:.1f} ms per cell")

    sb.sweep(client=client, **BIG_GRID)  # warm-up
    one_t, one_rows = best(args.repeat, lambda: sb.sweep(client=client, **BIG_GRID))
    client.close()
    c.close()
    c, client = cluster(2)
    sb.sweep(client=client, **BIG_GRID)  # warm-up
    two_t, two_rows = best(args.repeat, lambda: sb.sweep(client=client, **BIG_GRID))
    client.close()
    c.close()
    local1_t, local1_rows = best(1, lambda: sb.sweep(jobs=1, **BIG_GRID))
    assert len(one_rows) == len(two_rows) == len(local1_rows) == 1000
    assert all(same(a, b) for a, b in zip(two_rows, local1_rows)) and all(same(a, b) for a, b in zip(one_rows, local1_rows))
    print(f"1000-cell grid: local 1 thread {local1_t:.2f} s; dask 1 worker {one_t:.2f} s, 2 workers {two_t:.2f} s; "
          f"speed-up {one_t / two_t:.2f}x")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
