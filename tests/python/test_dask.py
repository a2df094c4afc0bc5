"""Distributed sweeps on a dask.distributed LocalCluster of 2 worker processes (loopback):
the rows are the local rows, and a worker killed mid-cell loses and duplicates nothing.

scripts/test-python installs the wheel's [dask] extra and sets SPRINGBENCH_TEST_DASK=1,
so there these tests run (a missing dask is then a failure, not a skip)."""

import csv
import math
import os
import pathlib
import signal
import threading
import time

import pytest

if os.environ.get("SPRINGBENCH_TEST_DASK"):
    import dask.distributed as distributed
else:
    distributed = pytest.importorskip("dask.distributed")

import springbench as sb

ROOT = pathlib.Path(__file__).resolve().parents[2]
WALL = {"wall_s", "wall_per_step_s", "wall_per_simulated_s"}


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    )
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def _same(a, b):
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def _assert_rows_equal(got, want):
    assert len(got) == len(want)
    for i, (g, w) in enumerate(zip(got, want)):
        assert list(g) == list(w), f"row {i}: columns differ"
        diff = {k: (g[k], w[k]) for k in g if k not in WALL and not _same(g[k], w[k])}
        assert not diff, f"row {i} ({w['method']}, dt {w['time_step_s']}, k {w['stiffness_n_per_m']}): {diff}"


def _cell_text(value, text):
    """Whether a row value is the baseline CSV's cell (empty: NaN or None)."""
    if text == "":
        return value is None or (isinstance(value, float) and math.isnan(value))
    if isinstance(value, str):
        return value == text
    return float(text) == float(value)


def test_the_default_sweep_on_dask_is_the_local_one(client):
    # The committed baseline is the default local sweep (crates/cli/tests/baseline.rs keeps
    # the CLI's rows byte-identical to it), so it stands for the local run here.
    with open(ROOT / "tests/baseline/sweep.csv", newline="") as f:
        want = list(csv.DictReader(f))
    got = sb.sweep(client=client)
    assert len(got) == len(want)
    for i, (g, w) in enumerate(zip(got, want)):
        assert list(g) == list(w)
        diff = {k: (g[k], w[k]) for k in w if k not in WALL and not _cell_text(g[k], w[k])}
        assert not diff, f"row {i} ({w['method']}, dt {w['time_step_s']}, k {w['stiffness_n_per_m']}): {diff}"


def test_a_small_sweep_and_stability_map_match_locally(client):
    grid = dict(methods=["xpbd", "backward-euler", "reference"], time_steps=[0.01], stiffnesses=[1e3, 1e4],
                horizon=5.0, reference_window=2.0)
    _assert_rows_equal(sb.sweep(client=client, **grid), sb.sweep(jobs=1, **grid))
    stab = dict(methods=["symplectic-euler", "pbd"], iterations=[1, 5], time_steps=[1e-3, 1e-2],
                stiffnesses=[1e2, 1e6], horizon=5.0)
    _assert_rows_equal(sb.stability_map(client=client, **stab), sb.stability_map(jobs=1, **stab))


def test_a_bad_grid_is_an_option_error_before_anything_is_submitted(client):
    with pytest.raises(sb.OptionError, match="time_step"):
        sb.sweep(time_steps=[-1.0], client=client)


# Cells of about a second each on a loaded core: a kill lands mid-cell.
KILL_GRID = dict(methods=["backward-euler", "admm-pd"], iterations={"backward-euler": [5, 10], "admm-pd": [50, 100]},
                 time_steps=[0.001], stiffnesses=[1e3, 1e4], horizon=8.0, reference_window=0.0, static_bias=False)


def test_a_worker_killed_mid_cell_loses_and_duplicates_nothing(client):
    want = sb.sweep(jobs=1, **KILL_GRID)
    pids = client.run(os.getpid)  # {worker address: pid}
    killed = {}

    def kill_one_busy_worker():
        # Wait until a worker is running a cell, and still running it a moment later
        # (mid-cell, not at its start or end), then SIGKILL its process.
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            busy = {a: [k for k in keys if "springbench-cell" in str(k)] for a, keys in client.processing().items()}
            for address, keys in busy.items():
                if address in pids and keys:
                    time.sleep(0.05)
                    if keys[0] in client.processing().get(address, ()):
                        os.kill(pids[address], signal.SIGKILL)
                        killed[address] = keys[0]
                        return
            time.sleep(0.01)

    killer = threading.Thread(target=kill_one_busy_worker)
    killer.start()
    got = sb.sweep(client=client, **KILL_GRID)
    killer.join()
    assert killed, "no worker was killed: the test did not test anything"
    # Every cell once, in grid order, with the local rows.
    _assert_rows_equal(got, want)
    # The killed cell really ran again: the scheduler moved it to processing twice.
    (key,) = killed.values()
    story = client.run_on_scheduler(lambda dask_scheduler: [list(t) for t in dask_scheduler.story(key)])
    assert sum(1 for t in story if t[2] == "processing") >= 2, story
    # The nanny restarts the killed worker: the cluster still has 2 workers for later tests.
    client.wait_for_workers(2, timeout=60)
