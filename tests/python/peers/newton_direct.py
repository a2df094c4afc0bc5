"""Newton 1.8.0 (warp-lang 1.19.0, CPU) on springbench's rope or cloth WITHOUT
springbench.peers: the peer's own script, written from Newton's examples' calls
(ModelBuilder, add_particle, add_spring, finalize, solver.step), to check the adapter.

``steps(scene, solver, dt, steps, iterations)`` builds the model itself (Y up, the
scene's gravity, radius 0, no ground, ke = k, kd = 0, Newton's own rest lengths from the
initial positions, a first-fit colouring for VBD: even/odd on a rope) and returns the
positions (n, 3) after ``steps`` steps from the initial state.
"""

import numpy as np
import warp as wp

import newton


def _colours(scene) -> np.ndarray:
    """First-fit colours (node by node, the smallest colour no neighbour has): VBD's
    Gauss-Seidel order is colour by colour, so the check uses the same rule."""
    n = scene.num_nodes
    nb = [set() for _ in range(n)]
    for i, j in scene.springs:
        nb[int(i)].add(int(j))
        nb[int(j)].add(int(i))
    c = [-1] * n
    for i in range(n):
        used = {c[j] for j in nb[i]}
        c[i] = next(k for k in range(n) if k not in used)
    return np.array(c)


def steps(scene, solver: str, dt: float, count: int, iterations: int) -> np.ndarray:
    wp.init()
    x = np.asarray(scene.positions)
    if x.shape[1] == 2:
        x = np.column_stack([x, np.zeros(len(x))])
    g = list(map(float, scene.gravity)) + [0.0] * (3 - scene.dim)
    builder = newton.ModelBuilder(up_axis=newton.Axis.Y, gravity=tuple(g))
    for i, p in enumerate(x):
        builder.add_particle(wp.vec3(*map(float, p)), wp.vec3(0.0, 0.0, 0.0), 0.0 if scene.pinned[i] else float(scene.masses[i]), radius=0.0)
    for s, (i, j) in enumerate(scene.springs):
        builder.add_spring(int(i), int(j), float(scene.stiffness[s]), 0.0, 0.0)
    if solver == "vbd":
        c = _colours(scene)
        builder.set_coloring([np.flatnonzero(c == k).astype(np.int32) for k in range(c.max() + 1)])
    model = builder.finalize(device="cpu")
    if solver == "xpbd":
        s = newton.solvers.SolverXPBD(model, iterations=iterations)
    elif solver == "vbd":
        s = newton.solvers.SolverVBD(model, iterations=iterations)
    else:
        s = newton.solvers.SolverSemiImplicit(model)
    s0, s1 = model.state(), model.state()
    control = model.control()
    for _ in range(count):
        s0.clear_forces()
        s.step(s0, s1, control, None, dt)
        s0, s1 = s1, s0
    return s0.particle_q.numpy().astype(np.float64)
