"""springbench: mass-spring integrators for physics-based animation.

Everything is computed by the Rust core (``springbench._core``); this package only
re-exports it. Units are SI (m, kg, s, N, J), y is up.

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
    animate,
    equilibrium,
    methods,
    modes,
    run,
    stability_map,
    sweep,
)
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
    "equilibrium",
    "methods",
    "modes",
    "run",
    "stability_map",
    "suite",
    "sweep",
]
