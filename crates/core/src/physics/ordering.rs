//! The elimination order of a large rope's systems: from both ends toward the middle.
//!
//! AMD orders a path's unknowns from one end to the other, so its Cholesky factor, and
//! every solve with it, is one dependency chain through all the rows: a second thread has
//! nothing to take. Eliminated from both ends instead — the first half from one end, the
//! second half from the other, the middle node last — the factor has no more fill (a
//! path eliminated from a leaf has none) and two independent chains that meet only at
//! the middle node, which `physics/split.rs` finds in the factor and the factorisation
//! and solves run on two threads. Only scenes large enough to run in parallel
//! ([`crate::parallel::is_large`] free nodes) take it, so the study's rope keeps AMD's
//! order and its bits; the order does not depend on the thread count, so neither do the
//! results.

use crate::model::scene::Scene;

/// The two-ended elimination order of `scene`'s systems with `block × block` blocks
/// ([`crate::blocks::BlockSlots::build`]: unknown `f·block + a` is coordinate a of free
/// node f), as the forward permutation (`order[new] = old`), if the free nodes and the
/// springs between them form one path (a rope: every free node joined to at most two
/// others, all connected, no cycle) of at least [`crate::parallel::PARALLEL_MIN_ITEMS`]
/// nodes; `None` otherwise (AMD orders it).
pub(crate) fn two_ended_order<const D: usize>(scene: &Scene<D>, block: usize) -> Option<Vec<usize>> {
    let nf = scene.free_nodes().len();
    if !crate::parallel::is_large(nf) {
        return None;
    }
    let path = path_order(scene)?;
    let h = nf / 2;
    let nodes = path[..h].iter().chain(path[h + 1..].iter().rev()).chain(std::iter::once(&path[h]));
    Some(nodes.flat_map(|&f| (0..block).map(move |a| f * block + a)).collect())
}

/// The free nodes (free indices) in order along the path they form with the springs
/// between them, from one end; `None` if they do not form one path.
fn path_order<const D: usize>(scene: &Scene<D>) -> Option<Vec<usize>> {
    const NONE: usize = usize::MAX;
    let nf = scene.free_nodes().len();
    let mut neighbours = vec![[NONE; 2]; nf];
    for s in scene.springs() {
        let (Some(a), Some(b)) = (scene.free_index(s.i), scene.free_index(s.j)) else { continue };
        // Scenes have no two springs between the same nodes (`Scene::new` refuses them).
        for (u, v) in [(a, b), (b, a)] {
            *neighbours[u].iter_mut().find(|w| **w == NONE)? = v;
        }
    }
    let start = (0..nf).find(|&f| neighbours[f][1] == NONE)?;
    let mut path = Vec::with_capacity(nf);
    let (mut previous, mut current) = (NONE, start);
    while current != NONE {
        path.push(current);
        if path.len() > nf {
            return None;
        }
        let [a, b] = neighbours[current];
        let next = if a == previous { b } else { a };
        (previous, current) = (current, next);
    }
    // Every node on the walk once: connected and acyclic (a cycle has no end to start at).
    (path.len() == nf).then_some(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::scene::{Node, Rope, Spring};
    use crate::parallel::PARALLEL_MIN_ITEMS;
    use nalgebra::Vector2;

    /// `n` nodes on a line, node 0 pinned, springs (k, k + 1) and `extra`; `skip` leaves
    /// one spring of the line out.
    fn line(n: usize, extra: &[(usize, usize)], skip: Option<usize>) -> Scene<2> {
        let nodes = (0..n).map(|i| Node { position: Vector2::new(i as f64, 0.0), mass: 1.0, pinned: i == 0 }).collect();
        let spring = |(i, j)| Spring { i, j, rest_length: 1.0, stiffness: 1.0, damping: 0.0 };
        let springs = (0..n - 1)
            .filter(|&k| Some(k) != skip)
            .map(|k| (k, k + 1))
            .chain(extra.iter().copied())
            .map(spring)
            .collect();
        Scene::new(nodes, springs, Vector2::new(0.0, -9.81)).unwrap()
    }

    #[test]
    fn a_large_ropes_unknowns_are_ordered_from_both_ends() {
        let rope: Scene<2> = Rope::with_nodes(PARALLEL_MIN_ITEMS + 3).build().unwrap();
        let nf = rope.free_nodes().len();
        let order = two_ended_order(&rope, 2).expect("a large rope is a path");
        assert_eq!(order.len(), 2 * nf);
        let mut seen = order.clone();
        seen.sort_unstable();
        assert!(seen.iter().enumerate().all(|(k, &v)| k == v), "a permutation");
        // A free node's coordinates stay together, in order.
        assert!(order.chunks(2).all(|c| c[0] % 2 == 0 && c[1] == c[0] + 1));
        // The nodes from one end, then from the other end back, the middle node last.
        let nodes: Vec<usize> = order.chunks(2).map(|c| c[0] / 2).collect();
        let h = nf / 2;
        assert_eq!(nodes[..3], [0, 1, 2]);
        assert_eq!((nodes[h - 1], nodes[h], nodes[h + 1]), (h - 1, nf - 1, nf - 2));
        assert_eq!((nodes[nf - 2], nodes[nf - 1]), (h + 1, h));
    }

    #[test]
    fn only_large_paths_take_it() {
        let big = PARALLEL_MIN_ITEMS + 2;
        assert!(two_ended_order(&Rope::default().build::<2>().unwrap(), 2).is_none(), "the study's rope keeps AMD");
        assert!(two_ended_order(&line(PARALLEL_MIN_ITEMS, &[], None), 1).is_none(), "one free node too few");
        assert!(two_ended_order(&line(big, &[], None), 1).is_some());
        // A spring to the pin is no edge.
        assert!(two_ended_order(&line(big, &[(0, big - 1)], None), 1).is_some());
        assert!(two_ended_order(&line(big, &[(1, big - 1)], None), 1).is_none(), "a cycle");
        assert!(two_ended_order(&line(big, &[(5, 7)], None), 1).is_none(), "a branch");
        assert!(two_ended_order(&line(big, &[], Some(big / 2)), 1).is_none(), "two pieces");
    }
}
