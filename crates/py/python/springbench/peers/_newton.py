"""NVIDIA Newton 1.8.0 adapters (warp-lang 1.19.0): ``newton-xpbd``, ``newton-vbd``,
``newton-semi-implicit``.

The model is built once per instance with ``newton.ModelBuilder`` (y up, the scene's
gravity, particle radius 0, no ground plane, each spring's ke = k, kd = the scene's
dashpot damping c, rest length the scene's), on ``device`` ("cpu" by default; a CUDA
device when one exists). ``particle_max_velocity`` is raised from its 1e5 m/s default to
float32's largest value, so a blow-up is seen, not capped. VBD gets an explicit greedy
colouring of the spring graph (``builder.color()`` does not colour springs). Each
springbench step copies the state in (float32: warp's precision), takes ``substeps``
solver steps of dt/substeps with ``state.clear_forces()`` before each, and copies the
state out; pinned nodes (inverse mass 0, never integrated) are handed back with the
float64 values they came in with. ``iterations`` is the solver's own ``iterations``
(XPBD: Jacobi sweeps over the springs; VBD: Gauss-Seidel sweeps over the colours).
"""

from __future__ import annotations

import importlib
from typing import Any, Dict, Tuple

import numpy as np

from . import _to_dim, colouring, scene_arrays

_WARP_READY = False


def _warp() -> Any:
    global _WARP_READY
    # Imported by name: the package type-checks (stubtest) without the peers installed.
    wp: Any = importlib.import_module("warp")

    if not _WARP_READY:
        wp.config.quiet = True
        wp.init()
        _WARP_READY = True
    return wp


class _Newton:
    """Base of the Newton adapters (class attributes set by :func:`springbench.peers.method`)."""

    name = "newton"
    options: Dict[str, Any] = {}
    solver_kind = "xpbd"

    def __init__(self, scene: Any) -> None:
        wp = _warp()
        newton: Any = importlib.import_module("newton")

        a = scene_arrays(scene, self.name, damping=True)
        self.dim = scene.dim
        self.pinned = a["pinned"]
        self.n = len(a["positions"])
        self.device = str(self.options.get("device", "cpu"))
        self.substeps = int(self.options.get("substeps", 1))
        gravity = (float(a["gravity"][0]), float(a["gravity"][1]), float(a["gravity"][2]))
        builder = newton.ModelBuilder(up_axis=newton.Axis.Y, gravity=gravity)
        zero = wp.vec3(0.0, 0.0, 0.0)
        for i, p in enumerate(a["positions"]):
            mass = 0.0 if a["pinned"][i] else float(a["masses"][i])
            builder.add_particle(wp.vec3(*map(float, p)), zero, mass, radius=0.0)
        for s, (i, j) in enumerate(a["springs"]):
            builder.add_spring(int(i), int(j), float(a["k"][s]), float(a["kd"][s]), 0.0)
            builder.spring_rest_length[s] = float(a["rest"][s])
        builder.particle_max_velocity = float(np.finfo(np.float32).max)
        if self.solver_kind == "vbd":
            c = colouring(self.n, a["springs"])
            builder.set_coloring([np.flatnonzero(c == k).astype(np.int32) for k in range(int(c.max()) + 1)])
        self.model = builder.finalize(device=self.device)
        self.solver: Any
        if self.solver_kind == "xpbd":
            self.solver = newton.solvers.SolverXPBD(self.model, iterations=int(self.options["iterations"]))
        elif self.solver_kind == "vbd":
            self.solver = newton.solvers.SolverVBD(self.model, iterations=int(self.options["iterations"]))
        else:
            self.solver = newton.solvers.SolverSemiImplicit(self.model)
        self.s0: Any = self.model.state()
        self.s1: Any = self.model.state()
        self.control = self.model.control()
        self.x3 = np.zeros((self.n, 3), dtype=np.float32)
        self.v3 = np.zeros((self.n, 3), dtype=np.float32)
        self.wp = wp

    def step(self, x: np.ndarray, v: np.ndarray, dt: float) -> Tuple[np.ndarray, np.ndarray]:
        self.x3[:, : self.dim] = x
        self.v3[:, : self.dim] = v
        self.s0.particle_q.assign(self.x3)
        self.s0.particle_qd.assign(self.v3)
        h = dt / self.substeps
        for _ in range(self.substeps):
            self.s0.clear_forces()
            self.solver.step(self.s0, self.s1, self.control, None, h)
            self.s0, self.s1 = self.s1, self.s0
        xn = _to_dim(self.s0.particle_q.numpy().astype(np.float64), self.dim)
        vn = _to_dim(self.s0.particle_qd.numpy().astype(np.float64), self.dim)
        xn[self.pinned] = x[self.pinned]  # the peer held them; undo only the float32 rounding
        vn[self.pinned] = 0.0
        return xn, vn


class NewtonXPBD(_Newton):
    """Newton's XPBD (``newton-xpbd``)."""

    solver_kind = "xpbd"


class NewtonVBD(_Newton):
    """Newton's VBD (``newton-vbd``)."""

    solver_kind = "vbd"


class NewtonSemiImplicit(_Newton):
    """Newton's semi-implicit (symplectic) Euler (``newton-semi-implicit``)."""

    solver_kind = "semi"


#: The adapter base class of each Newton peer name.
ADAPTERS = {"newton-xpbd": NewtonXPBD, "newton-vbd": NewtonVBD, "newton-semi-implicit": NewtonSemiImplicit}
