"""pyPBD 2.2.2 adapters: ``pypbd-pbd`` and ``pypbd-xpbd``.

pyPBD (Bender's PositionBasedDynamics, ``Simulation/TimeStepController.cpp``): each of
``substeps`` substeps of h = dt/substeps integrates x and v by semi-implicit Euler
(``TimeIntegration::semiImplicitEuler``), projects every distance constraint
``iterations`` times, Gauss-Seidel over the constraint groups built by
``initConstraintGroups`` (``positionConstraintProjection``), then sets v = (x - x_old)/h
(``velocityUpdateFirstOrder``). ``pypbd-xpbd`` uses ``DistanceConstraint_XPBD`` with the
scene's k (alpha = 1/(k h^2), multiplier reset at iteration 0); ``pypbd-pbd`` the classic
``DistanceConstraint`` with the non-physical stiffness s (option ``stiffness``, default 1:
k plays no part). Gravity is pyPBD's fixed (0, -9.81, 0) (its ``gravitation`` parameter
is not exposed to Python): a scene with other gravity is refused, as are spring damping,
Rayleigh damping and rest lengths other than the initial distances (pyPBD's constraints
take their rest length from the positions they are added at). The state stays float64
(pyPBD's wheels are built with USE_DOUBLE_PRECISION).
"""

from __future__ import annotations

import os
import pickle
import struct
import subprocess
import sys
from typing import Any, Dict, Optional, Tuple

import numpy as np

from .._core import MethodError, OptionError
from . import _to_dim, scene_arrays


class _Worker:
    """The worker process of one configuration and its pipe."""

    def __init__(self, config: Dict[str, Any], threads: int) -> None:
        env = dict(os.environ, OMP_NUM_THREADS=str(threads))
        self.proc: Optional[subprocess.Popen] = subprocess.Popen(
            [sys.executable, "-m", "springbench.peers._pypbd_worker"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=env,
        )
        self.call("init", config)

    def call(self, kind: str, *args: Any) -> Any:
        proc = self.proc
        if proc is None or proc.stdin is None or proc.stdout is None:
            raise MethodError("pyPBD worker is closed")
        body = pickle.dumps((kind, *args), protocol=pickle.HIGHEST_PROTOCOL)
        try:
            proc.stdin.write(struct.pack("<Q", len(body)) + body)
            proc.stdin.flush()
            head = proc.stdout.read(8)
            if len(head) < 8:
                raise EOFError
            (size,) = struct.unpack("<Q", head)
            status, value = pickle.loads(proc.stdout.read(size))
        except (BrokenPipeError, EOFError, OSError) as e:
            code = proc.poll()
            raise MethodError(f"pyPBD worker process ended (exit status {code})") from e
        if status != "ok":
            raise MethodError(f"pyPBD worker: {value}")
        return value

    def close(self) -> None:
        proc, self.proc = self.proc, None
        if proc is None:
            return
        try:
            if proc.stdin is not None:
                proc.stdin.close()  # the worker exits on end of input
            proc.wait(timeout=5)
        except (OSError, subprocess.TimeoutExpired):
            proc.kill()
            proc.wait()
        finally:
            if proc.stdout is not None:
                proc.stdout.close()


class _PyPBD:
    """Base of the two pyPBD adapters (the class attributes are set by
    :func:`springbench.peers.method`)."""

    name = "pypbd"
    options: Dict[str, Any] = {}
    xpbd = True

    def __init__(self, scene: Any) -> None:
        a = scene_arrays(scene, self.name, damping=False)
        if not np.allclose(a["gravity"], [0.0, -9.81, 0.0], rtol=0.0, atol=0.0):
            raise OptionError(
                f"peer method `{self.name}`: pyPBD's gravity is fixed at (0, -9.81, 0) m/s^2, "
                f"the scene's is {tuple(a['gravity'])}"
            )
        d = a["positions"][a["springs"][:, 0]] - a["positions"][a["springs"][:, 1]]
        initial = np.sqrt((d * d).sum(axis=1))
        bad = np.flatnonzero(np.abs(initial - a["rest"]) > 1e-12 * np.maximum(a["rest"], 1.0))
        if len(bad):
            s = int(bad[0])
            raise OptionError(
                f"peer method `{self.name}`: pyPBD takes rest lengths from the initial positions, "
                f"but springs[{s}] has rest length {a['rest'][s]} m at initial distance {initial[s]} m"
            )
        self.dim = scene.dim
        self.pinned = a["pinned"]
        self.dt: Optional[float] = None
        self.config = {
            "xpbd": self.xpbd,
            "positions": a["positions"],
            "masses": a["masses"],
            "pinned": a["pinned"],
            "springs": a["springs"],
            "k": a["k"],
            "stiffness": float(self.options.get("stiffness", 1.0)),
            "iterations": int(self.options["iterations"]),
            "substeps": int(self.options["substeps"]),
        }
        self.worker: Optional[_Worker] = None

    def step(self, x: np.ndarray, v: np.ndarray, dt: float) -> Tuple[np.ndarray, np.ndarray]:
        if self.worker is None or self.dt != dt:
            if self.worker is not None:
                self.worker.close()
            self.dt = dt
            self.worker = _Worker(dict(self.config, dt=dt), int(self.options["threads"]))
        x3 = np.zeros((len(x), 3))
        v3 = np.zeros((len(x), 3))
        x3[:, : self.dim] = x
        v3[:, : self.dim] = v
        xo, vo = self.worker.call("step", x3, v3)
        # float64 both ways: pinned nodes (mass 0, never integrated) come back as sent,
        # which the run loop checks.
        return _to_dim(xo, self.dim), _to_dim(vo, self.dim)

    def close(self) -> None:
        """Ends the worker process (also done when the adapter is collected)."""
        if self.worker is not None:
            self.worker.close()
            self.worker = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass


class PyPBDXPBD(_PyPBD):
    """pyPBD's XPBD distance constraints (``pypbd-xpbd``)."""

    xpbd = True


class PyPBDPBD(_PyPBD):
    """pyPBD's classic PBD distance constraints (``pypbd-pbd``)."""

    xpbd = False


#: The adapter base class of each pyPBD peer name.
ADAPTERS = {"pypbd-xpbd": PyPBDXPBD, "pypbd-pbd": PyPBDPBD}
