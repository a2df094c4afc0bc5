"""Property tests of the Python API's boundary (hypothesis, bounded to a few seconds).

Random invalid input -- non-finite or non-positive numbers, arrays of the wrong shape or
dtype, unknown methods and options, out-of-range indices and counts -- raises a
``springbench.SpringbenchError`` subclass with a message (``TypeError`` for an argument
of the wrong Python type, as the stub says), never a ``pyo3_runtime.PanicException`` and
never a crash. Random valid ropes run every method, and pinned nodes never move.
"""

import math

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, Phase, assume, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402

import springbench as sb  # noqa: E402

# Bounded budgets: the whole file runs in about 10 s on one core (30 s at most). No
# example database: nothing is written into the repository.
FAST = settings(max_examples=100, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
SLOW = settings(max_examples=30, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])

METHODS = [m["name"] for m in sb.methods()]
OPTIONS = {m["name"]: [o["name"] for o in m["options"]] for m in sb.methods()}


def expect_error(call, allowed=(sb.SpringbenchError,)):
    """Calls `call`, which must raise one of `allowed` with a message; returns it."""
    try:
        call()
    except BaseException as e:  # PanicException is a BaseException, not an Exception
        assert type(e).__name__ != "PanicException", f"the core panicked: {e}"
        assert isinstance(e, allowed), f"{type(e).__name__}: {e}"
        assert str(e).strip(), f"{type(e).__name__} without a message"
        return e
    raise AssertionError("no error was raised")


def works_or_error(call, allowed=(sb.SpringbenchError,)):
    """Calls `call`, which may succeed or raise one of `allowed`, nothing else."""
    try:
        return call()
    except BaseException as e:
        assert type(e).__name__ != "PanicException", f"the core panicked: {e}"
        assert isinstance(e, allowed), f"{type(e).__name__}: {e}"
        return None


non_finite = st.sampled_from([math.nan, math.inf, -math.inf])
not_positive = st.floats(max_value=0.0, allow_nan=False) | non_finite
huge_ints = st.integers(min_value=2**63, max_value=2**200) | st.integers(max_value=-(2**63) - 1, min_value=-(2**200))
negative_ints = st.integers(max_value=-1, min_value=-(2**200))

# A valid base scene: 3 nodes in a line, 2 springs, node 0 pinned.
BASE = dict(
    positions=np.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0]]),
    masses=np.array([0.1, 0.1, 0.1]),
    springs=np.array([[0, 1], [1, 2]]),
    rest_lengths=np.array([0.5, 0.5]),
    stiffness=np.array([1e3, 1e3]),
    pinned=[0],
    gravity=np.array([0.0, -9.81]),
)
# The shapes each argument may validly have (positions may also be 3-D).
VALID_SHAPES = {
    "positions": {(3, 2), (3, 3)},
    "masses": {(3,)},
    "springs": {(2, 2)},
    "rest_lengths": {(2,)},
    "stiffness": {(2,), ()},
    "gravity": {(2,)},
}
REAL_FIELDS = ["positions", "masses", "rest_lengths", "stiffness", "gravity"]


def scene_with(**changes):
    return sb.Scene(**{**BASE, **changes})


def test_the_base_scene_is_valid():
    assert scene_with().num_nodes == 3


# ------------------------------------------------------------- invalid numbers ----


@FAST
@given(method=st.sampled_from(METHODS), dt=not_positive)
def test_bad_time_steps_raise_option_error(method, dt):
    scene = sb.Scene.rope(nodes=4)
    e = expect_error(lambda: sb.Simulation(scene, method, dt), sb.OptionError)
    assert "time_step" in str(e)
    expect_error(lambda: sb.run(scene, method, dt, horizon=0.1), sb.OptionError)


@FAST
@given(
    field=st.sampled_from(["stiffness", "mass", "length", "total_mass", "span"]),
    value=not_positive,
)
def test_bad_rope_numbers_raise_scene_error(field, value):
    e = expect_error(lambda: sb.Scene.rope(nodes=4, **{field: value}), sb.SceneError)
    assert f"rope.{field}" in str(e)


@FAST
@given(gravity=non_finite)
def test_non_finite_rope_gravity_raises_scene_error(gravity):
    expect_error(lambda: sb.Scene.rope(gravity=gravity), sb.SceneError)


@FAST
@given(stiffness=not_positive)
def test_bad_with_stiffness_raises_scene_error(stiffness):
    expect_error(lambda: sb.Scene.rope(nodes=4).with_stiffness(stiffness), sb.SceneError)


@FAST
@given(data=st.data(), field=st.sampled_from(["masses", "rest_lengths", "stiffness"]), bad=not_positive)
def test_a_bad_entry_in_scene_arrays_raises_scene_error(data, field, bad):
    array = BASE[field].copy()
    index = data.draw(st.integers(0, len(array) - 1))
    if field == "masses" and index in BASE["pinned"]:
        # A pinned node may have mass 0 (or any finite mass); only NaN and inf are errors.
        assume(not math.isfinite(bad))
    array[index] = bad
    e = expect_error(lambda: scene_with(**{field: array}), sb.SceneError)
    assert e.field is not None and e.value is not None and e.reason


@FAST
@given(data=st.data(), field=st.sampled_from(["positions", "gravity"]), bad=non_finite)
def test_non_finite_coordinates_raise_scene_error(data, field, bad):
    array = BASE[field].copy()
    index = data.draw(st.tuples(*(st.integers(0, n - 1) for n in array.shape)))
    array[index] = bad
    expect_error(lambda: scene_with(**{field: array}), sb.SceneError)


# ------------------------------------------------------ wrong shapes and dtypes ----

real_dtypes = st.sampled_from([np.float64, np.float32, np.int64, np.int32, np.uint8])
unreal_dtypes = st.sampled_from([np.complex128, np.bool_, np.str_, object])


def arrays_of(dtype, shape):
    if dtype is object:
        return st.just(np.full(shape, None, dtype=object))
    if dtype is np.str_:
        return st.just(np.full(shape, "x"))
    return hnp.arrays(dtype, shape, elements=st.just(1))


@FAST
@given(
    data=st.data(),
    field=st.sampled_from(sorted(VALID_SHAPES)),
    shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4),
)
def test_scene_arrays_of_a_wrong_shape_raise_scene_error(data, field, shape):
    assume(shape not in VALID_SHAPES[field])
    dtype = np.int64 if field == "springs" else np.float64
    array = data.draw(arrays_of(dtype, shape))
    expect_error(lambda: scene_with(**{field: array}), sb.SceneError)


@FAST
@given(data=st.data(), field=st.sampled_from(REAL_FIELDS + ["springs"]), dtype=unreal_dtypes | real_dtypes)
def test_scene_arrays_of_a_wrong_dtype_raise_scene_error(data, field, dtype):
    if field == "springs":
        assume(dtype not in (np.int64, np.int32, np.uint8))  # integer dtypes are right
    else:
        assume(dtype not in (np.float64, np.float32, np.int64, np.int32, np.uint8))
    array = data.draw(arrays_of(dtype, BASE[field].shape))
    e = expect_error(lambda: scene_with(**{field: array}), sb.SceneError)
    assert field in str(e)


@FAST
@given(value=st.none() | st.text(max_size=3) | st.dictionaries(st.text(max_size=2), st.integers(), max_size=2))
def test_non_arrays_raise_scene_error(value):
    for field in ["positions", "masses", "springs", "rest_lengths"]:
        expect_error(lambda: scene_with(**{field: value}), sb.SceneError)


@FAST
@given(
    data=st.data(),
    which=st.sampled_from(["positions", "velocities"]),
    dim=st.sampled_from([2, 3]),
    shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=12),
)
def test_set_state_with_a_wrong_shape_raises_scene_error(data, which, dim, shape):
    scene = sb.Scene.rope(nodes=5, dim=dim)
    assume(shape != (5, dim))
    sim = sb.Simulation(scene, data.draw(st.sampled_from(METHODS)), 0.001)
    array = np.zeros(shape)
    if which == "positions":
        expect_error(lambda: sim.set_state(array), sb.SceneError)
    else:
        expect_error(lambda: sim.set_state(scene.positions, array), sb.SceneError)
    np.testing.assert_array_equal(sim.positions, scene.positions)  # a refused state is not taken


@FAST
@given(which=st.sampled_from(["positions", "velocities"]), dtype=unreal_dtypes)
def test_set_state_with_a_wrong_dtype_raises_scene_error(which, dtype):
    scene = sb.Scene.rope(nodes=5)
    sim = sb.Simulation(scene, "xpbd", 0.001)
    array = np.full((5, 2), "x") if dtype is np.str_ else np.zeros((5, 2), dtype=dtype)
    args = (array,) if which == "positions" else (scene.positions, array)
    expect_error(lambda: sim.set_state(*args), sb.SceneError)


@FAST
@given(data=st.data(), which=st.sampled_from(["positions", "velocities"]), bad=non_finite)
def test_set_state_with_non_finite_numbers_raises_scene_error(data, which, bad):
    scene = sb.Scene.rope(nodes=5)
    sim = sb.Simulation(scene, "backward-euler", 0.001)
    array = scene.positions.copy() if which == "positions" else np.zeros((5, 2))
    array[data.draw(st.integers(0, 4)), data.draw(st.integers(0, 1))] = bad
    args = (array,) if which == "positions" else (scene.positions, array)
    e = expect_error(lambda: sim.set_state(*args), sb.SceneError)
    assert which in str(e) and "finite" in str(e)


# ------------------------------------------------------ unknown names and options ----

names = st.text(min_size=0, max_size=12)
option_values = st.booleans() | st.integers(-(2**70), 2**70) | st.floats() | st.text(max_size=5)


@FAST
@given(method=names)
def test_unknown_methods_raise_option_error(method):
    assume(method not in METHODS)
    scene = sb.Scene.rope(nodes=4)
    e = expect_error(lambda: sb.Simulation(scene, method, 0.01), sb.OptionError)
    assert "unknown method" in str(e)
    expect_error(lambda: sb.run(scene, method, 0.01), sb.OptionError)


@FAST
@given(method=st.sampled_from(METHODS), name=st.from_regex(r"[a-z_]{1,12}", fullmatch=True), value=option_values)
def test_unknown_options_raise_option_error(method, name, value):
    assume(name not in OPTIONS[method])
    scene = sb.Scene.rope(nodes=4)
    e = expect_error(lambda: sb.Simulation(scene, method, 0.01, **{name: value}), sb.OptionError)
    assert name in str(e)


@FAST
@given(data=st.data(), method=st.sampled_from([m for m in METHODS if OPTIONS[m]]), value=option_values)
def test_random_option_values_are_taken_or_refused_cleanly(data, method, value):
    name = data.draw(st.sampled_from(OPTIONS[method]))
    # `iterations` is a parameter typed int: a value of another type is a TypeError.
    allowed = (sb.SpringbenchError, TypeError) if name == "iterations" else (sb.SpringbenchError,)
    sim = works_or_error(lambda: sb.Simulation(sb.Scene.rope(nodes=4), method, 0.01, **{name: value}), allowed)
    if sim is not None:
        # Not stepped: a valid but extreme value (iterations=2**62 with tolerance 0) may
        # legitimately take forever.
        assert name in sim.options


@FAST
@given(value=st.lists(st.integers()) | st.none() | st.just(object()) | st.binary(max_size=3))
def test_option_values_of_other_types_raise_option_error(value):
    expect_error(lambda: sb.Simulation(sb.Scene.rope(nodes=4), "xpbd", 0.01, substeps=value), sb.OptionError)


# --------------------------------------------------- out-of-range indices, counts ----


@FAST
@given(data=st.data(), index=st.integers(min_value=3, max_value=2**62) | negative_ints)
def test_out_of_range_spring_indices_raise_scene_error(data, index):
    springs = BASE["springs"].tolist()
    springs[data.draw(st.integers(0, 1))][data.draw(st.integers(0, 1))] = index
    e = expect_error(lambda: scene_with(springs=springs), sb.SceneError)
    assert "springs" in str(e)


@FAST
@given(data=st.data(), index=st.integers(min_value=2**63, max_value=2**64 - 1))
def test_uint64_indices_beyond_int64_name_their_value(data, index):
    springs = BASE["springs"].astype(np.uint64)
    springs[data.draw(st.integers(0, 1)), data.draw(st.integers(0, 1))] = index
    e = expect_error(lambda: scene_with(springs=springs), sb.SceneError)
    assert str(index) in str(e)  # not the negative number a cast to int64 would make
    e = expect_error(lambda: scene_with(pinned=np.array([index], dtype=np.uint64)), sb.SceneError)
    assert "pinned" in str(e)


@FAST
@given(indices=st.lists(st.integers(0, 2), max_size=2), bad=st.integers(min_value=3) | negative_ints)
def test_out_of_range_pinned_indices_raise_scene_error(indices, bad):
    e = expect_error(lambda: scene_with(pinned=[*indices, bad]), sb.SceneError)
    assert "pinned" in str(e)


@FAST
@given(nodes=st.integers(2, 30), bad=st.integers(min_value=0) | negative_ints)
def test_out_of_range_rope_pins_raise_scene_error(nodes, bad):
    assume(bad < 0 or bad >= nodes)
    e = expect_error(lambda: sb.Scene.rope(nodes=nodes, pinned=[0, bad]), sb.SceneError)
    assert "rope.pinned" in str(e)


@FAST
@given(count=negative_ints | huge_ints)
def test_negative_or_huge_counts_raise_errors_not_overflow(count):
    scene = sb.Scene.rope(nodes=4)
    sim = sb.Simulation(scene, "xpbd", 0.01)
    expect_error(lambda: sb.Scene.rope(nodes=count), sb.SceneError)
    expect_error(lambda: sb.Scene.rope(dim=count), sb.SceneError)
    expect_error(lambda: sim.step(count), sb.OptionError)
    expect_error(lambda: sb.Simulation(scene, "xpbd", 0.01, iterations=count), sb.OptionError)
    expect_error(lambda: sb.run(scene, "xpbd", 0.01, iterations=count), sb.OptionError)
    expect_error(lambda: sb.run(scene, "xpbd", 0.01, record_every=count), sb.OptionError)
    # These fail before any run is started.
    expect_error(lambda: sb.sweep(methods=["xpbd"], nodes=[count]), sb.OptionError)
    expect_error(lambda: sb.sweep(methods=["xpbd"], jobs=count), sb.OptionError)
    expect_error(lambda: sb.sweep(methods=["xpbd"], iterations={"xpbd": [count]}), sb.OptionError)
    assert sim.steps == 0


@FAST
@given(n=st.floats() | st.text(max_size=3) | st.none())
def test_counts_of_the_wrong_type_raise_type_error(n):
    sim = sb.Simulation(sb.Scene.rope(nodes=4), "xpbd", 0.01)
    expect_error(lambda: sim.step(n), TypeError)
    expect_error(lambda: sb.Scene.rope(nodes=n), TypeError)


# ------------------------------------------------------------------ valid ropes ----


@st.composite
def ropes(draw):
    nodes = draw(st.integers(3, 12))
    pinned = draw(st.lists(st.integers(0, nodes - 1), min_size=1, max_size=nodes - 1, unique=True))
    scene = sb.Scene.rope(
        nodes=nodes,
        length=draw(st.floats(0.2, 3.0)),
        mass=draw(st.floats(0.01, 1.0)),
        stiffness=10 ** draw(st.floats(1.0, 4.0)),
        pinned=pinned,
        span=draw(st.none() | st.floats(0.1, 2.0)),
        dim=draw(st.sampled_from([2, 3])),
    )
    return scene, draw(st.floats(1e-4, 1e-2))


def assert_pins_fixed(scene, positions, velocities=None):
    pins = scene.pinned
    held = positions[..., pins, :]
    np.testing.assert_array_equal(held, np.broadcast_to(scene.positions[pins], held.shape))
    if velocities is not None:
        assert not velocities[pins].any()


@SLOW
@given(rope=ropes())
def test_every_method_steps_valid_ropes_and_pins_stay_put(rope):
    scene, dt = rope
    for method in METHODS:
        sim = sb.Simulation(scene, method, dt)
        try:
            sim.step(4)
        except sb.SolverError:
            pass  # an explicit method may blow up at this dt; the state is the last good one
        assert sim.steps <= 4
        assert_pins_fixed(scene, sim.positions, sim.velocities)
        assert np.isfinite(sim.positions).all()


@SLOW
@given(rope=ropes(), method=st.sampled_from(METHODS))
def test_run_on_valid_ropes_keeps_pins_in_every_frame(rope, method):
    scene, dt = rope
    r = sb.run(scene, method, dt, horizon=4.5 * dt, stop_at_rest=False, record_every=1)
    assert r.positions.shape == (r.steps + 1, scene.num_nodes, scene.dim)
    # Pinned nodes are eliminated from every method, so they hold even in a run that
    # blows up (a `span` far below the rope's length starts it badly compressed).
    assert_pins_fixed(scene, r.positions)
    if r.outcome != "diverged":
        assert r.steps >= 4 and math.isnan(r.diverged_at_s)
        assert math.isnan(r.time_to_rest_s)  # never at rest after a few steps from straight


@SLOW
@given(rope=ropes(), data=st.data())
def test_set_state_with_pins_in_place_then_stepping_keeps_them(rope, data):
    scene, dt = rope
    n, d = scene.num_nodes, scene.dim
    offsets = data.draw(hnp.arrays(np.float64, (n, d), elements=st.floats(-0.05, 0.05)))
    positions = scene.positions + np.where(scene.pinned[:, None], 0.0, offsets)
    method = data.draw(st.sampled_from(METHODS))
    sim = sb.Simulation(scene, method, dt)
    sim.set_state(positions)
    np.testing.assert_array_equal(sim.positions, positions)
    try:
        sim.step(3)
    except sb.SolverError:
        pass
    assert_pins_fixed(scene, sim.positions, sim.velocities)


@settings(max_examples=10, deadline=None, database=None)
@given(rope=ropes(), shift=st.floats(1e-6, 1.0) | st.floats(-1.0, -1e-6))
def test_set_state_refuses_moved_pinned_nodes(rope, shift):
    scene, dt = rope
    positions = scene.positions.copy()
    positions[np.flatnonzero(scene.pinned)[0], 0] += shift
    sim = sb.Simulation(scene, "xpbd", dt)
    expect_error(lambda: sim.set_state(positions), sb.SceneError)
