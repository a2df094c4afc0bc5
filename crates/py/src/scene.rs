//! `springbench.Scene`: an immutable, validated scene of dimension 2 or 3.

use std::path::PathBuf;

use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use springbench_core::mesh::{Mesh, MeshMass, ObjMesh};
use springbench_core::scene::RopeMass;
use springbench_core::spec::Damping;
use springbench_core::{AnyScene, Block, Cloth, ClothPins, Error, Limits, Node, Rayleigh, Rope, Scene, Spring, Vector};

use crate::convert::{
    Dense, Int, expect_shape, floats, integers, matrix, node_index, points, points_array, shape_text, vector,
};
use crate::errors::{Failure, check, scene_error};

/// Reads an input file as the command line does ([`springbench_core::input::read_text`]:
/// regular files only, at most `MAX_INPUT_BYTES`); a file that cannot be read or is
/// refused raises OSError naming it.
fn read_input(path: &std::path::Path, what: &str) -> PyResult<String> {
    // A missing or unreadable path raises the OSError subclass Python gives it
    // (FileNotFoundError, PermissionError), as before.
    std::fs::metadata(path)?;
    springbench_core::input::read_text(path, what).map_err(|e| pyo3::exceptions::PyOSError::new_err(e.to_string()))
}

/// Runs `$body` with `$s` bound to the `Scene<D>` inside an `AnyScene`, whatever `D`.
macro_rules! with_scene {
    ($any:expr, $s:ident => $body:expr) => {
        match $any {
            springbench_core::AnyScene::Planar($s) => $body,
            springbench_core::AnyScene::Spatial($s) => $body,
        }
    };
}
pub(crate) use with_scene;

/// A mass-spring scene (nodes, springs, pinned nodes, gravity) in 2 or 3 dimensions,
/// validated by the core. Immutable; picklable; scenes compare equal when all their
/// numbers do.
///
/// Scene(positions, masses, springs, rest_lengths, stiffness, pinned=None, gravity=None)
/// builds one from arrays: positions (n, dim) real, dim 2 or 3 (m); masses (n,) (kg,
/// > 0 on free nodes); springs (m, 2) integer node indices; rest_lengths (m,) (m);
/// stiffness (m,) or a scalar (N/m); pinned a boolean mask (n,) or a sequence of node
/// indices (default none); gravity (dim,) (m/s², default 9.81 along -y). Raises
/// SceneError for a wrong shape or dtype, a non-finite number, a mass <= 0 on a free
/// node, a stiffness or rest length <= 0, or a node index out of range.
#[pyclass(frozen, eq, name = "Scene", module = "springbench")]
#[derive(Debug, Clone, PartialEq)]
pub struct PyScene {
    pub(crate) inner: AnyScene,
}

/// The arrays of a scene, as given to `Scene(...)`, in C order.
struct Parts {
    nodes: usize,
    positions: Vec<f64>,
    masses: Vec<f64>,
    pinned: Vec<bool>,
    springs: Vec<(usize, usize)>,
    rest_lengths: Vec<f64>,
    stiffness: Vec<f64>,
    gravity: Option<Vec<f64>>,
}

fn build<const D: usize>(p: &Parts) -> Result<Scene<D>, Error> {
    let nodes = points::<D>(&p.positions)
        .into_iter()
        .zip(&p.masses)
        .zip(&p.pinned)
        .map(|((position, &mass), &pinned)| Node { position, mass, pinned })
        .collect();
    let springs = p
        .springs
        .iter()
        .zip(&p.rest_lengths)
        .zip(&p.stiffness)
        .map(|((&(i, j), &rest_length), &stiffness)| Spring { i, j, rest_length, stiffness, damping: 0.0 })
        .collect();
    let gravity = match &p.gravity {
        Some(g) => Vector::<D>::from_column_slice(g),
        // The rope's default: 9.81 m/s² along -y.
        None => Vector::<D>::from_fn(|r, _| if r == 1 { -Rope::default().gravity } else { 0.0 }),
    };
    Scene::new(nodes, springs, gravity)
}

fn pinned_mask(obj: Option<&Bound<'_, PyAny>>, nodes: usize) -> PyResult<Vec<bool>> {
    let mut mask = vec![false; nodes];
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(mask);
    };
    let np = obj.py().import("numpy")?;
    let kind: String = np.call_method1("asarray", (obj,))?.getattr("dtype")?.getattr("kind")?.extract()?;
    if kind == "b" {
        let a = integers(&np.call_method1("asarray", (obj,))?.call_method1("astype", ("int64",))?, "pinned")?;
        expect_shape(&a, "pinned", &[Some(nodes)], &format!("({nodes},) for a boolean mask"))?;
        return Ok(a.data.iter().map(|&b| b != 0).collect());
    }
    let a = integers(obj, "pinned").map_err(|_| {
        scene_error("invalid scene: pinned: must be a boolean mask of shape (n,) or a sequence of node indices")
    })?;
    if a.shape.len() > 1 {
        return Err(scene_error(format!(
            "invalid scene: pinned = array of shape {}: must be a boolean mask of shape (n,) or a sequence of node indices",
            shape_text(&a.shape)
        )));
    }
    for &i in &a.data {
        let i = node_index("pinned", i, nodes)?;
        if i >= nodes {
            return Err(scene_error(format!(
                "invalid scene: pinned = {i}: node index out of range (the scene has {nodes} nodes)"
            )));
        }
        mask[i] = true;
    }
    Ok(mask)
}

fn per_spring(obj: &Bound<'_, PyAny>, name: &str, springs: usize, scalar_ok: bool) -> PyResult<Vec<f64>> {
    let a: Dense<f64> = floats(obj, name)?;
    if scalar_ok && a.shape.is_empty() {
        return Ok(vec![a.data[0]; springs]);
    }
    let what = if scalar_ok { format!("({springs},) or be a scalar") } else { format!("({springs},)") };
    expect_shape(&a, name, &[Some(springs)], &what)?;
    Ok(a.data)
}

/// An `Int` argument as a count or index, a SceneError naming `field` otherwise.
fn count(field: &str, value: &Int) -> PyResult<usize> {
    value.to_usize().map_err(|why| scene_error(format!("invalid scene: {field} = {value}: {why}")))
}

fn indices(field: &str, list: &[Int]) -> PyResult<Vec<usize>> {
    list.iter().map(|i| count(field, i)).collect()
}

/// Pins given as a preset name or a sequence of node indices.
#[derive(FromPyObject)]
enum PinsArg {
    Name(String),
    Nodes(Vec<Int>),
}

#[pymethods]
impl PyScene {
    /// `Scene(...)`: documented in the class docstring, which is what `help(Scene)` and
    /// the stub show for the constructor.
    #[new]
    #[pyo3(signature = (positions, masses, springs, rest_lengths, stiffness, pinned=None, gravity=None))]
    fn new(
        positions: &Bound<'_, PyAny>,
        masses: &Bound<'_, PyAny>,
        springs: &Bound<'_, PyAny>,
        rest_lengths: &Bound<'_, PyAny>,
        stiffness: &Bound<'_, PyAny>,
        pinned: Option<&Bound<'_, PyAny>>,
        gravity: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let x = floats(positions, "positions")?;
        if x.shape.len() != 2 || !(x.shape[1] == 2 || x.shape[1] == 3) {
            return Err(scene_error(format!(
                "invalid scene: positions = array of shape {}: must have shape (n, 2) or (n, 3)",
                shape_text(&x.shape)
            )));
        }
        let (nodes, dim) = (x.shape[0], x.shape[1]);
        let m = floats(masses, "masses")?;
        expect_shape(&m, "masses", &[Some(nodes)], &format!("({nodes},)"))?;
        let s = integers(springs, "springs")?;
        let pairs: Vec<(usize, usize)> = if s.data.is_empty() {
            Vec::new()
        } else {
            expect_shape(&s, "springs", &[None, Some(2)], "(m, 2)")?;
            s.data
                .chunks_exact(2)
                .enumerate()
                .map(|(k, ij)| {
                    Ok((
                        node_index(&format!("springs[{k}].i"), ij[0], nodes)?,
                        node_index(&format!("springs[{k}].j"), ij[1], nodes)?,
                    ))
                })
                .collect::<PyResult<_>>()?
        };
        let rest_lengths = per_spring(rest_lengths, "rest_lengths", pairs.len(), false)?;
        let stiffness = per_spring(stiffness, "stiffness", pairs.len(), true)?;
        let pinned = pinned_mask(pinned, nodes)?;
        let gravity = match gravity.filter(|g| !g.is_none()) {
            Some(g) => {
                let g = floats(g, "gravity")?;
                expect_shape(&g, "gravity", &[Some(dim)], &format!("({dim},)"))?;
                Some(g.data)
            }
            None => None,
        };
        let parts = Parts {
            nodes,
            positions: x.data,
            masses: m.data,
            pinned,
            springs: pairs,
            rest_lengths,
            stiffness,
            gravity,
        };
        debug_assert_eq!(parts.positions.len(), parts.nodes * dim);
        let inner =
            if dim == 2 { build::<2>(&parts).map(AnyScene::from) } else { build::<3>(&parts).map(AnyScene::from) };
        Ok(Self { inner: check(inner)? })
    }

    /// The study's rope: `nodes` nodes in a straight horizontal line from the origin to
    /// (`span`, 0) (default `length`, m), springs between neighbours with rest length
    /// `length`/(`nodes` - 1) and stiffness `stiffness` (N/m), `mass` kg per node (or
    /// `total_mass` kg shared equally, if given), `pinned` nodes fixed (default the two
    /// ends), gravity `gravity` m/s² along -y, in `dim` (2 or 3) dimensions; `damping`
    /// N·s/m axial dashpots on every spring, Rayleigh damping `rayleigh_mass` α (1/s) and
    /// `rayleigh_stiffness` β (s) (default none). Raises SceneError.
    #[staticmethod]
    // The defaults of `Int` arguments are expressions, which pyo3 would show as `...`, so
    // the signature `help()` and stubtest read is spelled out.
    #[pyo3(
        signature = (nodes=Int::new(10), length=1.0, mass=0.1, total_mass=None, stiffness=1e3, pinned=None, span=None, gravity=9.81, dim=Int::new(2), damping=0.0, rayleigh_mass=0.0, rayleigh_stiffness=0.0),
        text_signature = "(nodes=10, length=1.0, mass=0.1, total_mass=None, stiffness=1e3, pinned=None, span=None, gravity=9.81, dim=2, damping=0.0, rayleigh_mass=0.0, rayleigh_stiffness=0.0)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn rope(
        nodes: Int,
        length: f64,
        mass: f64,
        total_mass: Option<f64>,
        stiffness: f64,
        pinned: Option<Vec<Int>>,
        span: Option<f64>,
        gravity: f64,
        dim: Int,
        damping: f64,
        rayleigh_mass: f64,
        rayleigh_stiffness: f64,
    ) -> PyResult<Self> {
        let damping = Damping { damping, rayleigh: Rayleigh { mass: rayleigh_mass, stiffness: rayleigh_stiffness } };
        check(damping.validate("rope"))?;
        let count = match nodes.to_usize() {
            Ok(count) => count,
            Err("negative") => {
                return Err(scene_error(format!("invalid scene: rope.nodes = {nodes}: a rope needs at least 2 nodes")));
            }
            Err(why) => return Err(scene_error(format!("invalid scene: rope.nodes = {nodes}: {why}"))),
        };
        let mut rope = Rope::with_nodes(count);
        rope.length = length;
        rope.mass = match total_mass {
            Some(m) => RopeMass::Total(m),
            None => RopeMass::PerNode(mass),
        };
        rope.stiffness = stiffness;
        if let Some(p) = pinned {
            rope.pinned = p
                .iter()
                .map(|i| {
                    i.to_usize().map_err(|_| {
                        scene_error(format!(
                            "invalid scene: rope.pinned = {i}: node index out of range (the rope has {count} nodes)"
                        ))
                    })
                })
                .collect::<PyResult<_>>()?;
        }
        rope.span = span;
        rope.gravity = gravity;
        let inner = match dim.to_usize() {
            Ok(2) => rope.build::<2>().map(AnyScene::from),
            Ok(3) => rope.build::<3>().map(AnyScene::from),
            _ => return Err(scene_error(format!("invalid scene: dimension = {dim}: must be 2 or 3"))),
        };
        Ok(Self { inner: check(inner.and_then(|s| damping.apply_any(s)))? })
    }

    /// The cloth builder: an `nx` x `ny` sheet `width` x `depth` m flat in the x-z plane
    /// at y = 0 (node (i, j), index j*nx + i, at (i*width/(nx-1), 0, j*depth/(ny-1))),
    /// `total_mass` kg shared equally, structural springs of `stiffness` N/m between grid
    /// neighbours, shear springs (ratio `shear` to it, 0 leaves them out) on both
    /// diagonals of every cell, bend springs (ratio `bend`, default none) to second
    /// neighbours, `pins` "corners", "edge" (row j = 0), "boundary" or node indices,
    /// gravity `gravity` m/s² along -y. `membrane_stiffness` Y (N/m), if given, replaces
    /// `stiffness` by the in-plane stiffness that is fixed under refinement (k = Y on
    /// square cells; see the README's Scenes section). Raises SceneError.
    #[staticmethod]
    #[pyo3(
        signature = (nx=Int::new(10), ny=Int::new(10), width=1.0, depth=1.0, total_mass=1.0, stiffness=1e3, shear=1.0, bend=0.0, pins=None, gravity=9.81, membrane_stiffness=None),
        text_signature = "(nx=10, ny=10, width=1.0, depth=1.0, total_mass=1.0, stiffness=1e3, shear=1.0, bend=0.0, pins=None, gravity=9.81, membrane_stiffness=None)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn cloth(
        nx: Int,
        ny: Int,
        width: f64,
        depth: f64,
        total_mass: f64,
        stiffness: f64,
        shear: f64,
        bend: f64,
        pins: Option<PinsArg>,
        gravity: f64,
        membrane_stiffness: Option<f64>,
    ) -> PyResult<Self> {
        let pins = match pins {
            None => ClothPins::Corners,
            // The spec's parser: "corners", "edge", "boundary" or indices "a;b;c".
            Some(PinsArg::Name(name)) => check(springbench_core::spec::cloth_pins(&name))?,
            Some(PinsArg::Nodes(list)) => ClothPins::Nodes(indices("cloth.pins", &list)?),
        };
        let cloth = Cloth {
            nx: count("cloth.nx", &nx)?,
            ny: count("cloth.ny", &ny)?,
            width,
            depth,
            total_mass,
            stiffness,
            membrane_stiffness,
            shear_ratio: shear,
            bend_ratio: bend,
            pins,
            gravity,
            ..Cloth::default()
        };
        Ok(Self { inner: check(cloth.build().map(AnyScene::from))? })
    }

    /// The block builder: an `nx` x `ny` x `nz` lattice filling a cube of edge `size` m
    /// (node (i, j, l), index (l*ny + j)*nx + i, at (i, j, l)*size/(n-1), y up), every
    /// cell's 12 edges, 12 face diagonals and 4 body diagonals as springs of `stiffness`
    /// N/m (each once), `total_mass` kg shared equally, `pins` node indices (default None:
    /// the top face j = ny - 1), gravity `gravity` m/s² along -y. Raises SceneError.
    #[staticmethod]
    #[pyo3(
        signature = (nx=Int::new(5), ny=Int::new(5), nz=Int::new(5), size=0.5, total_mass=1.0, stiffness=1e3, pins=None, gravity=9.81),
        text_signature = "(nx=5, ny=5, nz=5, size=0.5, total_mass=1.0, stiffness=1e3, pins=None, gravity=9.81)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn block(
        nx: Int,
        ny: Int,
        nz: Int,
        size: f64,
        total_mass: f64,
        stiffness: f64,
        pins: Option<Vec<Int>>,
        gravity: f64,
    ) -> PyResult<Self> {
        let block = Block {
            nx: count("block.nx", &nx)?,
            ny: count("block.ny", &ny)?,
            nz: count("block.nz", &nz)?,
            size,
            total_mass,
            stiffness,
            pins: pins.map(|p| indices("block.pins", &p)).transpose()?,
            gravity,
        };
        Ok(Self { inner: check(block.build().map(AnyScene::from))? })
    }

    /// The mesh builder: the triangle, quad or polygon mesh of an OBJ file, faces as
    /// written. Every unique edge is a spring of `stiffness` N/m (rest length its initial
    /// length); `shear` adds the diagonals of every non-triangle face, `bend` a spring
    /// between the two vertices opposite each edge shared by two triangles. Mass: `mass`
    /// kg in total shared equally (default 1) or `vertex_mass` kg per vertex. `pins`:
    /// None (no pins), "top" (the vertices within `pin_tolerance` m of the highest y),
    /// "box:x0;y0;z0;x1;y1;z1" (inside that box) or node indices (node n is the n-th
    /// vertex in the order the faces first use them). Gravity `gravity` m/s² along -y.
    /// Raises OSError if the file cannot be read, SceneError naming the file and the
    /// line, face or vertex for a bad mesh.
    #[staticmethod]
    #[pyo3(signature = (path, stiffness=1e3, shear=false, bend=false, mass=None, vertex_mass=None, pins=None, pin_tolerance=1e-6, gravity=9.81))]
    #[allow(clippy::too_many_arguments)]
    fn from_obj(
        path: PathBuf,
        stiffness: f64,
        shear: bool,
        bend: bool,
        mass: Option<f64>,
        vertex_mass: Option<f64>,
        pins: Option<PinsArg>,
        pin_tolerance: f64,
        gravity: f64,
    ) -> PyResult<Self> {
        let mass = match (mass, vertex_mass) {
            (Some(_), Some(_)) => {
                return Err(scene_error(
                    "invalid scene: mesh.vertex_mass: give either mass (the total, kg) or vertex_mass (kg per vertex), not both",
                ));
            }
            (_, Some(m)) => MeshMass::PerVertex(m),
            (m, None) => MeshMass::Total(m.unwrap_or(1.0)),
        };
        let pins = match pins {
            None => springbench_core::MeshPins::None,
            Some(PinsArg::Name(text)) => check(springbench_core::spec::mesh_pins(&text))?,
            Some(PinsArg::Nodes(list)) => springbench_core::MeshPins::Nodes(indices("mesh.pins", &list)?),
        };
        let text = read_input(&path, "OBJ mesh")?;
        let mesh = Mesh { stiffness, shear, bend, mass, pins, pin_tolerance, gravity };
        let scene = ObjMesh::parse(&text, &path.display().to_string()).and_then(|obj| mesh.build(&obj));
        Ok(Self { inner: check(scene.map(AnyScene::from))? })
    }

    /// The scene a builder spec names, as the command line's --scene takes it: "rope",
    /// "rope:nodes=20", "cloth:nx=20,ny=20,pins=edge", "block:n=8",
    /// "mesh:model.obj,pins=top". `stiffness` (N/m), if given, replaces the builder's
    /// structural stiffness. Raises SceneError naming the builder, the parameter and the
    /// value (unknown ones list the valid ones).
    #[staticmethod]
    #[pyo3(signature = (spec, stiffness=None))]
    fn from_spec(spec: &str, stiffness: Option<f64>) -> PyResult<Self> {
        Ok(Self { inner: check(springbench_core::spec::build_spec(spec, stiffness, &Limits::default()))? })
    }

    /// Reads a TOML scene file (the format `springbench scene` writes). Raises
    /// SceneError naming the file, the field and the value, or OSError if the file
    /// cannot be read.
    #[staticmethod]
    fn from_file(path: PathBuf) -> PyResult<Self> {
        let text = read_input(&path, "scene file")?;
        let inner =
            AnyScene::from_toml_str(&text).map_err(|e| Failure::CoreIn(format!("scene file {}", path.display()), e))?;
        Ok(Self { inner })
    }

    /// Parses a TOML scene (the format `springbench scene` writes). Raises SceneError.
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        Ok(Self { inner: check(AnyScene::from_toml_str(text))? })
    }

    /// The scene as TOML; `Scene.from_toml` reads it back exactly.
    fn to_toml(&self) -> String {
        self.inner.to_toml_string()
    }

    /// Writes the scene as a TOML file; `Scene.from_file` reads it back exactly.
    fn to_file(&self, path: PathBuf) -> PyResult<()> {
        std::fs::write(&path, self.inner.to_toml_string())?;
        Ok(())
    }

    /// The same scene with every spring's stiffness set to `stiffness` (N/m). Raises
    /// SceneError unless it is finite and > 0.
    fn with_stiffness(&self, stiffness: f64) -> PyResult<Self> {
        let inner = match &self.inner {
            AnyScene::Planar(s) => s.with_stiffness(stiffness).map(AnyScene::from),
            AnyScene::Spatial(s) => s.with_stiffness(stiffness).map(AnyScene::from),
        };
        Ok(Self { inner: check(inner)? })
    }

    /// The same scene with physical damping (docs/damping.md): every spring's axial dashpot
    /// set to `damping` N·s/m (if non-zero) and Rayleigh damping `rayleigh_mass` α (1/s),
    /// `rayleigh_stiffness` β (s) (if either is non-zero). Raises SceneError unless each is
    /// finite and >= 0.
    #[pyo3(signature = (damping=0.0, rayleigh_mass=0.0, rayleigh_stiffness=0.0))]
    fn with_damping(&self, damping: f64, rayleigh_mass: f64, rayleigh_stiffness: f64) -> PyResult<Self> {
        let damping = Damping { damping, rayleigh: Rayleigh { mass: rayleigh_mass, stiffness: rayleigh_stiffness } };
        Ok(Self { inner: check(damping.apply_any(self.inner.clone()))? })
    }

    /// Each spring's axial dashpot coefficient (N·s/m), shape (springs,).
    #[getter]
    fn damping<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let c: Vec<f64> = match &self.inner {
            AnyScene::Planar(s) => s.springs().iter().map(|s| s.damping).collect(),
            AnyScene::Spatial(s) => s.springs().iter().map(|s| s.damping).collect(),
        };
        PyArray1::from_vec(py, c)
    }

    /// Rayleigh damping (α 1/s, β s): C = α·M + β·K(x).
    #[getter]
    fn rayleigh(&self) -> (f64, f64) {
        let r = match &self.inner {
            AnyScene::Planar(s) => s.rayleigh(),
            AnyScene::Spatial(s) => s.rayleigh(),
        };
        (r.mass, r.stiffness)
    }

    /// Dimension, 2 or 3.
    #[getter]
    fn dim(&self) -> usize {
        self.inner.dimension()
    }

    /// Number of nodes.
    #[getter]
    fn num_nodes(&self) -> usize {
        with_scene!(&self.inner, s => s.len())
    }

    /// Number of springs.
    #[getter]
    fn num_springs(&self) -> usize {
        with_scene!(&self.inner, s => s.springs().len())
    }

    /// Initial node positions, (nodes, dim) float64 (m).
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        with_scene!(&self.inner, s => points_array(py, &s.initial_positions()))
    }

    /// Node masses, (nodes,) float64 (kg).
    #[getter]
    fn masses<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, with_scene!(&self.inner, s => s.nodes().iter().map(|n| n.mass).collect()))
    }

    /// Which nodes are pinned, (nodes,) bool.
    #[getter]
    fn pinned<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        vector(py, with_scene!(&self.inner, s => s.nodes().iter().map(|n| n.pinned).collect()))
    }

    /// Spring end nodes, (springs, 2) int64 node indices.
    #[getter]
    fn springs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let flat: Vec<i64> =
            with_scene!(&self.inner, s => s.springs().iter().flat_map(|s| [s.i as i64, s.j as i64]).collect());
        matrix(py, flat.len() / 2, 2, flat)
    }

    /// Spring rest lengths, (springs,) float64 (m).
    #[getter]
    fn rest_lengths<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, with_scene!(&self.inner, s => s.springs().iter().map(|s| s.rest_length).collect()))
    }

    /// Spring stiffnesses, (springs,) float64 (N/m).
    #[getter]
    fn stiffness<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, with_scene!(&self.inner, s => s.springs().iter().map(|s| s.stiffness).collect()))
    }

    /// Gravitational acceleration, (dim,) float64 (m/s²).
    #[getter]
    fn gravity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, with_scene!(&self.inner, s => s.gravity().iter().copied().collect()))
    }

    fn __repr__(&self) -> String {
        format!("Scene(dim={}, num_nodes={}, num_springs={})", self.dim(), self.num_nodes(), self.num_springs())
    }

    /// Pickling goes through the lossless TOML form.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let text = slf.get().inner.to_toml_string();
        Ok((slf.get_type().getattr("from_toml")?, PyTuple::new(py, [text])?))
    }
}
