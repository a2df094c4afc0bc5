"""The Python stepper refuses what `run` refuses and classifies divergence like it; resource
limits are errors within seconds, never aborts."""

import json
import subprocess
import time

import numpy as np
import pytest

import springbench


def test_set_state_refuses_a_moved_pinned_node():
    sim = springbench.Simulation(springbench.Scene.rope(), "fast-mass-spring", dt=0.01)
    x = sim.positions
    x[0, 1] = 0.5  # node 0 is pinned
    with pytest.raises(springbench.SpringbenchError) as caught:
        sim.set_state(x)
    assert "state of pinned node 0" in str(caught.value)
    assert "a pinned node must stay at its scene position" in str(caught.value)
    v = np.zeros_like(x)
    v[9, 0] = 1.0  # node 9 is pinned: a velocity on it is refused too
    with pytest.raises(springbench.SpringbenchError):
        sim.set_state(sim.positions, v)
    # A free node may move.
    x = sim.positions
    x[4, 1] = -0.1
    sim.set_state(x)
    assert sim.positions[4, 1] == -0.1


def test_python_and_cli_classify_the_same_diverging_run_identically(repo_root):
    scene = springbench.Scene.rope(stiffness=1e6)
    result = springbench.run(scene, "symplectic-euler", dt=0.01)
    assert result.outcome == "diverged"
    sim = springbench.Simulation(scene, "symplectic-euler", dt=0.01)
    with pytest.raises(springbench.SolverError) as caught:
        sim.step(10_000)
    assert str(caught.value) == f"diverged at t = {result.diverged_at_s} s: {result.divergence}"
    cli = subprocess.run(
        ["cargo", "run", "--release", "--quiet", "--", "run", "--method", "symplectic-euler", "--dt", "0.01",
         "--stiffness", "1e6", "--json"],
        cwd=repo_root, capture_output=True, text=True, check=True,
    )
    summary = json.loads(cli.stdout)
    assert (summary["outcome"], summary["diverged_at_s"], summary["divergence"]) == (
        result.outcome, result.diverged_at_s, result.divergence)


def test_resource_limits_are_errors_within_seconds():
    start = time.monotonic()
    with pytest.raises(springbench.SpringbenchError, match="rope of 2000000000 nodes"):
        springbench.Scene.rope(nodes=2_000_000_000)
    with pytest.raises(springbench.SpringbenchError, match="steps"):
        springbench.run(springbench.Scene.rope(), "backward-euler", dt=1e-12)
    with pytest.raises(springbench.SpringbenchError, match="steps"):
        springbench.sweep(time_steps=[1e-12])
    assert time.monotonic() - start < 10
    # The override lets a user through.
    with pytest.raises(springbench.OptionError, match="2.000e4"):
        springbench.run(springbench.Scene.rope(), "symplectic-euler", dt=0.001, horizon=20, max_steps=1e4)
    r = springbench.run(springbench.Scene.rope(), "symplectic-euler", dt=0.001, horizon=2, max_steps=1e5)
    assert r.steps == 2000
    with pytest.raises(springbench.OptionError, match="max_memory = 0"):
        springbench.run(springbench.Scene.rope(), "xpbd", dt=0.01, max_memory=0)
