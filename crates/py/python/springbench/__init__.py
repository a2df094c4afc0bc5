"""springbench: mass-spring integrators for physics-based animation.

Everything is computed by the Rust core (``springbench._core``); this package
re-exports it, with peer method names (``springbench.peers``: Newton's and pyPBD's
solvers) resolved in ``run``, ``sweep``, ``stability_map`` and ``animate``
(``springbench._front``), and ``convergence``: one step's distance to the converged
backward-Euler step against iterations, ours and the peers'. Units are SI (m, kg, s, N, J), y is up.

>>> import springbench as sb
>>> scene = sb.Scene.rope(stiffness=1e6)
>>> result = sb.run(scene, "backward-euler", dt=0.001, iterations=5)
>>> result.outcome
'rest'
"""

from ._core import (
    MethodError,
    OptionError,
    RunResult,
    Scene,
    SceneError,
    Simulation,
    SolverError,
    SpringbenchError,
    __version__,
    equilibrium,
    methods,
    modes,
)
from . import peers
from ._front import animate, convergence, run, stability_map, sweep
from ._suite import suite

__all__ = [
    "MethodError",
    "OptionError",
    "RunResult",
    "Scene",
    "SceneError",
    "Simulation",
    "SolverError",
    "SpringbenchError",
    "__version__",
    "animate",
    "convergence",
    "equilibrium",
    "methods",
    "modes",
    "peers",
    "run",
    "stability_map",
    "suite",
    "sweep",
]
