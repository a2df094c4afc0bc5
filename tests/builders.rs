//! The cloth and block builders make the scenes their docs describe: node placement,
//! spring counts by kind (counted by hand), equal masses, the pin presets; and the exact
//! equilibrium exists for both and is reached from the flat, unstressed start.

use springbench::{Block, Cloth, ClothPins, equilibrium};

#[test]
fn default_cloth_is_the_documented_sheet() {
    let s = Cloth::default().build().unwrap();
    assert_eq!(s.len(), 100);
    // 9·10 + 10·9 structural, 2·9·9 shear.
    assert_eq!(s.springs().len(), 180 + 162);
    assert!(s.nodes().iter().all(|n| (n.mass - 0.01).abs() < 1e-15 && n.position[1] == 0.0));
    assert_eq!(s.nodes()[99].position, springbench::Vector::<3>::new(1.0, 0.0, 1.0));
    let pinned: Vec<usize> = (0..100).filter(|&n| s.is_pinned(n)).collect();
    assert_eq!(pinned, vec![0, 9, 90, 99]);
    assert!(
        s.springs()
            .iter()
            .all(|sp| (sp.rest_length - (s.nodes()[sp.i].position - s.nodes()[sp.j].position).norm()).abs() == 0.0)
    );
    // Bend springs on request: 8·10 + 10·8 more; the edge preset pins j = 0.
    let bent = Cloth { bend_ratio: 0.1, pins: ClothPins::Edge, ..Cloth::default() }.build().unwrap();
    assert_eq!(bent.springs().len(), 342 + 160);
    assert_eq!((0..100).filter(|&n| bent.is_pinned(n)).collect::<Vec<_>>(), (0..10).collect::<Vec<_>>());
    let boundary = Cloth { pins: ClothPins::Boundary, ..Cloth::default() }.build().unwrap();
    assert_eq!((0..100).filter(|&n| boundary.is_pinned(n)).count(), 36);
}

#[test]
fn default_block_is_the_documented_lattice() {
    let s = Block::default().build().unwrap();
    assert_eq!(s.len(), 125);
    // Edges 3·5²·4 = 300, face diagonals 2·3·4²·5 = 480, body diagonals 4·4³ = 256.
    assert_eq!(s.springs().len(), 300 + 480 + 256);
    let top: Vec<usize> = (0..125).filter(|&n| s.is_pinned(n)).collect();
    assert_eq!(top.len(), 25);
    assert!(top.iter().all(|&n| s.nodes()[n].position[1] == 0.5));
    assert!(s.nodes().iter().all(|n| (n.mass - 1.0 / 125.0).abs() < 1e-15));
}

#[test]
fn bad_builder_fields_are_errors_naming_the_field() {
    for (e, field) in [
        (Cloth { nx: 1, ..Cloth::default() }.build().unwrap_err(), "cloth.nx = 1"),
        (Cloth { stiffness: -1.0, ..Cloth::default() }.build().unwrap_err(), "cloth.stiffness = -1"),
        (Cloth { pins: ClothPins::Nodes(vec![100]), ..Cloth::default() }.build().unwrap_err(), "cloth.pins = 100"),
        (Cloth { gravity: -9.81, ..Cloth::default() }.build().unwrap_err(), "cloth.gravity = -9.81"),
        (Cloth { nx: 200_000, ny: 200_000, ..Cloth::default() }.build().unwrap_err(), "cloth of 200000 x 200000"),
        (Block { size: f64::NAN, ..Block::default() }.build().unwrap_err(), "block.size = NaN"),
        (Block { pins: Some(vec![125]), ..Block::default() }.build().unwrap_err(), "block.pins = 125"),
    ] {
        assert!(e.to_string().contains(field), "{e} should name {field}");
    }
}

#[test]
fn cloth_and_block_reach_their_exact_equilibrium_from_the_flat_start() {
    for k in [1e3, 1e6] {
        let cloth = equilibrium(&Cloth { stiffness: k, ..Cloth::default() }.build().unwrap()).unwrap();
        let block = equilibrium(&Block { stiffness: k, ..Block::default() }.build().unwrap()).unwrap();
        eprintln!(
            "k = {k:e}: cloth lowest y {} m ({} iterations, relative gradient {:e}), block lowest y {} m ({} \
             iterations, {:e})",
            cloth.lowest_y(),
            cloth.iterations,
            cloth.relative_gradient,
            block.lowest_y(),
            block.iterations,
            block.relative_gradient
        );
        // Converged: to the relative tolerance 1e-10 or to the round-off floor of the spring
        // forces, 64ε·Σk·l (1e-6 N at k = 1e6 for the block's 1036 springs: relative to its
        // 0.8 N weight, 2.5e-6; a position error of ~1e-12 m at that stiffness).
        assert!(cloth.relative_gradient <= 1e-5 && block.relative_gradient <= 1e-5);
        assert!(cloth.lowest_y() < 0.0 && block.lowest_y() < 0.0);
    }
}
