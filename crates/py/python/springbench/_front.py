"""The package's entry points with peer method names resolved (see :mod:`springbench.peers`).

``run``, ``sweep``, ``stability_map`` and ``animate`` are the core's, with every method
given by a peer's name (``"newton-xpbd"``, ``"pypbd-xpbd"``, …) replaced by its
bring-your-own-method class. A peer's iteration counts (the sweep's ``iterations`` axis,
the map's ``iterations`` list, ``run``'s ``iterations``) become its ``iterations`` option,
one class per count; its other options come from ``peer_options`` ({name: {option:
value}}; ``run``'s keyword options). Rows of peers carry ``method`` = the peer's name,
``iterations`` = the count, ``custom`` = True, ``peer`` = its package versions and
``precision``; rows of ours ``peer`` = "" and ``precision`` = "float64" (whenever a peer is
in the call; a call without peers returns the core's rows unchanged).
``sweep(..., client=client)`` with peers runs on Dask too (:func:`_sweep_on_dask`): our
cells as the core sends them, each peer's cells as tasks that rebuild the peer's class on
the worker from its name and options (a class cannot be pickled; pyPBD's worker process
per instance is started on the Dask worker), and the rows come back in the local order.
``convergence`` is new: one step's distance to the converged backward-Euler step
against the iteration count, for ours and the peers alike.
"""

from __future__ import annotations

import inspect
import math
import uuid
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from . import _core, peers

__all__ = ["animate", "convergence", "run", "stability_map", "sweep"]

# The label a peer class gets when one call holds several of its counts (rows are relabelled).
_SEP = "@"


def _peer_class(name: str, n: Optional[int], options: Mapping[str, Any], label: Optional[str]) -> Any:
    opts = dict(options)
    if n is not None:
        if "iterations" not in peers.PEERS[name]["options"]:
            raise _core.OptionError(f"peer method `{name}` has no iterations (iterations = {n})")
        opts["iterations"] = int(n)
    cls = peers.method(name, **opts)
    if label is not None:
        cls.name = label
    # How a Dask worker rebuilds this class (the class itself does not pickle).
    cls.recipe = (name, n, dict(options), label)
    return cls


def _expand(
    methods: Optional[Sequence[Any]],
    iterations: Optional[Mapping[str, Sequence[int]]],
    peer_options: Optional[Mapping[str, Mapping[str, Any]]],
) -> Tuple[Optional[List[Any]], Optional[Dict[str, Sequence[int]]], Dict[str, Tuple[Any, Optional[int]]]]:
    """methods with peer names replaced by classes (one per iteration count), the
    iterations of ours, and {label: (class, count)} of the peers."""
    peer_options = dict(peer_options or {})
    for name in peer_options:
        if not peers.is_peer(name):
            raise _core.OptionError(f"peer_options names `{name}`, which is not a peer method ({', '.join(peers.names())})")
    if methods is None:
        return None, dict(iterations) if iterations is not None else None, {}
    ours_iterations = {k: v for k, v in (iterations or {}).items() if not peers.is_peer(k)}
    out: List[Any] = []
    labels: Dict[str, Tuple[Any, Optional[int]]] = {}
    for m in methods:
        if not peers.is_peer(m):
            out.append(m)
            continue
        counts: Sequence[Optional[int]] = list((iterations or {}).get(m, [])) or [None]
        for n in counts:
            label = f"{m}{_SEP}{n}" if len(counts) > 1 else None
            cls = _peer_class(m, n, peer_options.get(m, {}), label)
            labels[cls.name] = (cls, int(cls.options.get("iterations", 0)) or None)
            out.append(cls)
    for name in (iterations or {}):
        if peers.is_peer(name) and name not in methods:
            raise _core.OptionError(f"iterations.{name}: method is not in the sweep")
    return out, (ours_iterations if iterations is not None else None), labels


def _mark(rows: List[Dict[str, Any]], labels: Dict[str, Tuple[Any, Optional[int]]]) -> List[Dict[str, Any]]:
    if not labels:
        return rows
    for row in rows:
        found = labels.get(str(row.get("method")))
        if found is None:
            row["peer"] = ""
            row["precision"] = "float64"
            continue
        cls, n = found
        base = row["method"].split(_SEP)[0]
        row["method"] = base
        if n is not None and "iterations" in row:
            row["iterations"] = n
        row["peer"] = cls.peer
        row["precision"] = cls.precision
    return rows


def _signature(core: Any, extra: bool) -> inspect.Signature:
    """The core function's signature, plus a keyword-only ``peer_options`` if ``extra``."""
    sig = inspect.signature(core)
    if not extra:
        return sig
    peer = inspect.Parameter("peer_options", inspect.Parameter.KEYWORD_ONLY, default=None)
    return sig.replace(parameters=[*sig.parameters.values(), peer])


def _wrap(core: Any, extra: bool) -> Any:
    """Gives the wrapper below the core function's name, docstring (the stub's: see
    tests/python/test_docs.py) and signature (plus ``peer_options``)."""

    def decorate(f: Any) -> Any:
        f.__name__, f.__qualname__, f.__doc__ = core.__name__, core.__name__, core.__doc__
        f.__signature__ = _signature(core, extra)
        f.__wrapped_core__ = core
        return f

    return decorate


@_wrap(_core.run, extra=False)
def run(*args: Any, **kwargs: Any) -> Any:
    bound = inspect.signature(_core.run).bind(*args, **kwargs)
    a = bound.arguments
    if peers.is_peer(a.get("method")):
        name = a["method"]
        own = peers.PEERS[name]["options"]
        options = dict(a.get("options", {}))
        peer_opts = {k: options.pop(k) for k in list(options) if k in own}
        a["method"] = _peer_class(name, a.get("iterations"), peer_opts, None)
        a["iterations"] = None
        a["options"] = options
    return _core.run(*bound.args, **bound.kwargs)


@_wrap(_core.sweep, extra=True)
def sweep(*args: Any, peer_options: Optional[Mapping[str, Mapping[str, Any]]] = None, **kwargs: Any) -> Any:
    bound = inspect.signature(_core.sweep).bind(*args, **kwargs)
    a = bound.arguments
    m, it, labels = _expand(a.get("methods"), a.get("iterations"), peer_options)
    if labels:
        a["methods"], a["iterations"] = m, it
        if a.get("client") is not None:
            return _mark(_sweep_on_dask(dict(a)), labels)
    return _mark(_core.sweep(*bound.args, **bound.kwargs), labels)


def _peer_cells(recipe: Tuple[str, Optional[int], Dict[str, Any], Optional[str]], grid: Dict[str, Any]) -> List[Dict[str, Any]]:
    """Dask task: the rows of one peer class (rebuilt from ``recipe``) on ``grid`` (the
    sweep's keyword arguments, a scene as its TOML), run on this worker, one cell at a time."""
    grid = dict(grid)
    toml = grid.pop("scene_toml", None)
    if toml is not None:
        grid["scene"] = _core.Scene.from_toml(toml)
    cls = _peer_class(*recipe)
    return list(_core.sweep(methods=[cls], jobs=1, **grid))


def _sweep_on_dask(a: Dict[str, Any]) -> List[Dict[str, Any]]:
    """A sweep with peers on Dask. ``a`` is the core sweep's arguments with the peers
    expanded (their classes in ``methods``, ``iterations`` ours only). Our methods go to
    the core's Dask sweep (contexts once, cells as tasks); each peer class gets one task
    per stiffness when the axis is given (else one per class), submitted first so both
    run at once. Each peer task recomputes its context (the exact equilibrium, the study
    base, the reference at every time step), which a local sweep shares: the same
    numbers, computed again. Rows come back in the local sweep's order:
    (stiffness, scene) groups, each the methods in the order given, each method's rows
    in its own order (iterations, then time step). Raises what a task raised."""
    from . import _dask

    client = a.pop("client")
    a.pop("jobs", None)
    methods = a.pop("methods")
    ours_iterations = a.pop("iterations", None)
    ours = [m for m in methods if isinstance(m, str)]
    peer_classes = [m for m in methods if not isinstance(m, str)]
    grid = {k: v for k, v in a.items() if v is not None}
    scene = grid.pop("scene", None)
    if scene is not None:
        grid["scene_toml"] = scene.to_toml()
    # Split by stiffness only: a context's reference is sampled at all the grid's time
    # steps, and a reference computed for fewer of them differs at round-off (measured).
    ks: List[Optional[float]] = list(grid.get("stiffnesses") or [None])
    tasks = []  # (class name, future), class-major then stiffness
    run = uuid.uuid4().hex[:12]
    try:
        for ci, cls in enumerate(peer_classes):
            for ki, k in enumerate(ks):
                part = dict(grid)
                if k is not None:
                    part["stiffnesses"] = [k]
                key = f"springbench-peer-{run}-{ci}-{ki}"
                fut = client.submit(_peer_cells, cls.recipe, part, key=key, retries=_dask.RETRIES, pure=False)
                tasks.append((cls.name, fut))
        ours_rows: List[Dict[str, Any]] = []
        if ours:
            ours_args = dict(a, methods=ours, iterations=ours_iterations, client=client)
            for row in _core.sweep(**ours_args):
                row["custom"] = False  # as a local sweep with Python methods marks ours
                ours_rows.append(row)
        peer_rows: Dict[str, List[Dict[str, Any]]] = {cls.name: [] for cls in peer_classes}
        for name, fut in tasks:
            peer_rows[name].extend(fut.result())
    finally:
        for _, fut in tasks:
            fut.release()

    def group(row: Dict[str, Any]) -> Tuple[float, str]:
        return (row["stiffness_n_per_m"], str(row.get("scene")))

    # (stiffness, scene) in grid order: ours cover every group, else the first peer does.
    groups: List[Tuple[float, str]] = []
    for row in ours_rows or (peer_rows[peer_classes[0].name] if peer_classes else []):
        if group(row) not in groups:
            groups.append(group(row))
    out: List[Dict[str, Any]] = []
    for where in groups:
        for m in methods:
            name = m if isinstance(m, str) else m.name
            source = ours_rows if isinstance(m, str) else peer_rows[name]
            out.extend(r for r in source if r["method"] == name and group(r) == where)
    return out


#: The stability map's default iteration counts (core's default, for the peers too).
MAP_ITERATIONS = [1, 5, 20, 100]


@_wrap(_core.stability_map, extra=True)
def stability_map(*args: Any, peer_options: Optional[Mapping[str, Mapping[str, Any]]] = None, **kwargs: Any) -> Any:
    bound = inspect.signature(_core.stability_map).bind(*args, **kwargs)
    a = bound.arguments
    methods = a.get("methods")
    if methods is None or not any(peers.is_peer(x) for x in methods):
        return _core.stability_map(*bound.args, **bound.kwargs)
    iterations = a.get("iterations")
    counts = list(iterations) if iterations is not None else MAP_ITERATIONS
    per = {x: counts for x in methods if peers.is_peer(x) and "iterations" in peers.PEERS[x]["options"]}
    a["methods"], _it, labels = _expand(methods, per, peer_options)
    return _mark(_core.stability_map(*bound.args, **bound.kwargs), labels)


@_wrap(_core.animate, extra=True)
def animate(*args: Any, peer_options: Optional[Mapping[str, Mapping[str, Any]]] = None, **kwargs: Any) -> Any:
    bound = inspect.signature(_core.animate).bind(*args, **kwargs)
    a = bound.arguments
    m, it, labels = _expand(a.get("methods"), a.get("iterations"), peer_options)
    if labels:
        a["methods"], a["iterations"] = m, it
    return _core.animate(*bound.args, **bound.kwargs)


def _ladder(top: int) -> List[int]:
    rungs = []
    decade = 1
    while decade <= top:
        for tenths in (10, 15, 20, 30, 50, 70):
            n = decade * tenths // 10
            if n <= top and (decade >= 10 or tenths != 15):
                rungs.append(n)
        decade *= 10
    if not rungs or rungs[-1] != top:
        rungs.append(top)
    return rungs


def _one_step(scene: Any, method: Any, dt: float, n: Optional[int], options: Mapping[str, Any]) -> np.ndarray:
    r = run(scene, method, dt, n, horizon=dt, record_every=1, stop_at_rest=False, **options)
    return np.asarray(r.positions[-1])


def convergence(
    scene: Any,
    methods: Sequence[Any],
    dt: float,
    max_iterations: int = 100,
    peer_options: Optional[Mapping[str, Mapping[str, Any]]] = None,
) -> List[Dict[str, Any]]:
    """One step from the scene's initial state (at rest): for each method (ours with an
    ``iterations`` option, or a peer's name) and each n on the ladder 1, 2, 3, 5, 7, 10,
    15, 20, 30, 50, 70, 100, … up to ``max_iterations``, the max distance (m) of its
    step's positions to the converged backward-Euler step x* (backward Euler, 100
    Newton iterations, tolerance 0, as core's ``springbench convergence``). Returns one
    dict per point: method, iterations, error_m, peer ("" for ours), precision."""
    if max_iterations < 1:
        raise _core.OptionError(f"max_iterations = {max_iterations} must be >= 1")
    exact = _one_step(scene, "backward-euler", dt, 100, {"tolerance": 0.0})  # as core's EXACT_ITERATIONS
    info = {m["name"]: m for m in _core.methods()}
    rows = []
    for m in methods:
        is_peer = peers.is_peer(m)
        if is_peer:
            if "iterations" not in peers.PEERS[m]["options"]:
                raise _core.OptionError(f"convergence: peer method `{m}` has no iterations")
            options = dict((peer_options or {}).get(m, {}))
            cls = peers.method(m, **options)
        else:
            if not isinstance(m, str) or m not in info:
                raise _core.OptionError(f"convergence: `{m}` is neither a registered method nor a peer")
            if not any(o["name"] == "iterations" for o in info[m]["options"]):
                raise _core.OptionError(f"convergence: method `{m}` has no iterations")
            options = {"tolerance": 0.0} if any(o["name"] == "tolerance" for o in info[m]["options"]) else {}
        for n in _ladder(max_iterations):
            x = _one_step(scene, m, dt, n, options)
            err = float(np.max(np.linalg.norm(x - exact, axis=1)))
            rows.append(
                {
                    "method": m,
                    "iterations": n,
                    "error_m": err if math.isfinite(err) else math.nan,
                    "peer": cls.peer if is_peer else "",
                    "precision": cls.precision if is_peer else "float64",
                }
            )
    return rows
