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

from typing import Any, Dict, Optional

from ._core import (
    GRID_FIELDS,
    MethodError,
    OptionError,
    RunResult,
    Scene,
    SceneError,
    Simulation,
    SolverError,
    SpringbenchError,
    __version__,
    _advise,
    equilibrium,
    methods,
    modes,
)
from . import peers
from ._front import animate, convergence, run, stability_map, sweep
from ._suite import suite

__all__ = [
    "GRID_FIELDS",
    "advise",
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


def advise(
    scene: str,
    dt: float,
    stiffness: float,
    accuracy: float = 1e-3,
    reference_window: Optional[float] = None,
    jobs: Optional[int] = None,
) -> Dict[str, Any]:
    """Which method for this scene? Climbs every method up the iteration budgets
    1, 2, 5, 10, 20, 50, 100 (as ``springbench advise`` does: a method stops where more
    iterations cannot change its answer) on ``scene`` (a builder spec such as
    ``"cloth:nx=15,ny=15"``) at time step ``dt`` (s) and stiffness ``stiffness`` (N/m),
    and returns ``{"question", "grid", "ladder", "advice"}``: the grid of the rungs run
    (``springbench.sweep`` with its fields gives the same rows), each method's climb, and
    for each accuracy measure the methods that reach ``accuracy`` (m) cheapest per
    simulated second first, and the methods that fail and why (schema: docs/advise.md)."""
    import json

    return json.loads(_advise(scene, dt, stiffness, accuracy, reference_window, jobs))
