"""springbench.peers: the adapters against the peers' own scripts and exact equilibria.

pyPBD tests run when pyPBD is installed (scripts/test-python installs it and sets
SPRINGBENCH_TEST_PYPBD=1, making a missing pyPBD a failure); Newton's only with
SPRINGBENCH_TEST_PEERS=1 (its CPU kernels compile for minutes on a cold cache: see
docs/peers.md).
"""

import importlib
import json
import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import springbench as sb
from springbench import peers

HERE = pathlib.Path(__file__).resolve().parent

if os.environ.get("SPRINGBENCH_TEST_PYPBD") or os.environ.get("SPRINGBENCH_TEST_PEERS"):
    import pypbd  # noqa: F401 - a missing pyPBD is a failure here

HAVE_PYPBD = peers.available("pypbd-xpbd")
needs_pypbd = pytest.mark.skipif(not HAVE_PYPBD, reason="pyPBD 2.2.2 not installed (pip install './crates/py[peers]')")
needs_newton = pytest.mark.skipif(
    not os.environ.get("SPRINGBENCH_TEST_PEERS"),
    reason="Newton tests need SPRINGBENCH_TEST_PEERS=1 (warp's CPU kernel compile takes minutes)",
)


def sag(x):
    return -float(np.min(np.asarray(x)[:, 1]))


# ---- install hint (no peers needed) -------------------------------------------------


def test_missing_peer_says_how_to_install(monkeypatch):
    real = importlib.import_module

    def fail(name, *a, **k):
        if name in ("pypbd", "newton", "warp"):
            raise ImportError(f"No module named '{name}'")
        return real(name, *a, **k)

    monkeypatch.setattr(importlib, "import_module", fail)
    rope = sb.Scene.rope()
    for name in peers.names():
        assert not peers.available(name)
        with pytest.raises(sb.MethodError, match=r'pip install "\./crates/py\[peers\]"') as e:
            sb.run(rope, name, dt=0.01, horizon=0.1)
        assert name in str(e.value) and isinstance(e.value.__cause__, ImportError)
    with pytest.raises(sb.MethodError, match="pyPBD==2.2.2"):
        sb.sweep(methods=["xpbd", "pypbd-xpbd"], time_steps=[0.01], stiffnesses=[1e3], horizon=1)


def test_bad_peer_options_name_option_and_value():
    with pytest.raises(sb.OptionError, match="substeps = 0"):
        peers._check_options("newton-xpbd", {"substeps": 0})
    with pytest.raises(sb.OptionError, match="no option `tolerance`"):
        peers._check_options("pypbd-xpbd", {"tolerance": 1e-3})
    with pytest.raises(sb.OptionError, match="no iterations"):
        sb.run(sb.Scene.rope(), "newton-semi-implicit", dt=0.01, iterations=5)


def test_colouring_separates_every_spring():
    cloth = sb.Scene.cloth()
    c = peers.colouring(cloth.num_nodes, cloth.springs)
    i, j = cloth.springs[:, 0], cloth.springs[:, 1]
    assert np.all(c[i] != c[j])
    assert list(peers.colouring(10, sb.Scene.rope().springs)) == [0, 1] * 5


# ---- pyPBD ---------------------------------------------------------------------------


def direct_pypbd(spec, k, dt, steps, iterations, kind):
    out = subprocess.run(
        [sys.executable, str(HERE / "pypbd_direct.py"), spec, str(k), str(dt), str(steps), str(iterations), kind],
        capture_output=True, text=True, check=True, env=dict(os.environ, OMP_NUM_THREADS="1"),
    )
    return np.array(json.loads(out.stdout))


@needs_pypbd
@pytest.mark.parametrize("kind", ["xpbd", "pbd"])
@pytest.mark.parametrize("spec,k", [("rope", 1e3), ("rope", 1e6), ("cloth", 1e3)])
def test_pypbd_adapter_is_the_peers_own_script(kind, spec, k):
    """Ten steps through the adapter = the same ten steps of pyPBD driven directly,
    to float64 round-off (the adapter re-sends the state every step)."""
    scene = sb.Scene.from_spec(spec, k)
    theirs = direct_pypbd(spec, k, 0.01, 10, 20, kind)[:, : scene.dim]
    r = sb.run(scene, f"pypbd-{kind}", dt=0.01, iterations=20, horizon=0.1, record_every=1, stop_at_rest=False)
    assert len(r.positions) == 11
    np.testing.assert_allclose(r.positions[-1], theirs, rtol=0, atol=1e-13)


@needs_pypbd
def test_pypbd_xpbd_rest_sag_near_exact_at_soft_k():
    """k = 1e3, dt = 0.01, 20 Gauss-Seidel iterations: XPBD's iteration converges within
    the step at this compliance, so after 30 s (settled) the sag is the exact
    equilibrium's to 0.2 % (the rest is its static bias, docs/peers.md)."""
    rope = sb.Scene.rope(stiffness=1e3)
    exact = sag(sb.equilibrium(rope))
    r = sb.run(rope, "pypbd-xpbd", dt=0.01, iterations=20, horizon=30, stop_at_rest=False)
    assert r.outcome != "diverged"
    assert abs(sag(r.positions[-1]) - exact) < 2e-3 * exact


@needs_pypbd
def test_pypbd_refuses_what_it_cannot_represent():
    # Raised by the adapter's constructor: the run raises it as MethodError, message kept.
    rope = sb.Scene.rope()
    with pytest.raises(sb.SpringbenchError, match="Rayleigh"):
        sb.run(rope.with_damping(0.0, 0.1, 0.0), "pypbd-xpbd", dt=0.01, horizon=0.1)
    with pytest.raises(sb.SpringbenchError, match=r"springs\[0\].damping = 1.0"):
        sb.run(rope.with_damping(1.0, 0.0, 0.0), "pypbd-xpbd", dt=0.01, horizon=0.1)
    with pytest.raises(sb.SpringbenchError, match="gravity"):
        sb.run(sb.Scene.rope(gravity=1.62), "pypbd-xpbd", dt=0.01, horizon=0.1)


@needs_pypbd
def test_pypbd_worker_dies_with_its_parent():
    """The parent is SIGKILLed mid-run (no clean-up runs): its worker must not outlive it."""
    code = textwrap.dedent(
        """
        import os, sys, springbench as sb
        cls = sb.peers.method("pypbd-xpbd")
        inst = cls(sb.Scene.rope())
        x, v = inst.step(sb.Scene.rope().positions, 0 * sb.Scene.rope().positions, 0.01)
        print(inst.worker.proc.pid, flush=True)
        sys.stdin.read()
        """
    )
    parent = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    worker = int(parent.stdout.readline())
    os.kill(worker, 0)  # alive
    parent.kill()
    parent.wait()
    deadline = time.time() + 10
    while time.time() < deadline:
        try:
            os.kill(worker, 0)
        except ProcessLookupError:
            return
        try:  # a zombie whose parent is init is reaped by it; check /proc state too
            if open(f"/proc/{worker}/stat").read().split()[2] == "Z":
                return
        except FileNotFoundError:
            return
        time.sleep(0.1)
    pytest.fail(f"worker {worker} outlived its parent")


@needs_pypbd
def test_pypbd_worker_dies_on_ctrl_c():
    """Ctrl-C (SIGINT to the process group) ends both the parent and the worker."""
    code = textwrap.dedent(
        """
        import sys, springbench as sb
        cls = sb.peers.method("pypbd-xpbd")
        inst = cls(sb.Scene.rope())
        inst.step(sb.Scene.rope().positions, 0 * sb.Scene.rope().positions, 0.01)
        print(inst.worker.proc.pid, flush=True)
        sb.run(sb.Scene.rope(), cls, dt=0.001, horizon=1e4, stop_at_rest=False, max_steps=1e8)
        """
    )
    parent = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, start_new_session=True
    )
    worker = int(parent.stdout.readline())
    time.sleep(1.0)
    os.killpg(parent.pid, signal.SIGINT)
    parent.wait(timeout=20)
    time.sleep(0.5)
    with pytest.raises(ProcessLookupError):
        os.kill(worker, 0)


@needs_pypbd
def test_sweep_with_pypbd_names_and_marks_rows():
    rows = sb.sweep(
        methods=["xpbd", "pypbd-xpbd"], iterations={"xpbd": [5], "pypbd-xpbd": [5, 20]},
        time_steps=[0.01], stiffnesses=[1e3], horizon=2, reference_window=0,
    )
    got = [(r["method"], r["iterations"], r["peer"], r["precision"], r["custom"]) for r in rows]
    assert got == [
        ("xpbd", 5, "", "float64", False),
        ("pypbd-xpbd", 5, "pyPBD 2.2.2", "float64", True),
        ("pypbd-xpbd", 20, "pyPBD 2.2.2", "float64", True),
    ]


# ---- Newton --------------------------------------------------------------------------


@needs_newton
@pytest.mark.parametrize("solver", ["xpbd", "vbd", "semi-implicit"])
@pytest.mark.parametrize("spec,k,dt", [("rope", 1e3, 0.01), ("rope", 1e6, 1e-4), ("cloth", 1e3, 0.001)])
def test_newton_adapter_is_the_peers_own_script(solver, spec, k, dt):
    """Ten steps through the adapter = Newton driven directly, to float32 round-off (the
    adapter rounds the state to float32 on the way in, which Newton's state already is).
    dt is one where none of the three diverges in ten steps (a diverged run stops early:
    the explicit semi-implicit Euler needs omega dt < 2, and Newton's XPBD blows up on the
    cloth at dt = 0.01, docs/peers.md). Round-off: the adapter gives Newton the scene's
    rest lengths (rounded to float32), the direct script lets Newton compute them from the
    float32 positions; they differ by an ulp, which ten steps of the cloth grow to a few
    ulps of the positions: the bound is 16 float32 ulps of the scene's size."""
    sys.path.insert(0, str(HERE))
    import newton_direct

    scene = sb.Scene.from_spec(spec, k)
    theirs = newton_direct.steps(scene, "semi" if solver == "semi-implicit" else solver, dt, 10, 20)
    options = {} if solver == "semi-implicit" else {"iterations": 20}
    r = sb.run(scene, f"newton-{solver}", dt=dt, horizon=10 * dt, record_every=1, stop_at_rest=False, **options)
    assert len(r.positions) == 11 and r.outcome != "diverged"
    scale = max(1.0, float(np.abs(theirs).max()))
    np.testing.assert_allclose(r.positions[-1], theirs[:, : scene.dim], rtol=0, atol=16 * np.finfo(np.float32).eps * scale)


@needs_newton
def test_newton_vbd_rest_sag_is_exact_to_float32():
    """VBD's fixed point is the equilibrium (its local Newton solves the same energy):
    at k = 1e6 its rest sag is exact to float32 round-off of the shape (1e-4 relative)."""
    rope = sb.Scene.rope(stiffness=1e6)
    exact = sag(sb.equilibrium(rope))
    r = sb.run(rope, "newton-vbd", dt=0.01, iterations=20, horizon=30, stop_at_rest=False)
    assert r.outcome != "diverged"
    assert abs(sag(r.positions[-1]) - exact) < 1e-4 * exact


@needs_pypbd
@pytest.mark.parametrize("ours,theirs", [("xpbd", "pypbd-xpbd"), ("pbd", "pypbd-pbd")])
@pytest.mark.parametrize("k", [1e3, 1e6])
def test_pypbd_is_our_method_in_coloured_order(ours, theirs, k):
    """pyPBD projects its distance constraints group by group (SimulationModel::
    initConstraintGroups: no two constraints of a group share a particle), the rope's
    even springs then its odd ones: exactly our `order = coloured`. Five steps agree to
    float64 round-off; in serial order they do not (docs/peers.md)."""
    rope = sb.Scene.rope(stiffness=k)
    kw = dict(horizon=0.05, record_every=1, stop_at_rest=False)
    a = sb.run(rope, ours, 0.01, 20, order="coloured", **kw).positions
    b = sb.run(rope, theirs, 0.01, 20, **kw).positions
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-15)
    serial = sb.run(rope, ours, 0.01, 20, order="serial", **kw).positions
    assert np.abs(serial - b).max() > 1e-9  # 3e-8 m at k = 1e3 (xpbd), 0.2 mm at 1e6


# ---- the study's grid ------------------------------------------------------------------


@needs_pypbd
def test_pypbd_on_the_studys_grid():
    """The study's grid (the 10-node rope, dt 0.1, 0.01, 0.001 s x k 1e3, 1e6 N/m, its
    horizon and reference window) with pyPBD's two methods at the study's middle count,
    20 iterations. What pyPBD's code says, checked on every cell: its PBD
    (PositionBasedDynamics.cpp:29, dx = s n (d - l0)/(w1 + w2), s = 1) never reads k, so
    its runs at k = 1e3 and 1e6 are the same (the same steps, kinetic energy, time to
    rest; the errors differ, each against its k's equilibrium); its XPBD at 20 iterations, dt 0.001,
    k 1e3 is within 0.1 mm of the exact equilibrium at rest (alpha = 1/(k h^2) small
    against the masses: nearly converged), and at k = 1e6, dt 0.01 it diverges (red-black
    Gauss-Seidel on the chain, docs/peers.md) where our serial xpbd comes to rest."""
    rows = sb.sweep(methods=["xpbd", "pypbd-xpbd", "pypbd-pbd"],
                    iterations={"xpbd": [20], "pypbd-xpbd": [20], "pypbd-pbd": [20]})
    assert len(rows) == 3 * 3 * 2
    cell = {(r["method"], r["time_step_s"], r["stiffness_n_per_m"]): r for r in rows}
    assert {r["peer"] for r in rows} == {"", "pyPBD 2.2.2"}
    for dt in (0.1, 0.01, 0.001):
        soft, stiff = cell[("pypbd-pbd", dt, 1e3)], cell[("pypbd-pbd", dt, 1e6)]
        # Kinetic energy and timing (k-free); the errors are against each k's own equilibrium.
        for column in ("outcome", "steps", "time_to_rest_s", "ek_first_peak_j", "ek_peak_count"):
            assert soft[column] == stiff[column], (dt, column, soft[column], stiff[column])
    best = cell[("pypbd-xpbd", 0.001, 1e3)]
    assert best["outcome"] == "rest" and best["static_bias_max_m"] < 1e-4
    assert cell[("pypbd-xpbd", 0.01, 1e6)]["outcome"] == "diverged"
    assert cell[("xpbd", 0.01, 1e6)]["outcome"] == "rest"
