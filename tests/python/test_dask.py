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
# The timing columns: wall and CPU time differ between any two runs.
WALL = {"wall_s", "wall_per_step_s", "wall_per_simulated_s", "cpu_s", "cpu_per_simulated_s"}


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
        # Columns added since the baseline was recorded (static_status, trajectory_error_*)
        # are new ones, as crates/cli/tests/baseline.rs allows; the baseline's keep their order.
        assert [c for c in g if c in w] == list(w)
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


# ---- the peers on Dask ----------------------------------------------------------------
# pyPBD's Simulation is a process singleton: each adapter instance runs its own worker
# process, here started on the Dask worker. scripts/test-python installs pyPBD and sets
# SPRINGBENCH_TEST_PYPBD=1 (a missing pyPBD is then a failure, not a skip).

if os.environ.get("SPRINGBENCH_TEST_PYPBD"):
    import pypbd  # noqa: F401

needs_pypbd = pytest.mark.skipif(not sb.peers.available("pypbd-xpbd"), reason="pyPBD 2.2.2 not installed")

# dt 0.1 and 0.01 s (not 0.001): the same 16 cells and orders in a tenth of the steps, since
# pyPBD's cells step through a worker process (4.8 min under load with 0.001 s; CI time).
PEER_GRID = dict(methods=["xpbd", "pypbd-xpbd", "pypbd-pbd"], iterations={"xpbd": [20], "pypbd-xpbd": [1, 20]},
                 time_steps=[0.1, 0.01], stiffnesses=[1e3, 1e6], horizon=3.0, reference_window=1.0)


@needs_pypbd
def test_a_sweep_with_pypbd_on_dask_is_the_local_sweep(client):
    want = sb.sweep(jobs=1, **PEER_GRID)
    with distributed.get_task_stream(client) as stream:
        got = sb.sweep(client=client, **PEER_GRID)
    _assert_rows_equal(got, want)
    # 2 stiffnesses x (xpbd 1 count + pypbd-xpbd 2 + pypbd-pbd 1) x 2 time steps, in the local order.
    assert len(got) == 16
    assert [r["method"] for r in got[:8]] == ["xpbd"] * 2 + ["pypbd-xpbd"] * 4 + ["pypbd-pbd"] * 2
    assert [r["peer"] for r in got[:8]] == [""] * 2 + ["pyPBD 2.2.2"] * 6
    assert [r["iterations"] for r in got[2:6]] == [1, 1, 20, 20]
    # The peer cells ran as tasks on the workers: 3 classes x 2 k, one task each.
    keys = [str(t["key"]) for t in stream.data if "springbench-peer" in str(t["key"])]
    assert len(keys) == 6, keys
    # Ours went through the core's Dask sweep (its cell tasks), not a local run.
    assert any("springbench-cell" in str(t["key"]) for t in stream.data)


@needs_pypbd
def test_peers_only_and_without_split_axes_on_dask(client):
    # No stiffness axis given: one task per peer class, over the default stiffnesses.
    grid = dict(methods=["pypbd-xpbd"], time_steps=[0.01], horizon=2.0, reference_window=0.5, static_bias=False)
    got = sb.sweep(client=client, **grid)
    _assert_rows_equal(got, sb.sweep(jobs=1, **grid))
    assert {r["stiffness_n_per_m"] for r in got} == {1e3, 1e6}


@needs_pypbd
def test_a_bad_peer_grid_on_dask_is_an_option_error(client):
    with pytest.raises(sb.OptionError, match="time_step"):
        sb.sweep(methods=["pypbd-xpbd"], time_steps=[-1.0], stiffnesses=[1e3], client=client)
    with pytest.raises(sb.OptionError, match="substeps = 0"):
        sb.sweep(methods=["xpbd", "pypbd-xpbd"], time_steps=[0.01], stiffnesses=[1e3], client=client,
                 peer_options={"pypbd-xpbd": {"substeps": 0}})


# Peer cells of about a second each (a pipe round trip per step): a kill lands mid-cell.
PEER_KILL_GRID = dict(methods=["pypbd-xpbd"], iterations={"pypbd-xpbd": [5, 20]}, time_steps=[0.001],
                      stiffnesses=[1e3, 1e4], horizon=6.0, reference_window=0.0, static_bias=False)


@needs_pypbd
def test_a_worker_killed_mid_peer_cell_loses_and_duplicates_nothing(client):
    want = sb.sweep(jobs=1, **PEER_KILL_GRID)
    client.wait_for_workers(2, timeout=60)
    pids = client.run(os.getpid)
    killed = {}

    def kill_one_busy_worker():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            busy = {a: [k for k in keys if "springbench-peer" in str(k)] for a, keys in client.processing().items()}
            for address, keys in busy.items():
                if address in pids and keys:
                    time.sleep(0.2)
                    if keys[0] in client.processing().get(address, ()):
                        os.kill(pids[address], signal.SIGKILL)
                        killed[address] = keys[0]
                        return
            time.sleep(0.01)

    killer = threading.Thread(target=kill_one_busy_worker)
    killer.start()
    got = sb.sweep(client=client, **PEER_KILL_GRID)
    killer.join()
    assert killed, "no worker was killed: the test did not test anything"
    _assert_rows_equal(got, want)
    (key,) = killed.values()
    story = client.run_on_scheduler(lambda dask_scheduler: [list(t) for t in dask_scheduler.story(key)])
    assert sum(1 for t in story if t[2] == "processing") >= 2, story
    client.wait_for_workers(2, timeout=60)
