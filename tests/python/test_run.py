"""run(), equilibrium(), RunResult; equality with the CLI; threads."""

import json
import math
import shutil
import subprocess
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import springbench as sb

SUMMARY_FIELDS = [
    "method", "time_step_s", "iterations", "steps", "simulated_s", "outcome", "diverged_at_s", "divergence",
    "time_to_rest_s", "rest_threshold_j", "kinetic_energy_j", "positions_m", "error_max_m", "error_rms_m", "equilibrium_error",
    "mean_iterations",
    "max_residual", "max_violation_m", "wall_s", "wall_per_step_s",
]  # fmt: skip
WALL = {"wall_s", "wall_per_step_s"}
NAN_WHEN_MISSING = {"diverged_at_s", "time_to_rest_s", "error_max_m", "error_rms_m", "max_residual"}


def without_wall(summary):
    return {k: v for k, v in summary.items() if k not in WALL}


def test_study_rope_comes_to_rest():
    assert sb.run(sb.Scene.rope(stiffness=1e6), "backward-euler", dt=0.001, iterations=5).outcome == "rest"


def test_result_attributes_shapes_and_dtypes():
    scene = sb.Scene.rope()
    r = sb.run(scene, "xpbd", 0.01, iterations=20)
    assert isinstance(r, sb.RunResult)
    assert r.method == "xpbd" and r.time_step_s == 0.01 and r.iterations == 20
    assert r.outcome in ("rest", "horizon") and math.isnan(r.diverged_at_s) and r.divergence is None
    n = r.steps + 1
    for series in (r.time_s, r.kinetic_j, r.elastic_j, r.gravity_j):
        assert series.shape == (n,) and series.dtype == np.float64
    assert r.time_s[0] == 0.0 and r.time_s[-1] == r.simulated_s
    assert r.kinetic_j[-1] == r.kinetic_energy_j
    frames = r.frame_time_s.shape[0]
    assert r.positions.shape == (frames, 10, 2) and r.positions.dtype == np.float64
    assert r.frame_time_s[-1] == r.simulated_s
    np.testing.assert_array_equal(r.positions[0], scene.positions)
    np.testing.assert_array_equal(r.positions[-1], r.positions_m)
    assert r.positions_m.shape == (10, 2) and r.positions_m.dtype == np.float64
    s = r.summary()
    assert list(s) == SUMMARY_FIELDS
    assert s["positions_m"] == r.positions_m.tolist()
    for k in SUMMARY_FIELDS:
        if k in NAN_WHEN_MISSING and s[k] is None:
            # An undefined number is NaN as an attribute, null (None) in the JSON summary.
            assert math.isnan(getattr(r, k)), k
        elif k not in ("positions_m", "equilibrium_error"):  # the JSON's only, no attribute
            assert getattr(r, k) == s[k], k
    json.dumps(s)
    assert r.wall_s >= 0 and r.mean_iterations == 20


def test_run_errors():
    scene = sb.Scene.rope()
    with pytest.raises(sb.OptionError, match="unknown method `nope`"):
        sb.run(scene, "nope", 0.01)
    with pytest.raises(sb.OptionError, match="unknown field `foo`"):
        sb.run(scene, "xpbd", 0.01, foo=True)
    for dt in (0.0, -1.0):
        with pytest.raises(sb.OptionError, match="invalid time_step"):
            sb.run(scene, "xpbd", dt)
    with pytest.raises(sb.OptionError, match="invalid horizon = 0"):
        sb.run(scene, "xpbd", 0.01, horizon=0.0)
    with pytest.raises(sb.OptionError, match="invalid settle = -1"):
        sb.run(scene, "xpbd", 0.01, settle=-1.0)
    with pytest.raises(sb.OptionError, match="invalid record_every = 0"):
        sb.run(scene, "xpbd", 0.01, record_every=0)
    with pytest.raises(sb.OptionError, match="invalid record_every = -2"):
        sb.run(scene, "xpbd", 0.01, record_every=-2)


def test_divergence_is_an_outcome():
    r = sb.run(sb.Scene.rope(stiffness=1e6), "symplectic-euler", 0.01, horizon=5.0)
    assert r.outcome == "diverged" and r.diverged_at_s > 0 and r.divergence
    # It never came to rest: NaN as an attribute, None in the summary.
    assert math.isnan(r.time_to_rest_s) and r.summary()["time_to_rest_s"] is None
    assert np.isfinite(r.positions_m).all()


def test_equilibrium():
    for dim in (2, 3):
        scene = sb.Scene.rope(stiffness=1e6, dim=dim)
        x = sb.equilibrium(scene)
        assert x.shape == (10, dim) and x.dtype == np.float64
        np.testing.assert_array_equal(x[[0, 9]], scene.positions[[0, 9]])
        assert x[:, 1].min() < 0
        r = sb.run(scene, "backward-euler", 0.001)
        err = np.linalg.norm(r.positions_m - x, axis=1)
        assert err.max() == r.error_max_m
        assert math.sqrt(np.mean(err**2)) == pytest.approx(r.error_rms_m, rel=1e-12)


# ---------------------------------------------------------------- the CLI agrees ----

CLI_CASES = [
    (dict(method="backward-euler", dt=0.001, iterations=5, stiffness=1e6), {}),
    (dict(method="xpbd", dt=0.01, iterations=20), {"substeps": 2}),
    (dict(method="pbd", dt=0.01, iterations=10, nodes=6, dim=3, stiffness=1e4), {}),
    (dict(method="fast-mass-spring", dt=0.02, horizon=3.0, stop_at_rest=False, record_every=5), {}),
    (dict(method="symplectic-euler", dt=0.01, stiffness=1e6, horizon=5.0), {}),
    (dict(method="backward-euler", dt=0.005, iterations=2, total_mass=0.5, span=0.8, pinned=[0, 4]), {"line_search": True}),
]  # fmt: skip

SCENE_KEYS = ("nodes", "stiffness", "dim", "total_mass", "span", "pinned")


@pytest.fixture(scope="module")
def cli(repo_root):
    if shutil.which("cargo") is None:
        pytest.skip("cargo is not available")
    command = ["cargo", "run", "--release", "-q", "--"]
    # The first call may compile the CLI (minutes on a cold target dir).
    warm = subprocess.run([*command, "methods"], cwd=repo_root, capture_output=True, text=True, timeout=1800)
    assert warm.returncode == 0, warm.stderr

    def call(args):
        out = subprocess.run(
            [*command, "run", *args, "--json"], cwd=repo_root, capture_output=True, text=True, timeout=600
        )
        assert out.returncode == 0, out.stderr
        return json.loads(out.stdout)

    return call


def cli_args(case, options):
    args = []
    for key, value in case.items():
        if key == "stop_at_rest":
            if not value:
                args.append("--no-stop-at-rest")
        elif key == "pinned":
            args += ["--pinned", ",".join(map(str, value))]
        else:
            args += ["--" + key.replace("_", "-"), repr(value) if isinstance(value, float) else str(value)]
    for name, value in options.items():
        args += ["--option", f"{name}={str(value).lower() if isinstance(value, bool) else value}"]
    return args


@pytest.mark.parametrize("case, options", CLI_CASES)
def test_python_run_equals_cli_json(cli, case, options):
    expected = cli(cli_args(case, options))
    scene = sb.Scene.rope(**{k: v for k, v in case.items() if k in SCENE_KEYS})
    run_args = {k: v for k, v in case.items() if k not in SCENE_KEYS and k not in ("method", "dt")}
    result = sb.run(scene, case["method"], case["dt"], **run_args, **options)
    got = result.summary()
    assert list(got) == list(expected)
    assert without_wall(got) == without_wall(expected)  # floats compared exactly
    np.testing.assert_array_equal(result.positions_m, np.array(expected["positions_m"]))


# ------------------------------------------------------------------------ threads ----

THREAD_CASES = [
    ("backward-euler", 0.001, 5, 1e6),
    ("xpbd", 0.01, 20, 1e3),
    ("admm-pd", 0.005, 10, 1e5),
    ("pbd", 0.002, 40, 1e4),
]


def one_run(case):
    method, dt, iterations, k = case
    r = sb.run(sb.Scene.rope(nodes=30, stiffness=k), method, dt, iterations=iterations)
    return without_wall(r.summary()), r.kinetic_j, r.positions


def test_threads_equal_sequential():
    sequential = [one_run(c) for c in THREAD_CASES]
    with ThreadPoolExecutor(max_workers=4) as pool:
        threaded = list(pool.map(one_run, THREAD_CASES))
    for (s1, k1, p1), (s2, k2, p2) in zip(sequential, threaded):
        assert s1 == s2
        np.testing.assert_array_equal(k1, k2)
        np.testing.assert_array_equal(p1, p2)


def test_simulations_in_threads_equal_sequential():
    scene = sb.Scene.rope(nodes=20, stiffness=1e4)

    def stepped(method):
        sim = sb.Simulation(scene, method, 0.005)
        for _ in range(20):
            sim.step(10)
        return sim.positions, sim.velocities

    methods = ["backward-euler", "xpbd", "fast-mass-spring", "admm-pd"]
    sequential = [stepped(m) for m in methods]
    with ThreadPoolExecutor(max_workers=4) as pool:
        threaded = list(pool.map(stepped, methods))
    for (x1, v1), (x2, v2) in zip(sequential, threaded):
        np.testing.assert_array_equal(x1, x2)
        np.testing.assert_array_equal(v1, v2)


def test_one_simulation_shared_by_threads():
    scene = sb.Scene.rope()
    shared = sb.Simulation(scene, "xpbd", 0.01)
    with ThreadPoolExecutor(max_workers=4) as pool:
        list(pool.map(lambda _: shared.step(25), range(4)))
    alone = sb.Simulation(scene, "xpbd", 0.01)
    alone.step(100)
    assert shared.steps == 100
    np.testing.assert_array_equal(shared.positions, alone.positions)


def test_run_releases_the_gil():
    scene = sb.Scene.rope(nodes=200, stiffness=1e5)
    started = time.perf_counter()
    sb.run(scene, "backward-euler", 0.001, iterations=5, horizon=0.3, stop_at_rest=False)
    alone = time.perf_counter() - started
    worker = threading.Thread(
        target=sb.run,
        args=(scene, "backward-euler", 0.001),
        kwargs=dict(iterations=5, horizon=0.3 * max(1.0, 0.6 / alone), stop_at_rest=False),
    )
    ticks = []
    worker.start()
    while worker.is_alive():
        ticks.append(time.perf_counter())
        time.sleep(0.001)
    worker.join()
    assert len(ticks) > 10
    longest_gap = max(b - a for a, b in zip(ticks, ticks[1:]))
    # With the GIL held this thread would stall for the whole run (>= 0.6 s).
    assert longest_gap < 0.3
