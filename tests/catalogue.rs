//! The method catalogue (`springbench::method::catalogue`): labels parse once and refuse
//! what a method does not allow; every label has a colour distinct from every other
//! (CIELAB ΔE76, computed here from the sRGB definition) and accelerated variants keep
//! their base method's hue; the lists derived from the catalogue are the study's (written
//! out here from docs/STUDY.md §5, the sweep's `--preset` help and the convergence
//! command's help, not from the code).

use springbench::conclusions::{IMPLICIT, POSITION_BASED, PROJECTIVE};
use springbench::method::catalogue::{
    CUSTOM_COLORS, accelerated_labels, color, extended_additions, implicit_converging_labels, labels, study_family,
};
use springbench::method::{Family, Line, MethodLabel};
use springbench::sweep::SweepGrid;
use springbench::{Error, methods};

/// sRGB (0–255) to CIELAB (D65), the standard formulas.
fn lab(rgb: [u8; 3]) -> [f64; 3] {
    let lin = |c: u8| {
        let c = c as f64 / 255.0;
        if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
    };
    let [r, g, b] = rgb.map(lin);
    let x = (0.4124 * r + 0.3576 * g + 0.1805 * b) / 0.95047;
    let y = 0.2126 * r + 0.7152 * g + 0.0722 * b;
    let z = (0.0193 * r + 0.1192 * g + 0.9505 * b) / 1.08883;
    let f = |t: f64| if t > 0.008856 { t.cbrt() } else { 7.787 * t + 16.0 / 116.0 };
    [116.0 * f(y) - 16.0, 500.0 * (f(x) - f(y)), 200.0 * (f(y) - f(z))]
}

fn delta_e(a: [u8; 3], b: [u8; 3]) -> f64 {
    let (a, b) = (lab(a), lab(b));
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// HSV hue in degrees (NaN for greys).
fn hue([r, g, b]: [u8; 3]) -> f64 {
    let (r, g, b) = (r as f64, g as f64, b as f64);
    let (max, min) = (r.max(g).max(b), r.min(g).min(b));
    if max == min {
        return f64::NAN;
    }
    let d = max - min;
    let h = if max == r {
        (g - b) / d
    } else if max == g {
        2.0 + (b - r) / d
    } else {
        4.0 + (r - g) / d
    };
    (h * 60.0).rem_euclid(360.0)
}

/// Colours this far apart (ΔE76) are told apart at a glance on a chart; the closest
/// pair of the Okabe–Ito palette the study's charts used (blue and purple) is 22.
const DISTINCT: f64 = 20.0;

#[test]
fn every_label_and_custom_colour_is_distinct() {
    let mut all: Vec<(String, [u8; 3])> = labels().map(|l| (l.to_string(), l.color())).collect();
    all.extend(CUSTOM_COLORS.iter().enumerate().map(|(i, c)| (format!("custom {i}"), *c)));
    assert!(all.len() >= 17 + CUSTOM_COLORS.len(), "{all:?}");
    let mut closest = (f64::INFINITY, String::new());
    for (i, (a, ca)) in all.iter().enumerate() {
        for (b, cb) in &all[i + 1..] {
            let d = delta_e(*ca, *cb);
            assert!(d >= DISTINCT, "{a} {ca:?} and {b} {cb:?} are ΔE {d:.1} apart");
            if d < closest.0 {
                closest = (d, format!("{a} ~ {b}"));
            }
        }
    }
    eprintln!("closest pair: {} (ΔE {:.1})", closest.1, closest.0);
    // White is the background.
    for (a, c) in &all {
        assert!(delta_e(*c, [255, 255, 255]) >= 30.0, "{a} {c:?} is too pale on white");
    }
}

#[test]
fn accelerated_variants_keep_their_base_hue_and_change_lightness() {
    let mut n = 0;
    for l in accelerated_labels() {
        let (variant, base) = (l.color(), MethodLabel::plain(l.base).color());
        assert!((hue(variant) - hue(base)).abs() <= 2.0, "{l}: hue {} vs base {}", hue(variant), hue(base));
        let dl = lab(variant)[0] - lab(base)[0];
        assert!(dl.abs() >= 10.0, "{l}: lightness differs by {dl:.1} only");
        assert_ne!(l.line(), Line::Solid, "{l}: a variant has its own line");
        n += 1;
    }
    assert_eq!(n, 5);
}

#[test]
fn labels_parse_once_and_refuse_what_a_method_does_not_allow() {
    for l in labels() {
        assert_eq!(MethodLabel::parse(&l.to_string()).unwrap(), l);
    }
    let fms = MethodLabel::parse("fast-mass-spring+anderson").unwrap();
    assert_eq!(fms.base.name, "fast-mass-spring");
    assert_eq!(fms.line(), Line::Dotted);
    let refused = |label: &str| match MethodLabel::parse(label) {
        Err(Error::MethodOption { message, .. }) => message,
        other => panic!("{label}: {other:?}"),
    };
    assert!(refused("vbd+anderson").contains("not one of chebyshev"), "{}", refused("vbd+anderson"));
    assert!(refused("pbd+chebyshev").contains("no acceleration option"));
    assert!(refused("admm-pd+nesterov").contains("not one of chebyshev, anderson"));
    // `+none` is the plain method (tests/acceleration.rs runs it against the plain one).
    assert_eq!(MethodLabel::parse("admm-pd+none").unwrap(), MethodLabel::parse("admm-pd").unwrap());
    assert!(matches!(MethodLabel::parse("nope+chebyshev"), Err(Error::UnknownMethod { .. })));
    // Unknown labels (custom methods) take the custom colours in order of appearance.
    let shown = ["xpbd", "mine", "vbd", "theirs"];
    assert_eq!(color("mine", &shown), CUSTOM_COLORS[0]);
    assert_eq!(color("theirs", &shown), CUSTOM_COLORS[1]);
    assert_eq!(color("xpbd", &shown), [0, 114, 178]);
}

#[test]
fn the_catalogue_agrees_with_the_methods_options() {
    for m in methods() {
        let option = m.options.iter().find(|o| o.name == "acceleration");
        assert_eq!(option.is_some(), !m.accelerations.is_empty(), "{}", m.name);
        for a in m.accelerations {
            assert!(option.unwrap().doc.contains(a.name()), "{}: {} undocumented", m.name, a.name());
        }
        if m.extended.is_some() {
            assert!(m.study.is_none(), "{}: in the study and in the extended additions", m.name);
        }
    }
}

#[test]
fn derived_lists_are_the_studys() {
    let extended: Vec<(String, Vec<usize>)> =
        extended_additions().into_iter().map(|(l, c)| (l.to_string(), c.to_vec())).collect();
    let expected: Vec<(String, Vec<usize>)> = [
        ("fast-mass-spring+chebyshev", vec![1, 30, 70]),
        ("fast-mass-spring+anderson", vec![1, 30, 70]),
        ("admm-pd+chebyshev", vec![1, 20, 50]),
        ("admm-pd+anderson", vec![1, 20, 50]),
        ("vbd", vec![1, 20, 50]),
        ("vbd+chebyshev", vec![1, 20, 50]),
        ("quasi-newton", vec![1, 10, 30]),
    ]
    .into_iter()
    .map(|(l, c)| (l.to_string(), c))
    .collect();
    assert_eq!(extended, expected);
    let grid = SweepGrid::extended();
    let study = SweepGrid::default();
    assert_eq!(&grid.methods[..study.methods.len()], &study.methods[..]);
    assert_eq!(grid.methods[study.methods.len()..], expected.iter().map(|(l, _)| l.clone()).collect::<Vec<_>>());

    let converging: Vec<String> = implicit_converging_labels().map(|l| l.to_string()).collect();
    assert_eq!(
        converging,
        [
            "backward-euler",
            "xpbd",
            "fast-mass-spring",
            "fast-mass-spring+chebyshev",
            "fast-mass-spring+anderson",
            "admm-pd",
            "admm-pd+chebyshev",
            "admm-pd+anderson",
            "vbd",
            "vbd+chebyshev",
            "quasi-newton",
        ]
    );
    assert_eq!(study_family(IMPLICIT), ["backward-euler", "fast-mass-spring", "admm-pd"]);
    assert_eq!(study_family(PROJECTIVE), ["fast-mass-spring", "admm-pd"]);
    assert_eq!(study_family(POSITION_BASED), ["pbd", "xpbd"]);
    assert_eq!(study_family(&[Family::Explicit]), ["symplectic-euler", "reference"]);
}
