"""Type stub of the compiled module ``springbench._core`` (re-exported by ``springbench``).

Every docstring here is also the runtime ``__doc__`` of the same name (the Rust doc
comments of ``crates/py/src`` carry the same text); ``tests/python/test_docs.py`` checks
that they agree. A missing numeric value is ``float('nan')``, a missing text ``None``.

Errors are ``SpringbenchError`` subclasses naming the argument and the value; an
argument of the wrong Python type (a float or a str where an int is expected, a str
where a list is) raises ``TypeError``, as usual in Python.
"""

import os
from typing import Any, Callable, Dict, List, Mapping, Optional, Protocol, Sequence, Tuple, TypedDict, Union, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "MethodError",
    "OptionError",
    "RunResult",
    "Scene",
    "SceneError",
    "Simulation",
    "SolverError",
    "SpringbenchError",
    "animate",
    "equilibrium",
    "methods",
    "modes",
    "run",
    "stability_map",
    "sweep",
    "__version__",
    "GRID_FIELDS",
    # Tasks of springbench._dask (JSON in, JSON out), not part of the public API.
    "_sweep_context",
    "_sweep_cell",
    "_advise",
    "_suite",
    "_suite_methods",
]

__version__: str
GRID_FIELDS: Tuple[str, ...]

_ArrayLike = npt.ArrayLike
_F64Array = npt.NDArray[np.float64]
_OptionValue = Union[bool, int, float, str]
_Path = Union[str, "os.PathLike[str]"]

class SpringbenchError(Exception):
    """Base class of every error raised by springbench."""

class SceneError(SpringbenchError, ValueError):
    """An invalid scene, scene file, state or array (wrong shape, dtype, NaN, ...).

    Errors found by the core's scene validation carry ``field``, ``value`` and
    ``reason`` attributes; they are ``None`` otherwise.
    """

    field: Optional[str]
    value: Optional[str]
    reason: Optional[str]

class OptionError(SpringbenchError, ValueError):
    """An unknown method or method option, or a parameter out of its domain (dt <= 0, ...)."""

class SolverError(SpringbenchError, RuntimeError):
    """A numerical failure: a matrix that is not positive definite, no equilibrium
    found, a simulation whose state became non-finite."""

class MethodError(SpringbenchError, RuntimeError):
    """A method written in Python failed: its class or step() raised (the exception is
    this one's ``__cause__``), or step() broke its contract (returned arrays of the
    wrong shape or dtype, moved a pinned node). The message names the method."""

class _Stepper(Protocol):
    def step(self, positions: _F64Array, velocities: _F64Array, dt: float, /) -> Tuple[_ArrayLike, _ArrayLike]: ...

# A registry name, or a method written in Python: a class (or callable) taking the scene.
_Method = Union[str, Callable[[Scene], _Stepper]]

class _OptionInfo(TypedDict):
    name: str
    default: _OptionValue
    unit: str
    doc: str

class _MethodInfo(TypedDict):
    name: str
    summary: str
    reference: str
    options: List[_OptionInfo]

class _StepReport(TypedDict):
    iterations: int
    residual: float
    max_violation_m: float

class _EnergyDict(TypedDict):
    kinetic: float
    elastic: float
    gravity: float

@final
class Scene:
    """A mass-spring scene (nodes, springs, pinned nodes, gravity) in 2 or 3 dimensions,
    validated by the core. Immutable; picklable; scenes compare equal when all their
    numbers do.

    Scene(positions, masses, springs, rest_lengths, stiffness, pinned=None, gravity=None)
    builds one from arrays: positions (n, dim) real, dim 2 or 3 (m); masses (n,) (kg,
    > 0 on free nodes); springs (m, 2) integer node indices; rest_lengths (m,) (m);
    stiffness (m,) or a scalar (N/m); pinned a boolean mask (n,) or a sequence of node
    indices (default none); gravity (dim,) (m/s², default 9.81 along -y). Raises
    SceneError for a wrong shape or dtype, a non-finite number, a mass <= 0 on a free
    node, a stiffness or rest length <= 0, or a node index out of range.
    """

    def __new__(
        cls,
        positions: _ArrayLike,
        masses: _ArrayLike,
        springs: _ArrayLike,
        rest_lengths: _ArrayLike,
        stiffness: Union[float, _ArrayLike],
        pinned: Optional[_ArrayLike] = None,
        gravity: Optional[_ArrayLike] = None,
    ) -> Scene: ...
    @staticmethod
    def rope(
        nodes: int = 10,
        length: float = 1.0,
        mass: float = 0.1,
        total_mass: Optional[float] = None,
        stiffness: float = 1e3,
        pinned: Optional[Sequence[int]] = None,
        span: Optional[float] = None,
        gravity: float = 9.81,
        dim: int = 2,
        damping: float = 0.0,
        rayleigh_mass: float = 0.0,
        rayleigh_stiffness: float = 0.0,
    ) -> Scene:
        """The study's rope: `nodes` nodes in a straight horizontal line from the origin to
        (`span`, 0) (default `length`, m), springs between neighbours with rest length
        `length`/(`nodes` - 1) and stiffness `stiffness` (N/m), `mass` kg per node (or
        `total_mass` kg shared equally, if given), `pinned` nodes fixed (default the two
        ends), gravity `gravity` m/s² along -y, in `dim` (2 or 3) dimensions; `damping`
        N·s/m axial dashpots on every spring, Rayleigh damping `rayleigh_mass` α (1/s) and
        `rayleigh_stiffness` β (s) (default none). Raises SceneError."""
    @staticmethod
    def cloth(
        nx: int = 10,
        ny: int = 10,
        width: float = 1.0,
        depth: float = 1.0,
        total_mass: float = 1.0,
        stiffness: float = 1e3,
        shear: float = 1.0,
        bend: float = 0.0,
        pins: Union[None, str, Sequence[int]] = None,
        gravity: float = 9.81,
        membrane_stiffness: Optional[float] = None,
    ) -> Scene:
        """The cloth builder: an `nx` x `ny` sheet `width` x `depth` m flat in the x-z plane
        at y = 0 (node (i, j), index j*nx + i, at (i*width/(nx-1), 0, j*depth/(ny-1))),
        `total_mass` kg shared equally, structural springs of `stiffness` N/m between grid
        neighbours, shear springs (ratio `shear` to it, 0 leaves them out) on both
        diagonals of every cell, bend springs (ratio `bend`, default none) to second
        neighbours, `pins` "corners", "edge" (row j = 0), "boundary" or node indices,
        gravity `gravity` m/s² along -y. `membrane_stiffness` Y (N/m), if given, replaces
        `stiffness` by the in-plane stiffness that is fixed under refinement (k = Y on
        square cells; see the README's Scenes section). Raises SceneError."""
    @staticmethod
    def block(
        nx: int = 5,
        ny: int = 5,
        nz: int = 5,
        size: float = 0.5,
        total_mass: float = 1.0,
        stiffness: float = 1e3,
        pins: Optional[Sequence[int]] = None,
        gravity: float = 9.81,
    ) -> Scene:
        """The block builder: an `nx` x `ny` x `nz` lattice filling a cube of edge `size` m
        (node (i, j, l), index (l*ny + j)*nx + i, at (i, j, l)*size/(n-1), y up), every
        cell's 12 edges, 12 face diagonals and 4 body diagonals as springs of `stiffness`
        N/m (each once), `total_mass` kg shared equally, `pins` node indices (default None:
        the top face j = ny - 1), gravity `gravity` m/s² along -y. Raises SceneError."""
    @staticmethod
    def from_obj(
        path: _Path,
        stiffness: float = 1e3,
        shear: bool = False,
        bend: bool = False,
        mass: Optional[float] = None,
        vertex_mass: Optional[float] = None,
        pins: Union[None, str, Sequence[int]] = None,
        pin_tolerance: float = 1e-6,
        gravity: float = 9.81,
    ) -> Scene:
        """The mesh builder: the triangle, quad or polygon mesh of an OBJ file, faces as
        written. Every unique edge is a spring of `stiffness` N/m (rest length its initial
        length); `shear` adds the diagonals of every non-triangle face, `bend` a spring
        between the two vertices opposite each edge shared by two triangles. Mass: `mass`
        kg in total shared equally (default 1) or `vertex_mass` kg per vertex. `pins`:
        None (no pins), "top" (the vertices within `pin_tolerance` m of the highest y),
        "box:x0;y0;z0;x1;y1;z1" (inside that box) or node indices (node n is the n-th
        vertex in the order the faces first use them). Gravity `gravity` m/s² along -y.
        Raises OSError if the file cannot be read, SceneError naming the file and the
        line, face or vertex for a bad mesh."""
    @staticmethod
    def from_spec(spec: str, stiffness: Optional[float] = None) -> Scene:
        """The scene a builder spec names, as the command line's --scene takes it: "rope",
        "rope:nodes=20", "cloth:nx=20,ny=20,pins=edge", "block:n=8",
        "mesh:model.obj,pins=top". `stiffness` (N/m), if given, replaces the builder's
        structural stiffness. Raises SceneError naming the builder, the parameter and the
        value (unknown ones list the valid ones)."""
    @staticmethod
    def from_file(path: _Path) -> Scene:
        """Reads a TOML scene file (the format `springbench scene` writes). Raises
        SceneError naming the file, the field and the value, or OSError if the file
        cannot be read."""
    @staticmethod
    def from_toml(text: str) -> Scene:
        """Parses a TOML scene (the format `springbench scene` writes). Raises SceneError."""
    def to_toml(self) -> str:
        """The scene as TOML; `Scene.from_toml` reads it back exactly."""
    def to_file(self, path: _Path) -> None:
        """Writes the scene as a TOML file; `Scene.from_file` reads it back exactly."""
    def with_stiffness(self, stiffness: float) -> Scene:
        """The same scene with every spring's stiffness set to `stiffness` (N/m). Raises
        SceneError unless it is finite and > 0."""
    def with_damping(self, damping: float = 0.0, rayleigh_mass: float = 0.0, rayleigh_stiffness: float = 0.0) -> Scene:
        """The same scene with physical damping (docs/damping.md): every spring's axial dashpot
        set to `damping` N·s/m (if non-zero) and Rayleigh damping `rayleigh_mass` α (1/s),
        `rayleigh_stiffness` β (s) (if either is non-zero). Raises SceneError unless each is
        finite and >= 0."""
    @property
    def damping(self) -> _F64Array:
        """Each spring's axial dashpot coefficient (N·s/m), shape (springs,)."""
    @property
    def rayleigh(self) -> Tuple[float, float]:
        """Rayleigh damping (α 1/s, β s): C = α·M + β·K(x)."""
    @property
    def dim(self) -> int:
        """Dimension, 2 or 3."""
    @property
    def num_nodes(self) -> int:
        """Number of nodes."""
    @property
    def num_springs(self) -> int:
        """Number of springs."""
    @property
    def positions(self) -> _F64Array:
        """Initial node positions, (nodes, dim) float64 (m)."""
    @property
    def masses(self) -> _F64Array:
        """Node masses, (nodes,) float64 (kg)."""
    @property
    def pinned(self) -> npt.NDArray[np.bool_]:
        """Which nodes are pinned, (nodes,) bool."""
    @property
    def springs(self) -> npt.NDArray[np.int64]:
        """Spring end nodes, (springs, 2) int64 node indices."""
    @property
    def rest_lengths(self) -> _F64Array:
        """Spring rest lengths, (springs,) float64 (m)."""
    @property
    def stiffness(self) -> _F64Array:
        """Spring stiffnesses, (springs,) float64 (N/m)."""
    @property
    def gravity(self) -> _F64Array:
        """Gravitational acceleration, (dim,) float64 (m/s²)."""
    def __eq__(self, other: object, /) -> bool: ...

@final
class Simulation:
    """One scene, one method with its options and time step, and the current state
    (starting at the scene's initial state); `step()` advances it exactly as `run` does.
    Calls on one simulation from several threads are serialised.

    Simulation(scene, method="xpbd", dt=0.01, iterations=None, **options): `method` a
    registry name (see `methods()`), `dt` the time step (s), `iterations` the iteration
    count (None: the method's default), `options` the method's options as keywords
    (bool, int, float or str). Raises OptionError for an unknown method or option, a
    value out of its domain or dt <= 0; SolverError if the method cannot be built.
    """

    def __new__(
        cls,
        scene: Scene,
        method: str = "xpbd",
        dt: float = 0.01,
        iterations: Optional[int] = None,
        **options: _OptionValue,
    ) -> Simulation: ...
    def step(self, n: int = 1) -> Optional[_StepReport]:
        """Advances `n` time steps (n >= 0; the GIL is released for n > 1, and Ctrl-C then
        raises KeyboardInterrupt within a few steps, the state that of the last step taken)
        and returns the last step's report {iterations, residual, max_violation_m} (None
        for n = 0 before any step). Raises OptionError for n < 0, n beyond 64 bits or n
        steps over the default work limit (1e10 iterations); SolverError if a
        step fails or the state becomes non-finite, the state then being the last good
        one."""
    def set_state(self, positions: _ArrayLike, velocities: Optional[_ArrayLike] = None) -> None:
        """Replaces the current state (time and step count are kept): `positions` and
        `velocities` (default zero) are real arrays of shape (nodes, dim), finite. Raises
        SceneError otherwise. The energy bound of the divergence check is then that of a
        run starting at this state."""
    def energy(self) -> _EnergyDict:
        """Kinetic, elastic and gravity energy of the current state (J)."""
    @property
    def positions(self) -> _F64Array:
        """Current node positions, (nodes, dim) float64 copy (m)."""
    @property
    def velocities(self) -> _F64Array:
        """Current node velocities, (nodes, dim) float64 copy (m/s)."""
    @property
    def time(self) -> float:
        """Simulated time (s): steps taken × dt."""
    @property
    def steps(self) -> int:
        """Steps taken."""
    @property
    def last_report(self) -> Optional[_StepReport]:
        """The last step's report {iterations, residual, max_violation_m}, None before the
        first step."""
    @property
    def scene(self) -> Scene:
        """The scene."""
    @property
    def method(self) -> str:
        """The method's registry name."""
    @property
    def dt(self) -> float:
        """Time step (s)."""
    @property
    def iterations(self) -> Optional[int]:
        """The iteration count in effect, None if the method has none."""
    @property
    def options(self) -> Dict[str, _OptionValue]:
        """The method options as given (`iterations` included if given), as a dict."""

@final
class RunResult:
    """The result of `run`: the summary of `springbench run --json` as attributes (a
    number that is not defined is NaN here, null in the JSON), and the recorded time
    series as numpy arrays."""

    @property
    def method(self) -> str:
        """Registry name of the method."""
    @property
    def time_step_s(self) -> float:
        """Time step (s)."""
    @property
    def iterations(self) -> Optional[int]:
        """The configured iteration count, None if the method has none."""
    @property
    def steps(self) -> int:
        """Steps taken."""
    @property
    def simulated_s(self) -> float:
        """Simulated time (s)."""
    @property
    def outcome(self) -> str:
        """'rest', 'horizon' or 'diverged'."""
    @property
    def diverged_at_s(self) -> float:
        """When the run diverged (s), NaN if it did not."""
    @property
    def divergence(self) -> Optional[str]:
        """Why the run diverged, None if it did not."""
    @property
    def time_to_rest_s(self) -> float:
        """Start of the final below-threshold window (s), NaN if the run did not come to
        rest."""
    @property
    def rest_threshold_j(self) -> float:
        """The rest threshold the run used (J): the `rest_threshold` given, or the scene's own."""
    @property
    def kinetic_energy_j(self) -> float:
        """Final kinetic energy (J); the series is `kinetic_j`."""
    @property
    def positions_m(self) -> _F64Array:
        """Final node positions, (nodes, dim) float64 (m)."""
    @property
    def error_max_m(self) -> float:
        """Max distance of the final shape from the exact equilibrium (m), NaN if that is
        not defined."""
    @property
    def error_rms_m(self) -> float:
        """RMS distance of the final shape from the exact equilibrium (m), NaN if that is
        not defined."""
    @property
    def equilibrium_error(self) -> Optional[str]:
        """Why the exact equilibrium (and so the error attributes) is missing, None if it is
        not (a scene with nothing pinned has none)."""
    @property
    def mean_iterations(self) -> float:
        """Mean iterations per step."""
    @property
    def max_residual(self) -> float:
        """Largest per-step residual (a method-specific measure), NaN if the method
        reports none."""
    @property
    def max_violation_m(self) -> float:
        """Largest spring stretch |l - l0| during the run (m)."""
    @property
    def wall_s(self) -> float:
        """Wall time of the step loop (s)."""
    @property
    def wall_per_step_s(self) -> float:
        """Wall time per step (s)."""
    @property
    def time_s(self) -> _F64Array:
        """Time of every energy sample (s), (samples,): 0 and every step."""
    @property
    def kinetic_j(self) -> _F64Array:
        """Kinetic energy at each sample (J), (samples,)."""
    @property
    def elastic_j(self) -> _F64Array:
        """Elastic energy at each sample (J), (samples,)."""
    @property
    def gravity_j(self) -> _F64Array:
        """Gravity potential at each sample (J), (samples,)."""
    @property
    def frame_time_s(self) -> _F64Array:
        """Time of every position frame (s), (frames,)."""
    @property
    def positions(self) -> _F64Array:
        """Node positions at each frame, (frames, nodes, dim) float64 (m)."""
    def summary(self) -> Dict[str, Any]:
        """The summary as a dict with the keys and values of `springbench run --json`:
        positions_m as nested lists and a number that is not defined as None (JSON null),
        so `json.dumps` writes the CLI's JSON."""

def methods() -> List[_MethodInfo]:
    """The registered methods: [{name, summary, reference, options: [{name, default,
    unit, doc}]}], with each option's default as a Python value (parsed like user input)."""

def run(
    scene: Scene,
    method: _Method,
    dt: Union[float, str],
    iterations: Optional[int] = None,
    horizon: float = 60.0,
    rest_threshold: Optional[float] = None,
    settle: float = 1.0,
    record_every: Optional[int] = None,
    stop_at_rest: bool = True,
    max_steps: Optional[float] = None,
    max_memory: Optional[float] = None,
    max_work: Optional[float] = None,
    **options: _OptionValue,
) -> RunResult:
    """Runs `method` on `scene` exactly like `springbench run` (GIL released) and
    compares the final shape with the exact equilibrium. `dt` time step (s);
    `iterations` (None: the method's default); `horizon` simulated time limit (s);
    `rest_threshold` (J; None: the scene's own, 1e-3 J on the study's rope, see
    docs/rest-rule.md) and `settle` (s) the rest rule; `dt` may also be a string, `"1/60"`
    or `"60fps"`; `record_every` steps between
    position frames (None: every 10 ms); `stop_at_rest` ends the run at rest; `options`
    the method's options as keywords; `max_steps`, `max_memory` (GiB) and `max_work`
    (iterations summed over steps, substeps and the reference's internal steps counted)
    raise the resource limits (None: 1e8 steps, 8 GiB, 1e10), all checked before the run
    starts. Ctrl-C raises KeyboardInterrupt within a few steps. Raises OptionError for an unknown method or
    option, a parameter out of its domain or a run over the limits, SolverError for a
    numerical failure; a run that diverges is a result (outcome 'diverged'), not an error.
    `method` is a registry name or a method written in Python: a class (or callable)
    taking the scene whose instance has `step(positions, velocities, dt)` returning the
    next `(positions, velocities)`, (nodes, dim) float64 arrays (the arrays it is given
    are reused between steps; copy them to keep them); it is named by its `name`
    attribute (else its `__name__`), counts elastic energy in the divergence bound
    unless its `uses_stiffness` attribute is False, takes no iterations or options, and
    holds the GIL for each step. Raises MethodError if that code raises (the exception
    is its `__cause__`; a KeyboardInterrupt it raises stays a KeyboardInterrupt), returns
    arrays of the wrong shape or of a dtype other than float64, or moves a pinned node;
    a NaN it returns is a divergence."""

def equilibrium(scene: Scene, max_memory: Optional[float] = None) -> _F64Array:
    """The exact static equilibrium of `scene` (no integrator), (nodes, dim) float64 (m).
    GIL released; Ctrl-C raises KeyboardInterrupt at once (the solver stops after the
    factorisation in progress). `max_memory` (GiB, None: 8) bounds
    Newton's system with its factor's fill-in, checked before it is built. Raises
    SolverError if none is found, OptionError above the limit."""

def modes(scene: Scene, count: int = 6, solver: str = "auto") -> Tuple[_F64Array, _F64Array]:
    """The `count` lowest vibration modes of `scene` about its exact equilibrium (linear modal
    analysis, K phi = omega^2 M phi over the free coordinates): a tuple of the angular
    frequencies omega (rad/s, ascending, (count,)) and the mass-normalised shapes
    ((count, nodes, dim), zero at pins). `solver` is "auto" (dense up to 400 free
    coordinates, else shift-invert Lanczos), "dense" or "lanczos". GIL released. Raises
    SolverError if no equilibrium is found; ValueError for a bad argument, a scene without
    pins or one whose stiffness matrix is not positive definite at the equilibrium."""

def sweep(
    methods: Optional[Sequence[_Method]] = None,
    iterations: Optional[Mapping[str, Sequence[int]]] = None,
    time_steps: Optional[Sequence[Union[float, str]]] = None,
    stiffnesses: Optional[Sequence[float]] = None,
    nodes: Optional[Sequence[int]] = None,
    horizon: Optional[float] = None,
    rest_threshold: Optional[float] = None,
    settle: Optional[float] = None,
    reference_window: Optional[float] = None,
    static_bias: Optional[bool] = None,
    scene: Optional[Scene] = None,
    jobs: Optional[int] = None,
    max_steps: Optional[float] = None,
    max_memory: Optional[float] = None,
    client: Optional[Any] = None,
    scenes: Optional[Sequence[str]] = None,
    max_work: Optional[float] = None,
    reference_agreement: Optional[float] = None,
    blow_up_factor: Optional[float] = None,
    study_base: Optional[bool] = None,
    preset: Optional[str] = None,
) -> List[Dict[str, Any]]:
    """Runs a sweep like `springbench sweep` (arguments left None take the preset's, the study's by
    default; GIL released) and returns one dict per row with sweep.csv's column names,
    so `pandas.DataFrame(springbench.sweep())` is the table (accuracy three ways:
    `static_bias_max_m`, `error_max_m`, and `trajectory_error_max_m` /
    `trajectory_error_rms_m` / `trajectory_error_window_s` against the reference
    trajectory, docs/accuracy.md). An empty cell of a numeric
    column is NaN (its pandas column stays float64), of a text column (`divergence`)
    None. `max_steps`, `max_memory` (GiB) and `max_work` (iterations summed over a run's
    steps) raise the resource limits (None: 1e8 steps per run, 8 GiB, 1e10), every run
    checked before any starts; `jobs` is at most 256. Ctrl-C stops every running cell and
    raises KeyboardInterrupt. Raises OptionError for an invalid grid or one over the limits. With
    `client` (a `dask.distributed.Client`), the cells run as Dask tasks on its workers (each
    context once, the cells that need it after it; a killed worker's cells are rerun) and
    the rows are the same as a local run's; `jobs` is then ignored. `scenes` (a list of
    builder specs or scene files, e.g. `["cloth", "cloth:nx=20,ny=20"]`, each parsed once) is the scenes axis in place of
    the ropes of `nodes`, each rebuilt at every stiffness; the `scene` column names it.
    `methods` may include methods written in Python (classes, as for `run`): their rows
    then end with a `custom` key, True on theirs and False on the others (a sweep of
    registry methods only has exactly sweep.csv's columns). Their steps take the GIL, so
    they run one at a time while the registry's run in parallel; rows keep grid order.
    `preset` ("study", the default, "extended" or "damping") is the grid the other
    arguments apply to, as `sweep --preset`; `blow_up_factor` is the divergence bound F
    and `study_base=False` skips the study's base solution, as their flags. The grid's
    arguments are a sweep file's keys (`GRID_FIELDS`), so
    `sweep(**tomllib.load(open("my-sweep.toml", "rb")))` runs that file.
    Raises MethodError as `run` does; Python methods cannot go to a Dask `client`.
    `reference_agreement` (m) ends the reference window where the reference and a looser
    twin of it differ by more than that (where it stops being trustworthy; None: the
    whole window), as `sweep --reference-agreement`. The cost of each run is in `wall_s`
    / `wall_per_step_s` / `wall_per_simulated_s` (wall time) and `cpu_s` /
    `cpu_per_simulated_s` (the CPU time of the threads that ran it, which the machine's
    load does not inflate; docs/sweep.md); both differ between reruns."""

def stability_map(
    methods: Optional[Sequence[_Method]] = None,
    iterations: Optional[Sequence[int]] = None,
    time_steps: Optional[Sequence[Union[float, str]]] = None,
    stiffnesses: Optional[Sequence[float]] = None,
    nodes: Optional[int] = None,
    horizon: Optional[float] = None,
    tolerance: Optional[float] = None,
    jobs: Optional[int] = None,
    client: Optional[Any] = None,
    scene: Optional[Union[Scene, str]] = None,
    max_steps: Optional[float] = None,
    max_memory: Optional[float] = None,
    max_work: Optional[float] = None,
) -> List[Dict[str, Any]]:
    """Maps where each method is stable and accurate, like `springbench stability` (arguments
    left None take its defaults: every method but `reference`, iterations 1, 5, 20, 100,
    dt and k 7 log-spaced values over 1e-4…1e-1 s and 1e2…1e8 N/m, a 10-node rope,
    horizon 20 s, tolerance 0.05; GIL released) and returns one dict per cell with
    stability.csv's column names, `class` one of ok, inaccurate, no-rest, diverged. With
    `client` (a `dask.distributed.Client`) the cells run as Dask tasks, with the same rows
    as a local run; `jobs` is then ignored. `max_steps`, `max_memory` (GiB) and `max_work`
    are the resource limits, as for `sweep`; Ctrl-C raises KeyboardInterrupt. Raises
    OptionError for an invalid grid or one over the limits.
    `methods` may include methods written in Python, as for `sweep` (their rows are
    marked `custom`). `scene` is a builder spec (e.g. "cloth:nx=4,ny=4"), rebuilt at every
    stiffness with its shear and bend ratios kept, or a `Scene`, every spring set to each
    stiffness (its `scene` column is "custom"), in place of the rope of `nodes`."""

def _sweep_context(spec: str) -> str:
    """Computes one sweep context from its spec (JSON of the core's ContextSpec) and returns
    it as JSON: the task a Dask worker runs once per (stiffness, scene). GIL released."""

def _sweep_cell(context: str, cell: str) -> str:
    """Runs one sweep cell (JSON of the core's Cell) against its computed context (JSON from
    `_sweep_context`) and returns its row as JSON: the task a Dask worker runs per cell.
    GIL released."""

def _suite_methods(quick: bool = False) -> list[str]:
    """The labels of the suite's own methods (`quick`: the quick suite's), in table order."""

def _suite(
    machine_json: str,
    quick: bool = False,
    methods: Optional[Sequence[Any]] = None,
    jobs: Optional[int] = None,
) -> tuple[str, str]:
    """Runs the canonical suite like `springbench suite` (GIL released; Ctrl-C raises
    KeyboardInterrupt) and returns (suite.json's text, leaderboard.html's text); see
    `springbench.suite`."""

def animate(
    path: _Path,
    scene: Optional[Scene] = None,
    methods: Optional[Sequence[_Method]] = None,
    iterations: Optional[Mapping[str, Sequence[int]]] = None,
    time_steps: Optional[Sequence[float]] = None,
    fps: float = 25.0,
    duration: float = 5.0,
    speed: float = 1.0,
    width: int = 960,
    height: int = 480,
    columns: Optional[int] = None,
    ghost: bool = True,
    format: Optional[str] = None,
) -> str:
    """Renders runs side by side like `springbench animate` (GIL released) and writes
    them to `path` (.gif or .png: an animated GIF or APNG), returning the path as a
    str. One panel per method × iteration count × time step, each with its label,
    simulated time and Ek, the reference motion a grey ghost in each (`ghost`).
    `scene` (None: the study's rope, k = 1e3 N/m); `methods` (None: the study's seven,
    the reference among them); `iterations` {method: [counts]} (None: the study's middle
    count of each); `time_steps` (s, None: [0.01]); `fps` (<= 100), `duration` (s of
    playback), `speed` (simulated s per s), `width` and `height` (px of the whole grid),
    `columns` (None: a near 3:2 grid); `format` 'gif' or 'png' (None: from the path's
    extension). Same inputs, same bytes. Raises OptionError for an invalid argument or
    a path that cannot be written.
    `methods` may include methods written in Python (classes, as for `run`; one panel
    per time step each); their failures raise MethodError as in `run`."""

def _advise(
    scene: str,
    dt: float,
    stiffness: float,
    accuracy: Optional[float] = None,
    reference_window: Optional[float] = None,
    jobs: Optional[int] = None,
) -> str:
    """The question's sweep run here and its ranked answer, as JSON (see springbench.advise)."""
    ...
