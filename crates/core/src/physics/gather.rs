//! Per-node tables of a scene's springs and the parallel gather of spring terms over
//! them: [`NodeSprings`] (each node's springs, ascending), [`SpringNeighbours`] (the same,
//! packed for a per-vertex solve) and [`SpringGather`] (per-node sums of the springs'
//! gradients with the serial scatter's bits on any thread count). Split from
//! [`super::energy`], whose spring terms they sum.

use rayon::prelude::*;

use crate::model::scene::{Scene, Vector};
use crate::parallel::{MIN_TASK_LEN, deterministic_sum, parallel_max};
use crate::physics::energy::{SpringSums, elastic_gradient_measuring, spring_terms};

/// Per-node sums of the springs' gradients for large scenes, in parallel and without a
/// data race: first every spring's gradient (scaled) into its own slot, then every node
/// gathers the slots of its springs in ascending spring order, adding at its `i` end and
/// subtracting at its `j` end — exactly the additions, in the same order, of the serial
/// scatter `out[i] += g; out[j] -= g` over the springs, so the result has the serial
/// loop's bits on any number of threads. Buffers are allocated once per scene.
pub(crate) struct SpringGather<const D: usize> {
    springs: NodeSprings,
    per_spring: Vec<Vector<D>>,
    /// Each spring's energy and stretch of the last [`SpringGather::accumulate_measuring`]
    /// on more than one thread (empty until it is first needed).
    measured: Vec<(f64, f64)>,
}

/// The springs of each node, ascending, each with whether the node is the spring's `i`
/// end (CSR: node n's are `entries[start[n]..start[n + 1]]`): what a per-node gather of
/// spring terms reads to add them in the serial scatter's order.
pub(crate) struct NodeSprings {
    start: Vec<usize>,
    entries: Vec<(usize, bool)>,
}

impl NodeSprings {
    /// The table of `scene`.
    pub(crate) fn new<const D: usize>(scene: &Scene<D>) -> Self {
        let n = scene.len();
        let mut start = vec![0usize; n + 1];
        for s in scene.springs() {
            start[s.i + 1] += 1;
            start[s.j + 1] += 1;
        }
        for k in 0..n {
            start[k + 1] += start[k];
        }
        let mut fill = start.clone();
        let mut entries = vec![(0, false); 2 * scene.springs().len()];
        for (k, s) in scene.springs().iter().enumerate() {
            entries[fill[s.i]] = (k, true);
            fill[s.i] += 1;
            entries[fill[s.j]] = (k, false);
            fill[s.j] += 1;
        }
        Self { start, entries }
    }

    /// The springs of node `n`: (spring index, whether `n` is its `i` end), ascending.
    #[inline]
    pub(crate) fn of(&self, n: usize) -> &[(usize, bool)] {
        &self.entries[self.start[n]..self.start[n + 1]]
    }
}

/// Each node's springs packed for a per-node solve's inner loop, in [`NodeSprings`]'
/// order (node n's are `start[n]..start[n + 1]`): the other end, the stiffness and rest
/// length side by side, and the spring's index for what is read rarely (its damping).
/// VBD's vertex update reads these instead of the spring list and each `Spring`.
pub(crate) struct SpringNeighbours {
    /// Offsets of each node's entries (n + 1 of them).
    pub(crate) start: Vec<usize>,
    /// The spring's other end.
    pub(crate) other: Vec<usize>,
    /// Its stiffness k (N/m).
    pub(crate) stiffness: Vec<f64>,
    /// Its rest length l₀ (m).
    pub(crate) rest_length: Vec<f64>,
    /// Its index in the scene's springs.
    pub(crate) spring: Vec<usize>,
}

impl SpringNeighbours {
    /// The packed table of `scene`.
    pub(crate) fn new<const D: usize>(scene: &Scene<D>) -> Self {
        let table = NodeSprings::new(scene);
        let springs = scene.springs();
        let entries = &table.entries;
        let other = |&(k, is_i): &(usize, bool)| if is_i { springs[k].j } else { springs[k].i };
        Self {
            other: entries.iter().map(other).collect(),
            stiffness: entries.iter().map(|&(k, _)| springs[k].stiffness).collect(),
            rest_length: entries.iter().map(|&(k, _)| springs[k].rest_length).collect(),
            spring: entries.iter().map(|&(k, _)| k).collect(),
            start: table.start,
        }
    }
}

impl<const D: usize> SpringGather<D> {
    /// The node-to-spring table of `scene`.
    pub(crate) fn new(scene: &Scene<D>) -> Self {
        Self {
            springs: NodeSprings::new(scene),
            per_spring: vec![Vector::<D>::zeros(); scene.springs().len()],
            measured: Vec::new(),
        }
    }

    /// Each node's springs, ascending.
    pub(crate) fn springs(&self) -> &NodeSprings {
        &self.springs
    }

    /// Sizes the buffer of [`SpringGather::accumulate_measuring`] (once: its steps then
    /// do not allocate).
    pub(crate) fn reserve_measured(&mut self) {
        if self.measured.len() != self.per_spring.len() {
            self.measured = vec![(0.0, 0.0); self.per_spring.len()];
        }
    }

    /// [`SpringGather::accumulate`] without scale from zero, also returning the
    /// [`SpringSums`] of `x`: each spring's energy and stretch kept beside its gradient,
    /// then summed with the chunks of [`super::energy::elastic_energy`] (same bits) and
    /// maximised; on one thread, the serial scatter with the same sums
    /// ([`elastic_gradient_measuring`]).
    pub(crate) fn accumulate_measuring(
        &mut self,
        scene: &Scene<D>,
        x: &[Vector<D>],
        out: &mut [Vector<D>],
    ) -> SpringSums {
        let springs = scene.springs();
        if rayon::current_num_threads() == 1 {
            // One pass over the springs instead of two and a per-spring buffer.
            return elastic_gradient_measuring(scene, x, out);
        }
        self.reserve_measured();
        let (per_spring, measured) = (&mut self.per_spring, &mut self.measured);
        crate::cpu::parallel(|t| {
            per_spring
                .par_iter_mut()
                .zip(measured.par_iter_mut())
                .zip(springs.par_iter())
                .with_min_len(MIN_TASK_LEN)
                .for_each_init(
                    || t.clock(),
                    |_, ((g, m), s)| {
                        let terms = spring_terms(s, &x[s.i], &x[s.j]);
                        *g = terms.gradient;
                        *m = (terms.energy, (terms.length - s.rest_length).abs());
                    },
                )
        });
        self.gather(|_| Vector::<D>::zeros(), out);
        let measured = &self.measured;
        SpringSums {
            elastic_j: deterministic_sum(springs.len(), |r| measured[r].iter().map(|m| m.0).sum()),
            max_stretch_m: parallel_max(springs.len(), |k| measured[k].1),
        }
    }

    /// `out[n] = init(n) ± Σₛ∋ₙ ∂Eₛ/∂xᵢ · scale` (+ at the spring's i end, − at its j end),
    /// in parallel, with the bits of the serial scatter starting from `init`.
    pub(crate) fn accumulate(
        &mut self,
        scene: &Scene<D>,
        x: &[Vector<D>],
        scale: Option<f64>,
        init: impl Fn(usize) -> Vector<D> + Sync,
        out: &mut [Vector<D>],
    ) {
        let springs = scene.springs();
        let per_spring = &mut self.per_spring;
        crate::cpu::parallel(|t| {
            per_spring.par_iter_mut().zip(springs.par_iter()).with_min_len(MIN_TASK_LEN).for_each_init(
                || t.clock(),
                |_, (g, s)| {
                    let gradient = spring_terms(s, &x[s.i], &x[s.j]).gradient;
                    *g = match scale {
                        Some(c) => gradient * c,
                        None => gradient,
                    };
                },
            )
        });
        self.gather(init, out);
    }

    /// `out[n] = init(n) ± Σₛ∋ₙ per_spring[s]`, each node's springs in ascending order.
    fn gather(&self, init: impl Fn(usize) -> Vector<D> + Sync, out: &mut [Vector<D>]) {
        let (springs, per_spring) = (&self.springs, &self.per_spring);
        crate::cpu::parallel(|t| {
            out.par_iter_mut().enumerate().with_min_len(MIN_TASK_LEN).for_each_init(
                || t.clock(),
                |_, (n, o)| {
                    let mut sum = init(n);
                    for &(k, is_i) in springs.of(n) {
                        if is_i {
                            sum += per_spring[k];
                        } else {
                            sum -= per_spring[k];
                        }
                    }
                    *o = sum;
                },
            )
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::energy::{elastic_energy, elastic_gradient, max_stretch};

    /// The measuring gather on one thread (the serial scatter) and on two (per-spring
    /// pass and gather) give the same bits: the gradient, and the energy and stretch of
    /// [`elastic_energy`] and [`max_stretch`] measured alone.
    #[test]
    fn the_measuring_gather_has_the_same_bits_on_one_and_two_threads() {
        let scene: Scene<2> = crate::Rope::with_nodes(crate::parallel::PARALLEL_MIN_ITEMS + 7).build().unwrap();
        let x: Vec<Vector<2>> = scene
            .nodes()
            .iter()
            .enumerate()
            .map(|(n, p)| p.position + Vector::<2>::new(1e-3 * (n as f64).sin(), -2e-3 * (n as f64 * 0.7).cos()))
            .collect();
        let bits = |v: &[Vector<2>]| v.iter().flat_map(|p| p.iter().map(|u| u.to_bits())).collect::<Vec<_>>();
        let mut serial = vec![Vector::<2>::zeros(); scene.len()];
        elastic_gradient(&scene, &x, &mut serial);
        let (energy, stretch) = (elastic_energy(&scene, &x), max_stretch(&scene, &x));
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut gather = SpringGather::new(&scene);
            let mut out = vec![Vector::<2>::zeros(); scene.len()];
            let sums = pool.install(|| gather.accumulate_measuring(&scene, &x, &mut out));
            assert_eq!(bits(&out), bits(&serial), "{threads} threads: the gradient");
            assert_eq!(sums.elastic_j.to_bits(), energy.to_bits(), "{threads} threads: the energy");
            assert_eq!(sums.max_stretch_m.to_bits(), stretch.to_bits(), "{threads} threads: the stretch");
        }
    }
}
