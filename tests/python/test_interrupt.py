"""Ctrl-C from Python (issue 23, item 4) and the resource limits from Python (item 3).

Each long call is started on the main thread; a timer thread sends SIGINT to the process
~0.3 s later, as Ctrl-C does. The call must raise KeyboardInterrupt (the default SIGINT
handler's) promptly; the measured delay from the signal to the exception is printed
(`pytest -s` shows it) and asserted below a margin-safe 2 s (the goal is < 0.5 s: the
waiting thread runs the signal handlers every 20 ms and the core polls its cancel flag
every 16 steps). Each call is sized to run for many seconds if not interrupted, and a
call that finishes before the signal fails the test: it cannot pass without stopping.
"""

import os
import signal
import threading
import time

import numpy as np
import pytest

import springbench as sb

SIGNAL_AFTER_S = 0.3
MARGIN_S = 2.0

# A 10-node rope under XPBD at dt = 1e-5 s: 20 sweeps a step, about a microsecond a
# step on this machine, so 100 s of simulated time is ten million steps (many seconds).
LONG = dict(dt=1e-5, horizon=100.0)


def interrupt_delay(call):
    """Runs `call()` with a SIGINT sent after SIGNAL_AFTER_S; returns the delay (s) from
    the signal to the KeyboardInterrupt."""
    sent = {}

    def send():
        sent["at"] = time.perf_counter()
        os.kill(os.getpid(), signal.SIGINT)

    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    timer = threading.Timer(SIGNAL_AFTER_S, send)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            call()
        caught = time.perf_counter()
    finally:
        timer.cancel()
    assert "at" in sent, "the call ended before the signal was sent: it is too short to test"
    return caught - sent["at"]


def report(name, delay):
    print(f"\nKeyboardInterrupt in {name}: {delay * 1000:.0f} ms after SIGINT")
    assert delay < MARGIN_S, f"{name}: KeyboardInterrupt {delay:.3f} s after SIGINT"


def test_run_is_interrupted():
    scene = sb.Scene.rope()
    delay = interrupt_delay(lambda: sb.run(scene, "xpbd", stop_at_rest=False, **LONG))
    report("springbench.run", delay)


def test_simulation_step_is_interrupted_and_keeps_its_steps():
    sim = sb.Simulation(sb.Scene.rope(), "xpbd", dt=1e-5)
    delay = interrupt_delay(lambda: sim.step(10_000_000))
    report("Simulation.step", delay)
    # The state is that of the last step taken: some, not all, steps were made.
    assert 0 < sim.steps < 10_000_000
    assert np.isfinite(sim.positions).all()


def test_sweep_is_interrupted():
    delay = interrupt_delay(lambda: sb.sweep(methods=["xpbd"], time_steps=[1e-5], stiffnesses=[1e3], horizon=100.0,
                                             reference_window=0.0, static_bias=False, jobs=1))
    report("springbench.sweep", delay)


def test_stability_map_is_interrupted():
    delay = interrupt_delay(lambda: sb.stability_map(methods=["xpbd"], iterations=[20], time_steps=[1e-5],
                                                     stiffnesses=[1e3], horizon=100.0, jobs=1))
    report("springbench.stability_map", delay)


def test_equilibrium_is_interrupted():
    # Newton on a 25 x 25 x 25 block: each iteration factors a 47k-unknown system (seconds);
    # the exception is raised at once, the solver stopping after the factorisation in progress.
    scene = sb.Scene.from_spec("block:n=25")
    delay = interrupt_delay(lambda: sb.equilibrium(scene))
    report("springbench.equilibrium", delay)


def test_animate_is_interrupted(tmp_path):
    delay = interrupt_delay(lambda: sb.animate(tmp_path / "long.gif", methods=["xpbd"], time_steps=[1e-5],
                                               duration=50.0, ghost=False, width=96, height=96))
    report("springbench.animate", delay)
    assert not (tmp_path / "long.gif").exists()


class _SlowPythonMethod:
    """Symplectic Euler on the rope in numpy: a custom method, stepping with the GIL."""
    name = "slow-python"

    def __init__(self, scene):
        self.free = np.array([not p for p in scene.pinned])

    def step(self, x, v, dt):
        v = v.copy()
        v[self.free, 1] -= 9.81 * dt
        return x + dt * v, v


def test_run_of_a_python_method_is_interrupted_as_keyboard_interrupt():
    scene = sb.Scene.rope()
    delay = interrupt_delay(lambda: sb.run(scene, _SlowPythonMethod, stop_at_rest=False, **LONG))
    report("springbench.run (Python method)", delay)


def test_a_keyboard_interrupt_raised_by_a_python_method_stays_one():
    class Raises:
        name = "raises"

        def __init__(self, scene):
            pass

        def step(self, x, v, dt):
            raise KeyboardInterrupt("from the method")

    with pytest.raises(KeyboardInterrupt, match="from the method"):
        sb.run(sb.Scene.rope(), Raises, dt=0.01)
    with pytest.raises(KeyboardInterrupt, match="from the method"):
        sb.sweep(methods=[Raises], time_steps=[0.01], stiffnesses=[1e3], jobs=1)


# --- limits from Python: the same as the CLI's and sweep files' -------------------------

LIMITS = [
    ("run iterations 1e12", lambda: sb.run(sb.Scene.rope(), "xpbd", dt=0.01, iterations=10**12),
     r"work of xpbd \(steps 6\.000e3 at time step 0\.01 s x 1\.000e12 iterations per step.*above the limit of "
     r"1\.000e10 \(raise with --max-work, or max_work= in Python\)"),
    ("run substeps 1e9", lambda: sb.run(sb.Scene.rope(), "xpbd", dt=0.01, substeps=10**9),
     r"work of xpbd .* 2\.000e10 iterations per step"),
    ("run max_work", lambda: sb.run(sb.Scene.rope(), "backward-euler", dt=0.001, max_work=1e3),
     r"work of backward-euler .*above the limit of 1\.000e3"),
    ("run anderson window", lambda: sb.run(sb.Scene.rope(), "fast-mass-spring", dt=0.01, acceleration="anderson",
                                           anderson_window=10**9),
     r"memory of the run of fast-mass-spring: estimated .* PiB, above the limit of 8\.0 GiB"),
    ("run L-BFGS history", lambda: sb.run(sb.Scene.rope(), "quasi-newton", dt=0.01, history=10**10),
     r"memory of the run of quasi-newton: estimated 2\.5 TiB"),
    ("run reference k 1e12", lambda: sb.run(sb.Scene.rope(stiffness=1e12), "reference", dt=0.1, scheme="rk4"),
     r"work of reference .*3\.162e7 iterations per step"),
    ("sweep iterations 1e12", lambda: sb.sweep(methods=["xpbd"], iterations={"xpbd": [10**12]}, time_steps=[0.01]),
     r"work of xpbd .*1\.000e12 iterations per step"),
    ("sweep jobs 1000", lambda: sb.sweep(methods=["xpbd"], time_steps=[0.01], jobs=1000),
     r"jobs \(worker threads\): estimated 1000, above the limit of 256"),
    ("stability map max_work", lambda: sb.stability_map(methods=["xpbd"], iterations=[100], time_steps=[1e-4],
                                                        stiffnesses=[1e3], max_work=1e6),
     r"work of xpbd .*above the limit of 1\.000e6"),
    ("equilibrium fill-in", lambda: sb.equilibrium(sb.Scene.from_spec("block:n=12"), max_memory=0.01),
     r"memory of the exact equilibrium \(Newton's factor with fill-in\): estimated .* MiB, above the limit of "
     r"10\.2 MiB"),
    ("max_work 0", lambda: sb.run(sb.Scene.rope(), "xpbd", dt=0.01, max_work=0),
     r"invalid max_work = 0: must be a finite number >= 1"),
]


@pytest.mark.parametrize("name, call, message", LIMITS, ids=[c[0] for c in LIMITS])
def test_limits_are_refused_before_running(name, call, message):
    start = time.perf_counter()
    with pytest.raises(sb.OptionError, match=message) as e:
        call()
    print(f"\n{name}: OptionError: {e.value}")
    # Refused up front, not after spending the work.
    assert time.perf_counter() - start < 5.0
