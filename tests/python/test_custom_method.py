"""Bring your own method: a Python class with step(positions, velocities, dt) runs
through run, sweep and stability_map like a built-in method, checked by the same
divergence rules, and its failures are reported, never swallowed."""

import math
import pathlib
import runpy
import time

import numpy as np
import pytest

import springbench as sb

EXAMPLE = pathlib.Path(__file__).resolve().parents[2] / "crates/py/examples/custom_method.py"
PySymplecticEuler = runpy.run_path(str(EXAMPLE))["PySymplecticEuler"]
NAME = PySymplecticEuler.name


def _same_rows(mine, builtin):
    """The rows of the Python method equal the built-in's but for the method, the
    `custom` mark and the wall and CPU times."""
    assert len(mine) == len(builtin)
    for a, b in zip(mine, builtin):
        assert a["method"] == NAME and a["custom"] is True
        assert b["method"] == "symplectic-euler" and b["custom"] is False
        for key, value in a.items():
            if key in ("method", "custom") or key.startswith("wall") or key.startswith("cpu_"):
                continue
            other = b[key]
            if isinstance(value, float) and math.isnan(value):
                assert math.isnan(other), key
            else:
                assert value == other, key


def test_python_symplectic_euler_equals_the_builtin_bit_for_bit():
    scene = sb.Scene.rope(stiffness=1e3)
    mine = sb.run(scene, PySymplecticEuler, dt=0.001, horizon=10)
    builtin = sb.run(scene, "symplectic-euler", dt=0.001, horizon=10)
    assert mine.method == NAME and mine.outcome == builtin.outcome == "horizon"
    assert mine.steps == builtin.steps == 10_000
    assert np.abs(mine.positions_m - builtin.positions_m).max() <= 1e-12
    assert np.array_equal(mine.positions, builtin.positions)  # every frame, bit for bit
    assert np.array_equal(mine.kinetic_j, builtin.kinetic_j)
    assert mine.error_max_m == builtin.error_max_m


def test_run_to_rest_from_the_equilibrium():
    rope = sb.Scene.rope(stiffness=1e3)
    scene = sb.Scene(sb.equilibrium(rope), rope.masses, rope.springs, rope.rest_lengths, rope.stiffness,
                     pinned=rope.pinned)
    mine = sb.run(scene, PySymplecticEuler, dt=0.001)
    builtin = sb.run(scene, "symplectic-euler", dt=0.001)
    assert mine.outcome == builtin.outcome == "rest"
    assert mine.steps == builtin.steps
    assert np.array_equal(mine.positions_m, builtin.positions_m)


def test_sweep_rows_equal_the_builtins_and_are_marked_custom():
    grid = dict(time_steps=[0.01, 0.001], stiffnesses=[1e3, 1e6], horizon=2, reference_window=1)
    mine = sb.sweep(methods=[PySymplecticEuler], **grid, jobs=2)
    builtin = sb.sweep(methods=["symplectic-euler"], **grid)
    assert "custom" not in builtin[0]  # a sweep of built-ins keeps sweep.csv's columns
    builtin = sb.sweep(methods=["symplectic-euler", PySymplecticEuler], **grid, jobs=2)
    assert [r["method"] for r in builtin] == ["symplectic-euler"] * 2 + [NAME] * 2 + ["symplectic-euler"] * 2 + [NAME] * 2
    _same_rows([r for r in builtin if r["custom"]], [r for r in builtin if not r["custom"]])
    _same_rows(mine, [r for r in builtin if not r["custom"]])


def test_parallel_sweep_with_python_and_builtin_methods_is_deterministic():
    grid = dict(methods=["xpbd", PySymplecticEuler, "backward-euler"], iterations={"xpbd": [1, 5], "backward-euler": [5]},
                time_steps=[0.01], stiffnesses=[1e3], horizon=1, reference_window=0)
    one = sb.sweep(**grid, jobs=1)
    two = sb.sweep(**grid, jobs=2)
    assert [r["method"] for r in one] == ["xpbd", "xpbd", NAME, "backward-euler"]
    for a, b in zip(one, two):
        timing = ("wall", "cpu_")
        assert {k: v for k, v in a.items() if not k.startswith(timing)} == pytest.approx(
            {k: v for k, v in b.items() if not k.startswith(timing)}, nan_ok=True)


def test_stability_map_classes_equal_the_builtins():
    grid = dict(time_steps=[1e-3, 1e-2], stiffnesses=[1e2, 1e4], horizon=2, jobs=2)
    rows = sb.stability_map(methods=["symplectic-euler", PySymplecticEuler], **grid)
    mine = [r for r in rows if r["custom"]]
    builtin = [r for r in rows if not r["custom"]]
    assert len(mine) == len(builtin) == 4
    _same_rows(mine, builtin)


class Raising:
    def __init__(self, scene):
        self.calls = 0

    def step(self, positions, velocities, dt):
        self.calls += 1
        if self.calls == 3:
            raise ZeroDivisionError("my bug")
        return positions, velocities


def test_an_exception_in_step_propagates_as_its_cause():
    with pytest.raises(sb.MethodError, match=r"custom method `Raising`: step\(\) at t = 0.03 s raised ZeroDivisionError: my bug") as e:
        sb.run(sb.Scene.rope(), Raising, dt=0.01)
    assert isinstance(e.value.__cause__, ZeroDivisionError)
    assert isinstance(e.value, sb.SpringbenchError) and isinstance(e.value, RuntimeError)
    with pytest.raises(sb.MethodError, match="Raising") as e:
        sb.sweep(methods=["xpbd", Raising], time_steps=[0.01], stiffnesses=[1e3], horizon=1, reference_window=0,
                 jobs=2)
    assert isinstance(e.value.__cause__, ZeroDivisionError)
    with pytest.raises(sb.MethodError, match="Raising"):
        sb.stability_map(methods=[Raising], time_steps=[0.01], stiffnesses=[1e3], horizon=1)


def test_an_exception_in_the_constructor_propagates():
    def broken(scene):
        raise KeyError("no such thing")

    with pytest.raises(sb.MethodError, match="custom method `broken`: its constructor raised KeyError") as e:
        sb.run(sb.Scene.rope(), broken, dt=0.01)
    assert isinstance(e.value.__cause__, KeyError)


def _returning(make):
    class Method:
        name = "bad"

        def __init__(self, scene):
            pass

        def step(self, positions, velocities, dt):
            return make(positions, velocities)

    return Method


@pytest.mark.parametrize("make, message", [
    (lambda x, v: (x[:-1], v), r"step\(\) returned positions of shape \(9, 2\): must have shape \(10, 2\)"),
    (lambda x, v: (x, v.ravel()), r"returned velocities of shape \(20,\)"),
    (lambda x, v: (x, v.astype(complex)), "returned velocities of dtype complex128: must be a float64 array"),
    # The contract is float64: rounded (float32) or truncated (int) state is refused, not converted.
    (lambda x, v: (x.astype(np.float32), v), "returned positions of dtype float32: must be a float64 array"),
    (lambda x, v: (x, np.zeros(v.shape, dtype=int)), "returned velocities of dtype int64: must be a float64 array"),
    (lambda x, v: [x, v], r"must return a tuple \(positions, velocities\), got list"),
    (lambda x, v: x, r"must return a tuple \(positions, velocities\), got ndarray"),
    (lambda x, v: (x, "fast"), "returned velocities of dtype <U4"),
])
def test_wrong_shapes_and_dtypes_are_clear_errors(make, message):
    with pytest.raises(sb.MethodError, match=message) as e:
        sb.run(sb.Scene.rope(), _returning(make), dt=0.01)
    assert "custom method `bad`" in str(e.value)


def test_float64_views_are_read():
    # A strided float64 view (every other column of a wider array) is a float64 array.
    def strided(x, v):
        wide = np.zeros((x.shape[0], 2 * x.shape[1]))
        wide[:, ::2] = x
        return wide[:, ::2], v

    result = sb.run(sb.Scene.rope(), _returning(strided), dt=0.01, horizon=0.1)
    assert result.outcome == "horizon" and result.steps == 10


def test_nan_is_a_divergence_like_the_builtins():
    def nan_at_node_4(x, v):
        x = x.copy()
        x[4, 1] = np.nan
        return x, v

    result = sb.run(sb.Scene.rope(), _returning(nan_at_node_4), dt=0.01)
    assert result.outcome == "diverged" and result.diverged_at_s == 0.01
    assert result.divergence == "custom method `bad`: step() at t = 0.01 s returned positions[4] = [0.4444444444444444, NaN]: not finite"
    rows = sb.sweep(methods=[_returning(nan_at_node_4)], time_steps=[0.01], stiffnesses=[1e3], horizon=1,
                    reference_window=0)
    assert rows[0]["outcome"] == "diverged" and "positions[4]" in rows[0]["divergence"]


def test_blow_up_is_judged_by_the_same_bounds():
    result = sb.run(sb.Scene.rope(stiffness=1e6), PySymplecticEuler, dt=0.01)
    builtin = sb.run(sb.Scene.rope(stiffness=1e6), "symplectic-euler", dt=0.01)
    assert result.outcome == builtin.outcome == "diverged"
    assert result.divergence == builtin.divergence == "energy above blow-up bound"
    assert result.diverged_at_s == builtin.diverged_at_s


def test_moving_a_pin_is_reported_not_fixed():
    def drop_everything(x, v):
        return x - 0.001, v

    with pytest.raises(sb.MethodError, match=r"moved pinned node 0: positions\[0\] = \[-0.001, -0.001\] \(was \[0.0, 0.0\]\)"):
        sb.run(sb.Scene.rope(), _returning(drop_everything), dt=0.01)

    def kick_pin(x, v):
        v = v.copy()
        v[9] = 1.0
        return x, v

    with pytest.raises(sb.MethodError, match="moved pinned node 9"):
        sb.run(sb.Scene.rope(), _returning(kick_pin), dt=0.01)


def test_arguments_a_python_method_cannot_take():
    scene = sb.Scene.rope()
    with pytest.raises(sb.OptionError, match="take no iterations or options"):
        sb.run(scene, PySymplecticEuler, dt=0.01, iterations=5)
    with pytest.raises(sb.OptionError, match="take no iterations or options"):
        sb.run(scene, PySymplecticEuler, dt=0.01, tolerance=1.0)
    with pytest.raises(sb.OptionError, match="method has no iterations"):
        sb.sweep(methods=[PySymplecticEuler], iterations={NAME: [1]}, time_steps=[0.01], stiffnesses=[1e3])
    with pytest.raises(sb.OptionError, match="a built-in method has this name"):
        sb.run(scene, type("Clash", (PySymplecticEuler,), {"name": "xpbd"}), dt=0.01)
    with pytest.raises(sb.OptionError, match="registry name .str. or a class"):
        sb.run(scene, 42, dt=0.01)
    with pytest.raises(sb.OptionError, match="run locally, not on Dask"):
        sb.sweep(methods=[PySymplecticEuler], client=object())
    with pytest.raises(sb.MethodError, match="no step"):
        sb.run(scene, lambda s: object(), dt=0.01)


def test_uses_stiffness_false_leaves_elastic_energy_out_of_the_bound():
    class Frozen:
        """Keeps the scene where it is: never diverges."""
        uses_stiffness = False

        def __init__(self, scene):
            pass

        def step(self, positions, velocities, dt):
            return positions, np.zeros_like(velocities)

    result = sb.run(sb.Scene.rope(), Frozen, dt=0.01, horizon=2)
    assert result.method == "Frozen" and result.outcome == "horizon" and result.steps == 200


def test_per_step_overhead_is_measured():
    """Not asserted: the cost of the adapter (GIL, two copies in, two checked copies out)
    with a method that does nothing, and of the numpy symplectic Euler, against the
    built-in's per-step wall time. Printed with `pytest -s`."""

    class Identity:
        def __init__(self, scene):
            pass

        def step(self, positions, velocities, dt):
            return positions, velocities

    scene = sb.Scene.rope(stiffness=1e3)
    kwargs = dict(dt=0.001, horizon=20, stop_at_rest=False)
    best = {}
    for method in ["symplectic-euler", Identity, PySymplecticEuler]:
        runs = [sb.run(scene, method, **kwargs).wall_per_step_s for _ in range(3)]
        best[getattr(method, "name", getattr(method, "__name__", method))] = min(runs)
    print(f"\nper-step wall time (10-node rope, 20000 steps, best of 3): built-in {best['symplectic-euler'] * 1e6:.2f} us, "
          f"adapter with a no-op step {best['Identity'] * 1e6:.2f} us, numpy symplectic Euler {best[NAME] * 1e6:.2f} us")
    assert all(v > 0 for v in best.values())


def test_the_example_runs(capsys):
    runpy.run_path(str(EXAMPLE), run_name="__main__")
    out = capsys.readouterr().out
    assert "largest gap to the built-in 0.0e+00 m" in out


def test_animate_takes_python_methods(tmp_path):
    mine = sb.animate(str(tmp_path / "mine.png"), methods=[PySymplecticEuler], duration=0.2, fps=10, width=200,
                      height=100, ghost=False)
    theirs = sb.animate(str(tmp_path / "theirs.png"), methods=["symplectic-euler"], duration=0.2, fps=10, width=200,
                        height=100, ghost=False)
    assert pathlib.Path(mine).stat().st_size > 0 and pathlib.Path(theirs).stat().st_size > 0
    with pytest.raises(sb.MethodError, match="Raising"):
        sb.animate(str(tmp_path / "bad.png"), methods=[Raising], duration=0.2, fps=10, width=200, height=100)
