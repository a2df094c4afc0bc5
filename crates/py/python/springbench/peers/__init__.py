"""The peers: other projects' solvers run inside springbench's run loop, sweeps and maps.

Five methods, each a pure-Python adapter over the bring-your-own-method interface (a class
taking the scene, whose ``step(positions, velocities, dt)`` returns the next state), so the
peers are judged by exactly the checked step and metrics of the built-in methods:

==========================  =====================================  ==========  =========
name                        solver                                 precision   options
==========================  =====================================  ==========  =========
``pypbd-pbd``               pyPBD 2.2.2 ``addDistanceConstraint``  float64     iterations, substeps, stiffness, threads
``pypbd-xpbd``              pyPBD 2.2.2 ``addDistanceConstraint_XPBD``  float64  iterations, substeps, threads
``newton-xpbd``             Newton 1.8.0 ``SolverXPBD``            float32     iterations, substeps, device
``newton-vbd``              Newton 1.8.0 ``SolverVBD``             float32     iterations, substeps, device
``newton-semi-implicit``    Newton 1.8.0 ``SolverSemiImplicit``    float32     substeps, device
==========================  =====================================  ==========  =========

Install them with ``pip install "./crates/py[peers]"`` (pinned: pyPBD 2.2.2, newton 1.8.0,
warp-lang 1.19.0); without them, naming a peer raises :class:`springbench.MethodError`
saying so. Everywhere a method name goes (``springbench.run``, ``sweep``,
``stability_map``, ``convergence``, ``animate``, ``report``, ``python -m springbench``) a
peer name works; its rows carry ``peer`` (the peer's package versions; "" on ours) and
``precision``.

Interface (for code that wants the classes, e.g. the suite)::

    cls = springbench.peers.method("newton-xpbd", iterations=10, substeps=1)
    springbench.run(scene, cls, dt=0.01)          # a bring-your-own-method class
    springbench.peers.names()                     # the five names
    springbench.peers.info("newton-xpbd")         # {name, solver, precision, options, ...}
    springbench.peers.available("newton-xpbd")    # installed? (no import error raised)
    springbench.peers.versions("newton-xpbd")     # {"newton": "1.8.0", "warp-lang": "1.19.0"}

``method(name, **options)`` returns a class (``name``, ``uses_stiffness``, ``precision``,
``peer``, ``options`` attributes) whose instances are built by the run loop with the scene;
the iteration count is an option like the others (the Python wrappers map the sweep's
iterations axis onto it, one class per count). Every option is checked when the class is
made (a clear :class:`springbench.OptionError` naming option and value).

Scene mapping (exact, or refused with an OptionError naming what the peer cannot
represent): pins are inverse mass 0; y up; gravity is the scene's; no ground, particle
radius 0; each spring's own k and rest length; a spring's dashpot damping c (N s/m) is
the peer's kd where it has one (Newton), refused where it has none (pyPBD); Rayleigh
damping is refused by every peer. A planar scene is run in the z = 0 plane. Newton's VBD
gets an explicit greedy colouring of the spring graph (its ``builder.color()`` ignores
springs). float32 peers: the state crosses as float32 (the peer's own precision); pinned
nodes are handed back with the exact float64 values they came in with (the peer holds
them fixed; only the rounding is undone).

pyPBD's ``Simulation`` is a process-wide singleton, so each pyPBD instance (one scene,
dt and options) runs in its own worker process (``python -m springbench.peers._pypbd_worker``)
talking over a pipe; the worker exits when its pipe closes, when its parent dies
(``PR_SET_PDEATHSIG``) and on Ctrl-C.
"""

from __future__ import annotations

import importlib
import importlib.metadata
from typing import Any, Dict, List, Mapping

import numpy as np

from .._core import MethodError, OptionError

__all__ = [
    "INSTALL_HINT",
    "PEERS",
    "available",
    "colouring",
    "info",
    "is_peer",
    "method",
    "names",
    "scene_arrays",
    "versions",
]

#: How to install the peers (named in the error raised when they are missing).
INSTALL_HINT = (
    'install the pinned peers with `pip install "./crates/py[peers]"` from the springbench '
    "repository (or `pip install pyPBD==2.2.2 newton==1.8.0 warp-lang==1.19.0`)"
)

#: The peer methods: name -> what it is, the packages it needs (distribution, import
#: name, pinned version), its precision, its options and their defaults.
PEERS: Dict[str, Dict[str, Any]] = {
    "pypbd-pbd": {
        "solver": "pyPBD TimeStepController + DistanceConstraint (classic PBD, stiffness s in [0, 1])",
        "module": "springbench.peers._pypbd",
        "packages": [("pyPBD", "pypbd", "2.2.2")],
        "precision": "float64",
        "uses_stiffness": False,
        "options": {"iterations": 20, "substeps": 1, "stiffness": 1.0, "threads": 1},
    },
    "pypbd-xpbd": {
        "solver": "pyPBD TimeStepController + DistanceConstraint_XPBD (alpha = 1/(k h^2))",
        "module": "springbench.peers._pypbd",
        "packages": [("pyPBD", "pypbd", "2.2.2")],
        "precision": "float64",
        "uses_stiffness": True,
        "options": {"iterations": 20, "substeps": 1, "threads": 1},
    },
    "newton-xpbd": {
        "solver": "newton.solvers.SolverXPBD (springs: Jacobi XPBD)",
        "module": "springbench.peers._newton",
        "packages": [("newton", "newton", "1.8.0"), ("warp-lang", "warp", "1.19.0")],
        "precision": "float32",
        "uses_stiffness": True,
        "options": {"iterations": 20, "substeps": 1, "device": "cpu"},
    },
    "newton-vbd": {
        "solver": "newton.solvers.SolverVBD (vertex block descent, explicit colouring)",
        "module": "springbench.peers._newton",
        "packages": [("newton", "newton", "1.8.0"), ("warp-lang", "warp", "1.19.0")],
        "precision": "float32",
        "uses_stiffness": True,
        "options": {"iterations": 20, "substeps": 1, "device": "cpu"},
    },
    "newton-semi-implicit": {
        "solver": "newton.solvers.SolverSemiImplicit (symplectic Euler on spring forces)",
        "module": "springbench.peers._newton",
        "packages": [("newton", "newton", "1.8.0"), ("warp-lang", "warp", "1.19.0")],
        "precision": "float32",
        "uses_stiffness": True,
        "options": {"substeps": 1, "device": "cpu"},
    },
}


def names() -> List[str]:
    """The peer method names, in table order."""
    return list(PEERS)


def is_peer(name: object) -> bool:
    """Whether ``name`` is a peer method's name (a str in :data:`PEERS`)."""
    return isinstance(name, str) and name in PEERS


def _spec(name: str) -> Dict[str, Any]:
    if name not in PEERS:
        raise OptionError(f"unknown peer method `{name}`: the peers are {', '.join(PEERS)}")
    return PEERS[name]


def available(name: str) -> bool:
    """Whether the packages ``name`` needs import (never raises for a missing one)."""
    try:
        _require(name)
    except MethodError:
        return False
    return True


def versions(name: str) -> Dict[str, str]:
    """The installed versions of the packages ``name`` needs ({distribution: version}),
    "missing" for one not installed."""
    out = {}
    for dist, _module, _pinned in _spec(name)["packages"]:
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[dist] = "missing"
    return out


def _require(name: str) -> None:
    """Imports the packages of ``name``; raises MethodError with the install hint if one
    is missing (the ImportError as its cause)."""
    for dist, module, pinned in _spec(name)["packages"]:
        try:
            importlib.import_module(module)
        except ImportError as e:
            raise MethodError(
                f"peer method `{name}` needs {dist}=={pinned}, which is not installed "
                f"(import {module}: {e}); {INSTALL_HINT}"
            ) from e


def info(name: str) -> Dict[str, Any]:
    """What ``name`` is: {name, solver, precision, uses_stiffness, options (defaults),
    packages [(distribution, pinned version)]}. Does not import the peer."""
    s = _spec(name)
    return {
        "name": name,
        "solver": s["solver"],
        "precision": s["precision"],
        "uses_stiffness": s["uses_stiffness"],
        "options": dict(s["options"]),
        "packages": [(d, v) for d, _m, v in s["packages"]],
    }


def _check_options(name: str, options: Mapping[str, Any]) -> Dict[str, Any]:
    """The defaults of ``name`` updated with ``options``, each checked."""
    defaults = _spec(name)["options"]
    out = dict(defaults)
    for key, value in options.items():
        if key not in defaults:
            known = ", ".join(defaults) or "none"
            raise OptionError(f"peer method `{name}` has no option `{key}` (its options: {known})")
        if key in ("iterations", "substeps", "threads"):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise OptionError(f"peer method `{name}`: option {key} = {value!r} must be an integer >= 1")
            value = int(value)
        elif key == "stiffness":
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0.0 < float(value) <= 1.0):
                raise OptionError(f"peer method `{name}`: option stiffness = {value!r} must be in (0, 1]")
            value = float(value)
        elif key == "device":
            if not isinstance(value, str) or not value:
                raise OptionError(f"peer method `{name}`: option device = {value!r} must be a warp device name")
        out[key] = value
    return out


def method(name: str, **options: Any) -> Any:
    """The bring-your-own-method class of peer ``name`` with ``options`` (the peer's own:
    see :func:`info`); raises MethodError if the peer is not installed, OptionError for an
    unknown option or a bad value. The class's ``name`` is ``name``."""
    opts = _check_options(name, options)
    _require(name)
    module = importlib.import_module(_spec(name)["module"])
    base = module.ADAPTERS[name]
    attrs = {
        "name": name,
        "uses_stiffness": _spec(name)["uses_stiffness"],
        "precision": _spec(name)["precision"],
        "peer": " ".join(f"{d} {v}" for d, v in versions(name).items()),
        "options": opts,
    }
    return type(base.__name__, (base,), attrs)


# ---------------------------------------------------------------------------------------
# Scene mapping shared by the adapters (and by the direct peer scripts' tests, which must
# NOT use it: they map the scene themselves).


def scene_arrays(scene: Any, peer: str, *, damping: bool) -> Dict[str, np.ndarray]:
    """The scene as the peers take it: positions (n, 3) (a planar scene at z = 0), masses
    (n,), pinned (n,), springs (m, 2), rest (m,), k (m,), kd (m,), gravity (3,).
    Refuses (OptionError naming the field and value) Rayleigh damping, and spring damping
    when the peer has none (``damping=False``)."""
    alpha, beta = scene.rayleigh
    if alpha != 0.0 or beta != 0.0:
        raise OptionError(
            f"peer method `{peer}` cannot represent Rayleigh damping (scene rayleigh = "
            f"({alpha}, {beta})): none of the peers has mass- or stiffness-proportional damping"
        )
    kd = np.asarray(scene.damping, dtype=np.float64)
    if not damping and np.any(kd != 0.0):
        i = int(np.flatnonzero(kd)[0])
        raise OptionError(
            f"peer method `{peer}` has no spring damping (scene springs[{i}].damping = {kd[i]} N s/m): "
            "run it on an undamped scene"
        )
    x = np.asarray(scene.positions, dtype=np.float64)
    g = np.asarray(scene.gravity, dtype=np.float64)
    if scene.dim == 2:
        x = np.column_stack([x, np.zeros(len(x))])
        g = np.array([g[0], g[1], 0.0])
    return {
        "positions": x,
        "masses": np.asarray(scene.masses, dtype=np.float64),
        "pinned": np.asarray(scene.pinned, dtype=bool),
        "springs": np.asarray(scene.springs, dtype=np.int64),
        "rest": np.asarray(scene.rest_lengths, dtype=np.float64),
        "k": np.asarray(scene.stiffness, dtype=np.float64),
        "kd": kd,
        "gravity": g,
    }


def colouring(nodes: int, springs: np.ndarray) -> np.ndarray:
    """A greedy colouring of the spring graph (node i gets the smallest colour none of
    its neighbours of lower index has): no spring joins two nodes of one colour, which is
    what VBD's parallel Gauss-Seidel sweep needs. Deterministic. A rope gets even/odd."""
    neighbours: List[List[int]] = [[] for _ in range(nodes)]
    for i, j in springs:
        neighbours[int(i)].append(int(j))
        neighbours[int(j)].append(int(i))
    colour = np.full(nodes, -1, dtype=np.int64)
    for i in range(nodes):
        taken = {int(colour[j]) for j in neighbours[i] if colour[j] >= 0}
        c = 0
        while c in taken:
            c += 1
        colour[i] = c
    return colour


def _to_dim(x3: np.ndarray, dim: int) -> np.ndarray:
    """(n, 3) back to the scene's (n, dim), float64, C-contiguous."""
    return np.ascontiguousarray(x3[:, :dim], dtype=np.float64)
