//! `springbench.Scene`: an immutable, validated scene of dimension 2 or 3.

use std::path::PathBuf;

use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use springbench_core::scene::RopeMass;
use springbench_core::{AnyScene, Error, Node, Rope, Scene, Spring, Vector};

use crate::convert::{
    Dense, Int, expect_shape, floats, integers, matrix, node_index, points, points_array, shape_text, vector,
};
use crate::errors::{Failure, check, scene_error};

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
        .map(|((&(i, j), &rest_length), &stiffness)| Spring { i, j, rest_length, stiffness })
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
    /// ends), gravity `gravity` m/s² along -y, in `dim` (2 or 3) dimensions. Raises
    /// SceneError.
    #[staticmethod]
    // The defaults of `Int` arguments are expressions, which pyo3 would show as `...`, so
    // the signature `help()` and stubtest read is spelled out.
    #[pyo3(
        signature = (nodes=Int::new(10), length=1.0, mass=0.1, total_mass=None, stiffness=1e3, pinned=None, span=None, gravity=9.81, dim=Int::new(2)),
        text_signature = "(nodes=10, length=1.0, mass=0.1, total_mass=None, stiffness=1e3, pinned=None, span=None, gravity=9.81, dim=2)"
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
    ) -> PyResult<Self> {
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
        Ok(Self { inner: check(inner)? })
    }

    /// Reads a TOML scene file (the format `springbench scene` writes). Raises
    /// SceneError naming the file, the field and the value, or OSError if the file
    /// cannot be read.
    #[staticmethod]
    fn from_file(path: PathBuf) -> PyResult<Self> {
        let text = std::fs::read_to_string(&path)?;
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
