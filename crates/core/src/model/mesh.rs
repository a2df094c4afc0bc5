//! The `mesh` builder: a triangle, quad or polygon mesh read from Wavefront OBJ (by the
//! `tobj` crate, faces as written: no triangulation) made into a mass-spring scene. Every
//! unique edge of the faces becomes a spring whose rest length is its initial length;
//! optional shear springs are the diagonals of the non-triangle faces and optional bend
//! springs join the two vertices opposite an edge shared by two triangles.
//!
//! Node numbering: `tobj` gives each object or group (`o`, `g`) its own vertex list, in
//! the order the faces first use the vertices, and leaves out vertices no face uses.
//! Node `n` is the `n`-th vertex in that order, objects in file order; a vertex that
//! several objects share (bit-identical coordinates in two objects) is one node. For a
//! single-object file whose faces use the vertices in the order they are listed, node
//! `n` is the OBJ's vertex `n + 1`. `springbench scene mesh:… --out f.toml` shows the
//! numbering; the `top` and `box:` pin selectors do not depend on it.

use std::collections::{BTreeMap, BTreeSet, HashMap};

use crate::error::{Error, SceneError};
use crate::model::limits::Limits;
use crate::model::scene::{Node, Scene, Spring, Vector};

/// The geometry of an OBJ file: vertex positions (m) and faces (node indices, ≥ 3 each),
/// with the name of its source for error messages.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjMesh {
    /// Where the mesh came from (a file path or a label), named by every error.
    pub source: String,
    /// Vertex positions (m), node order as in the [module docs](self).
    pub positions: Vec<Vector<3>>,
    /// Faces in file order, each a cycle of ≥ 3 node indices.
    pub faces: Vec<Vec<usize>>,
}

fn obj_error(source: &str, element: impl Into<String>, value: impl ToString, reason: impl Into<String>) -> Error {
    SceneError::new(format!("mesh {source}: {}", element.into()), value, reason).into()
}

/// Loads `text` with tobj, faces as written, materials ignored.
fn load(text: &str) -> Result<Vec<tobj::Model>, tobj::LoadError> {
    // The rest (tobj's optional merging and reordering) stays off if another crate
    // turns those features on.
    #[allow(clippy::needless_update)]
    let options = tobj::LoadOptions {
        single_index: false,
        triangulate: false,
        ignore_points: true,
        ignore_lines: true,
        ..Default::default()
    };
    let (models, _materials) =
        tobj::load_obj_buf(&mut text.as_bytes(), &options, |_| Err(tobj::LoadError::OpenFileFailed))?;
    Ok(models)
}

impl ObjMesh {
    /// Reads and parses the OBJ file at `path` (the only file access of the builder).
    pub fn read(path: &std::path::Path) -> Result<Self, Error> {
        let text = crate::model::input::read_text(path, "mesh.path: OBJ file")?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses OBJ text; `source` names it in errors (e.g. the file path). Refuses text
    /// that tobj cannot load (naming the first line it fails on), a mesh without faces
    /// and non-finite coordinates.
    pub fn parse(text: &str, source: &str) -> Result<Self, Error> {
        // tobj drops a face of one or two vertices without a word, which left its vertices
        // unconnected: refused here, naming the line (a line of the mesh is an `l`).
        for (n, line) in text.lines().enumerate() {
            let mut words = line.split_whitespace();
            if words.next() == Some("f") && !line.trim_end().ends_with('\\') {
                let count = words.count();
                if count < 3 {
                    let reason =
                        format!("a face needs 3 or more vertices, this one has {count} (a line is an `l` element)");
                    return Err(obj_error(source, format!("line {}", n + 1), format!("`{}`", line.trim()), reason));
                }
            }
        }
        let models = match load(text) {
            Ok(models) => models,
            Err(e) => {
                // tobj does not say where it failed: find the shortest prefix of whole
                // lines that it refuses (by bisection, with tobj itself), i.e. the line
                // whose inclusion breaks the file.
                let lines: Vec<&str> = text.lines().collect();
                let (mut ok, mut bad) = (0usize, lines.len());
                while bad - ok > 1 {
                    let mid = (ok + bad) / 2;
                    if load(&lines[..mid].join("\n")).is_ok() { ok = mid } else { bad = mid }
                }
                let line = lines.get(bad.saturating_sub(1)).copied().unwrap_or("").trim();
                return Err(obj_error(source, format!("line {bad}"), format!("`{line}`"), e.to_string()));
            }
        };
        let mut positions: Vec<Vector<3>> = Vec::new();
        let mut faces = Vec::new();
        let mut shared: HashMap<[u64; 3], usize> = HashMap::new();
        for (m, model) in models.iter().enumerate() {
            let mesh = &model.mesh;
            let local: Vec<usize> = mesh
                .positions
                .chunks_exact(3)
                .map(|p| {
                    let key = [p[0].to_bits(), p[1].to_bits(), p[2].to_bits()];
                    let node = positions.len();
                    let reuse = if m > 0 { shared.get(&key).copied() } else { None };
                    reuse.unwrap_or_else(|| {
                        positions.push(Vector::<3>::new(p[0], p[1], p[2]));
                        node
                    })
                })
                .collect();
            // Only vertices of earlier objects are shared, never two of the same object.
            for (l, &node) in local.iter().enumerate() {
                let p = &mesh.positions[3 * l..3 * l + 3];
                shared.entry([p[0].to_bits(), p[1].to_bits(), p[2].to_bits()]).or_insert(node);
            }
            let arities: Vec<usize> = if mesh.face_arities.is_empty() {
                vec![3; mesh.indices.len() / 3]
            } else {
                mesh.face_arities.iter().map(|&a| a as usize).collect()
            };
            let mut start = 0;
            for a in arities {
                let face: Vec<usize> = mesh.indices[start..start + a].iter().map(|&i| local[i as usize]).collect();
                start += a;
                if a < 3 {
                    continue; // refused above; tobj does not produce them
                }
                faces.push(face);
            }
        }
        if faces.is_empty() {
            return Err(obj_error(
                source,
                "faces",
                "none",
                "a mesh needs at least one face (an `f` line with 3 or more vertices)",
            ));
        }
        for (n, p) in positions.iter().enumerate() {
            if let Some(c) = p.iter().find(|c| !c.is_finite()) {
                return Err(obj_error(source, format!("vertex {n}"), c, "coordinates must be finite"));
            }
        }
        Ok(Self { source: source.to_string(), positions, faces })
    }
}

/// How the mass of a mesh is given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MeshMass {
    /// The total mass (kg), shared equally by the vertices.
    Total(f64),
    /// The mass of every vertex (kg).
    PerVertex(f64),
}

/// Which vertices of a mesh are pinned.
#[derive(Debug, Clone, PartialEq)]
pub enum MeshPins {
    /// None (the default): the mesh falls freely.
    None,
    /// These node indices (numbering in the [module docs](self)).
    Nodes(Vec<usize>),
    /// The vertices within `pin_tolerance` of the highest y.
    Top,
    /// The vertices inside the closed axis-aligned box from `min` to `max` (m), widened
    /// by `pin_tolerance` on every side.
    Box {
        /// The lowest corner (m).
        min: [f64; 3],
        /// The highest corner (m).
        max: [f64; 3],
    },
}

impl std::fmt::Display for MeshPins {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MeshPins::None => write!(f, "none"),
            MeshPins::Nodes(list) => {
                write!(f, "{}", list.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(";"))
            }
            MeshPins::Top => write!(f, "top"),
            MeshPins::Box { min, max } => {
                let c: Vec<String> = min.iter().chain(max).map(|v| v.to_string()).collect();
                write!(f, "box:{}", c.join(";"))
            }
        }
    }
}

/// The springs, masses and pins made of an [`ObjMesh`]; every field's doc gives its
/// default and unit. Gravity points along −y; the scene is 3-D.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    /// Stiffness of every spring (N/m, default 1e3).
    pub stiffness: f64,
    /// Shear springs: every diagonal of every non-triangle face (a quad's two, a
    /// pentagon's five, n(n − 3)/2 of an n-gon), default false.
    pub shear: bool,
    /// Bend springs (default false): for every edge shared by exactly two triangles, a
    /// spring between the two vertices opposite it. Edges of quads and polygons, boundary
    /// edges and edges of three or more faces get none (a polygon has no single opposite
    /// vertex; use `shear` to stiffen polygons).
    pub bend: bool,
    /// The mass (default a total of 1 kg, shared equally).
    pub mass: MeshMass,
    /// Pinned vertices (default none).
    pub pins: MeshPins,
    /// Tolerance of the `top` and `box:` selectors (m, default 1e-6).
    pub pin_tolerance: f64,
    /// Magnitude of gravity along −y (m/s², default 9.81, ≥ 0).
    pub gravity: f64,
}

impl Default for Mesh {
    fn default() -> Self {
        Self {
            stiffness: 1e3,
            shear: false,
            bend: false,
            mass: MeshMass::Total(1.0),
            pins: MeshPins::None,
            pin_tolerance: 1e-6,
            gravity: 9.81,
        }
    }
}

fn check(field: &str, v: f64, zero_ok: bool) -> Result<f64, Error> {
    if v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0)) {
        Ok(v)
    } else {
        Err(SceneError::new(field, v, if zero_ok { "must be finite and >= 0" } else { "must be finite and > 0" })
            .into())
    }
}

impl Mesh {
    /// Builds the scene of `obj` within the default resource limits.
    pub fn build(&self, obj: &ObjMesh) -> Result<Scene<3>, Error> {
        self.build_within(obj, &Limits::default())
    }

    /// Builds the scene of `obj`, refusing before allocating one that would not fit
    /// `limits`. Errors name the source and the face, edge or vertex: a face that repeats
    /// a vertex, a zero-length edge (duplicate vertices), a zero-length shear or bend
    /// spring, a pin out of range, a selector that selects nothing, a pin set without a
    /// free vertex.
    pub fn build_within(&self, obj: &ObjMesh, limits: &Limits) -> Result<Scene<3>, Error> {
        let source = &obj.source;
        let n = obj.positions.len();
        let sides: usize = obj.faces.iter().map(Vec::len).sum();
        limits.check_memory(&format!("mesh {source} of {n} vertices"), Limits::integrator_bytes(n, 2 * sides, 3))?;
        let k = check("mesh.stiffness", self.stiffness, false)?;
        let tolerance = check("mesh.pin_tolerance", self.pin_tolerance, true)?;
        check("mesh.gravity", self.gravity, true)?;
        let mass = match self.mass {
            MeshMass::Total(m) => check("mesh.mass", m, false)? / n as f64,
            MeshMass::PerVertex(m) => check("mesh.vertex_mass", m, false)?,
        };
        let p = &obj.positions;
        let mut seen = BTreeSet::new();
        let mut springs: Vec<(usize, usize)> = Vec::new();
        let mut add = |a: usize, b: usize, what: &str, f: usize| -> Result<(), Error> {
            if a == b {
                return Err(obj_error(
                    source,
                    format!("face {f}"),
                    format!("{:?}", obj.faces[f]),
                    format!("repeats vertex {a}"),
                ));
            }
            if p[a] == p[b] {
                let at = format!("({}, {}, {})", p[a][0], p[a][1], p[a][2]);
                let reason =
                    format!("zero-length {what} between vertices {a} and {b}, both at {at} (duplicate vertices?)");
                return Err(obj_error(source, format!("face {f}"), format!("{:?}", obj.faces[f]), reason));
            }
            if seen.insert((a.min(b), a.max(b))) {
                springs.push((a, b));
            }
            Ok(())
        };
        // Edge → the vertices opposite it in the faces that have it (None: not a triangle).
        let mut opposite: BTreeMap<(usize, usize), Vec<Option<usize>>> = BTreeMap::new();
        for (f, face) in obj.faces.iter().enumerate() {
            let m = face.len();
            for e in 0..m {
                let (a, b) = (face[e], face[(e + 1) % m]);
                add(a, b, "edge", f)?;
                let other = if m == 3 { Some(face[(e + 2) % 3]) } else { None };
                opposite.entry((a.min(b), a.max(b))).or_default().push(other);
            }
        }
        if self.shear {
            for (f, face) in obj.faces.iter().enumerate().filter(|(_, face)| face.len() > 3) {
                let m = face.len();
                for x in 0..m {
                    for y in x + 2..m {
                        if !(x == 0 && y == m - 1) {
                            add(face[x], face[y], "shear diagonal", f)?;
                        }
                    }
                }
            }
        }
        if self.bend {
            let mut bends = Vec::new();
            for (edge, others) in &opposite {
                if let [Some(a), Some(b)] = others.as_slice() {
                    bends.push((*edge, *a, *b));
                }
            }
            for ((i, j), a, b) in bends {
                if a == b {
                    continue;
                }
                if p[a] == p[b] {
                    let reason = format!("zero-length bend spring between vertices {a} and {b} (folded mesh?)");
                    return Err(obj_error(source, format!("edge ({i}, {j})"), format!("({a}, {b})"), reason));
                }
                if seen.insert((a.min(b), a.max(b))) {
                    springs.push((a, b));
                }
            }
        }
        let pinned: BTreeSet<usize> = match &self.pins {
            MeshPins::None => BTreeSet::new(),
            MeshPins::Nodes(list) => {
                if let Some(&bad) = list.iter().find(|&&i| i >= n) {
                    let reason = format!("vertex index out of range ({source} has {n} vertices)");
                    return Err(SceneError::new("mesh.pins", bad, reason).into());
                }
                list.iter().copied().collect()
            }
            MeshPins::Top => {
                let top = p.iter().map(|v| v[1]).fold(f64::NEG_INFINITY, f64::max);
                (0..n).filter(|&i| p[i][1] >= top - tolerance).collect()
            }
            MeshPins::Box { min, max } => {
                let inside = |v: &Vector<3>| (0..3).all(|a| v[a] >= min[a] - tolerance && v[a] <= max[a] + tolerance);
                let set: BTreeSet<usize> = (0..n).filter(|&i| inside(&p[i])).collect();
                if set.is_empty() {
                    let lo: Vec<f64> = (0..3).map(|a| p.iter().map(|v| v[a]).fold(f64::INFINITY, f64::min)).collect();
                    let hi: Vec<f64> =
                        (0..3).map(|a| p.iter().map(|v| v[a]).fold(f64::NEG_INFINITY, f64::max)).collect();
                    let reason = format!("selects no vertex of {source} (its vertices span {lo:?} to {hi:?} m)");
                    return Err(SceneError::new("mesh.pins", &self.pins, reason).into());
                }
                set
            }
        };
        if pinned.len() == n {
            let reason = format!("pins all {n} vertices of {source}; at least one must be free");
            return Err(SceneError::new("mesh.pins", &self.pins, reason).into());
        }
        let nodes = p.iter().enumerate().map(|(i, &position)| Node { position, mass, pinned: pinned.contains(&i) });
        let springs = springs
            .into_iter()
            .map(|(i, j)| Spring { i, j, rest_length: (p[i] - p[j]).norm(), stiffness: k, damping: 0.0 })
            .collect();
        Scene::new(nodes.collect(), springs, Vector::<3>::new(0.0, -self.gravity, 0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_face_of_fewer_than_three_vertices_is_refused_naming_its_line() {
        // tobj drops `f 1 2` silently; it used to leave vertex 3's triangle alone.
        let e = ObjMesh::parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2\n", "m.obj").unwrap_err().to_string();
        assert!(e.contains("m.obj") && e.contains("line 5") && e.contains("has 2"), "{e}");
        let e = ObjMesh::parse("v 0 0 0\nf 1\n", "m.obj").unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("has 1"), "{e}");
        // A triangle and a quad stay.
        let ok = ObjMesh::parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 1 2 4 3\n", "m.obj").unwrap();
        assert_eq!(ok.faces.len(), 2);
    }
}
