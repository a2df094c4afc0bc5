"""pyPBD 2.2.2 on springbench's rope or cloth WITHOUT springbench.peers: the peer's own
script, written from pyPBD's API (its Python demos' calls), to check the adapter against.

    OMP_NUM_THREADS=1 python pypbd_direct.py SCENE_SPEC K DT STEPS ITERATIONS xpbd|pbd

Builds the scene with springbench only to read its arrays (positions, masses, pins,
springs), then does everything else itself: vertices (a planar scene at z = 0), mass 0
for pins, one distance constraint per spring, one substep, ITERATIONS iterations, and
STEPS calls of TimeStepController.step from the initial state. Prints the positions
(n, 3) as JSON. One process per run: pyPBD's Simulation is a singleton.
"""

import json
import sys

import numpy as np
import pypbd as pbd

import springbench as sb


def main() -> None:
    spec, k, dt, steps, iterations, kind = sys.argv[1:7]
    scene = sb.Scene.from_spec(spec, float(k))
    x = np.asarray(scene.positions)
    if x.shape[1] == 2:
        x = np.column_stack([x, np.zeros(len(x))])
    sim = pbd.Simulation.getCurrent()
    sim.initDefault()
    model = sim.getModel()
    particles = model.getParticles()
    for p in x:
        particles.addVertex(p)
    for i, (m, pinned) in enumerate(zip(scene.masses, scene.pinned)):
        particles.setMass(i, 0.0 if pinned else float(m))
    for s, (i, j) in enumerate(scene.springs):
        if kind == "xpbd":
            model.addDistanceConstraint_XPBD(int(i), int(j), float(scene.stiffness[s]))
        else:
            model.addDistanceConstraint(int(i), int(j), 1.0)
    model.initConstraintGroups()
    ts = sim.getTimeStep()
    ts.setValueUInt(pbd.TimeStepController.NUM_SUB_STEPS, 1)
    ts.setValueUInt(pbd.TimeStepController.MAX_ITERATIONS, int(iterations))
    pbd.TimeManager.getCurrent().setTimeStepSize(float(dt))
    for _ in range(int(steps)):
        ts.step(model)
    print(json.dumps([list(map(float, particles.getPosition(i))) for i in range(len(x))]))


if __name__ == "__main__":
    main()
