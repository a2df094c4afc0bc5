"""One pyPBD 2.2.2 configuration in its own process (pyPBD's Simulation is a process-wide
singleton), driven by :mod:`springbench.peers._pypbd` over its stdin/stdout pipe.

Protocol (pickled tuples, each preceded by its 8-byte little-endian length):
``("init", config)`` -> ``("ok", None)`` builds the model; ``("step", x, v)`` ((n, 3)
float64) sets every particle's position and velocity, takes one
``TimeStepController.step`` and answers ``("ok", (x, v))``; any failure answers
``("error", text)``. The worker exits on end of input (its parent closed the pipe or
died), on SIGINT (Ctrl-C) and, on Linux, when its parent dies (PR_SET_PDEATHSIG).
"""

from __future__ import annotations

import importlib
import os
import pickle
import signal
import struct
import sys
from typing import Any, BinaryIO, Dict, Optional, Tuple

import numpy as np


def _die_with_parent() -> None:
    """Linux: SIGKILL this process when its parent thread exits (prctl PR_SET_PDEATHSIG)."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):
            pass
    if os.getppid() == 1:  # the parent died before the prctl
        sys.exit(0)


def _read(stream: BinaryIO) -> Optional[Any]:
    head = stream.read(8)
    if len(head) < 8:
        return None
    (size,) = struct.unpack("<Q", head)
    body = stream.read(size)
    if len(body) < size:
        return None
    return pickle.loads(body)


def _write(stream: BinaryIO, message: Tuple[str, Any]) -> None:
    body = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(struct.pack("<Q", len(body)) + body)
    stream.flush()


class _Model:
    """The pyPBD model of one configuration."""

    def __init__(self, c: Dict[str, Any]) -> None:
        pbd: Any = importlib.import_module("pypbd")  # by name: type-checks without pyPBD

        sim = pbd.Simulation.getCurrent()
        sim.initDefault()
        self.model = sim.getModel()
        self.particles = self.model.getParticles()
        x, masses, pinned = c["positions"], c["masses"], c["pinned"]
        self.n = len(x)
        for p in x:
            self.particles.addVertex(np.asarray(p, dtype=np.float64))
        for i in range(self.n):
            # Inverse mass 0 (ParticleData::setMass sets invMass = 0 for mass 0): a pin.
            self.particles.setMass(i, 0.0 if pinned[i] else float(masses[i]))
        for s, (i, j) in enumerate(c["springs"]):
            if c["xpbd"]:
                self.model.addDistanceConstraint_XPBD(int(i), int(j), float(c["k"][s]))
            else:
                self.model.addDistanceConstraint(int(i), int(j), float(c["stiffness"]))
        self.model.initConstraintGroups()
        ts = sim.getTimeStep()
        ts.setValueUInt(pbd.TimeStepController.NUM_SUB_STEPS, int(c["substeps"]))
        ts.setValueUInt(pbd.TimeStepController.MAX_ITERATIONS, int(c["iterations"]))
        ts.setValueInt(pbd.TimeStepController.VELOCITY_UPDATE_METHOD, 0)  # first order
        pbd.TimeManager.getCurrent().setTimeStepSize(float(c["dt"]))
        self.dt = float(c["dt"])
        self.ts = ts
        self.tm = pbd.TimeManager.getCurrent()

    def step(self, x: np.ndarray, v: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        p = self.particles
        for i in range(self.n):
            p.setPosition(i, x[i])
            p.setVelocity(i, v[i])
        self.tm.setTimeStepSize(self.dt)  # step() divides it by the substeps and restores it
        self.ts.step(self.model)
        xo = np.empty((self.n, 3))
        vo = np.empty((self.n, 3))
        for i in range(self.n):
            xo[i] = p.getPosition(i)
            vo[i] = p.getVelocity(i)
        return xo, vo


def main() -> None:
    """Serves one configuration until its input ends."""
    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # Ctrl-C ends the worker at once
    inp, out = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr  # nothing but the protocol goes to the pipe
    model: Optional[_Model] = None
    while True:
        message = _read(inp)
        if message is None:
            return
        try:
            if message[0] == "init":
                model = _Model(message[1])
                _write(out, ("ok", None))
            elif message[0] == "step" and model is not None:
                _write(out, ("ok", model.step(message[1], message[2])))
            else:
                _write(out, ("error", f"unexpected message {message[0]!r}"))
        except Exception as e:  # noqa: BLE001 - any failure goes back to the parent
            _write(out, ("error", f"{type(e).__name__}: {e}"))


if __name__ == "__main__":
    main()
