//! The method catalogue: everything the rest of the code knows about a method or a label
//! `NAME+ACCELERATION`, derived from the registry's [`MethodInfo`] entries.
//!
//! A method's file declares its colour, family, accelerations and iteration counts once,
//! in its `INFO`; the charts' and animations' colours, the convergence study's default
//! labels, the extended preset, the conclusions' families, the bench list and the
//! contract tests read them here, so adding a method touches its file and the registry
//! line only.

use std::fmt;

use super::acceleration::Acceleration;
use super::{METHODS, MethodInfo, unknown_method};
use crate::error::Error;

/// How a method computes a step, as the study groups them (docs/STUDY.md §2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// Solves an implicit step with Newton-type or block-descent iterations (backward
    /// Euler, quasi-Newton, VBD, the other implicit integrators).
    Implicit,
    /// Alternates a local projection with a prefactored global solve (fast mass-spring,
    /// ADMM ⊇ Projective Dynamics).
    LocalGlobal,
    /// Projects positions onto constraints (PBD, XPBD).
    PositionBased,
    /// Evaluates forces at known states only (symplectic Euler, the RK reference).
    Explicit,
}

impl Family {
    /// `implicit`, `local-global`, `position-based` or `explicit`.
    pub fn name(self) -> &'static str {
        match self {
            Family::Implicit => "implicit",
            Family::LocalGlobal => "local-global",
            Family::PositionBased => "position-based",
            Family::Explicit => "explicit",
        }
    }
}

/// The line family a label is drawn with where one colour per base method is not enough:
/// plain solid, Chebyshev dashed, Anderson dotted (the convergence charts).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Line {
    /// The plain iteration.
    Solid,
    /// Chebyshev-accelerated.
    Dashed,
    /// Anderson-accelerated.
    Dotted,
}

impl Acceleration {
    /// The name used in labels and options: `none`, `chebyshev`, `anderson`.
    pub fn name(self) -> &'static str {
        match self {
            Acceleration::None => "none",
            Acceleration::Chebyshev => "chebyshev",
            Acceleration::Anderson => "anderson",
        }
    }

    /// The acceleration called `name` (as in labels and options).
    pub fn from_name(name: &str) -> Option<Self> {
        [Acceleration::None, Acceleration::Chebyshev, Acceleration::Anderson].into_iter().find(|a| a.name() == name)
    }
}

/// Share of black mixed into a base colour for its Chebyshev variant (darker, same hue).
const CHEBYSHEV_SHADE: f64 = 0.45;
/// Share of white mixed into a base colour for its Anderson variant (lighter, same hue).
const ANDERSON_TINT: f64 = 0.5;

/// Colours of methods the catalogue does not know (custom methods), in the order they
/// first appear; distinct from every catalogue colour (a test checks it).
pub const CUSTOM_COLORS: [[u8; 3]; 4] = [[221, 204, 119], [51, 34, 136], [238, 102, 119], [0, 190, 200]];

/// A method label parsed once: a registered method, plain or with one of the
/// accelerations it allows (`fast-mass-spring+anderson`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MethodLabel {
    /// The registered method.
    pub base: &'static MethodInfo,
    /// The acceleration the label sets; `None` for the plain method.
    pub acceleration: Option<Acceleration>,
}

impl MethodLabel {
    /// Parses a registry name or `NAME+ACCELERATION`, refusing unknown names and
    /// accelerations the method does not allow (naming the ones it does).
    pub fn parse(label: &str) -> Result<Self, Error> {
        let (name, acceleration) = match label.split_once('+') {
            Some((name, acceleration)) => (name, Some(acceleration)),
            None => (label, None),
        };
        let base = METHODS.iter().find(|m| m.name == name).ok_or_else(|| unknown_method(name))?;
        let Some(text) = acceleration else { return Ok(Self { base, acceleration: None }) };
        let allowed = || base.accelerations.iter().map(|a| a.name()).collect::<Vec<_>>().join(", ");
        let message = match Acceleration::from_name(text) {
            _ if base.accelerations.is_empty() => format!("`{label}`: the method has no acceleration option"),
            // `NAME+none` names the plain method (accepted since labels had accelerations).
            Some(Acceleration::None) => return Ok(Self { base, acceleration: None }),
            Some(a) if base.accelerations.contains(&a) => return Ok(Self { base, acceleration: Some(a) }),
            _ => format!("`{label}`: acceleration `{text}` is not one of {}", allowed()),
        };
        Err(Error::MethodOption { method: name.to_string(), message })
    }

    /// The plain method.
    pub fn plain(base: &'static MethodInfo) -> Self {
        Self { base, acceleration: None }
    }

    /// Its colour in every chart, animation and player: the base method's, darkened for
    /// Chebyshev and lightened for Anderson (same hue, so variants read as related).
    pub fn color(&self) -> [u8; 3] {
        let base = self.base.color;
        let mix = |target: f64, weight: f64| base.map(|c| (c as f64 * (1.0 - weight) + target * weight).round() as u8);
        match self.acceleration {
            None | Some(Acceleration::None) => base,
            Some(Acceleration::Chebyshev) => mix(0.0, CHEBYSHEV_SHADE),
            Some(Acceleration::Anderson) => mix(255.0, ANDERSON_TINT),
        }
    }

    /// Its line family (see [`Line`]).
    pub fn line(&self) -> Line {
        match self.acceleration {
            None | Some(Acceleration::None) => Line::Solid,
            Some(Acceleration::Chebyshev) => Line::Dashed,
            Some(Acceleration::Anderson) => Line::Dotted,
        }
    }
}

impl fmt::Display for MethodLabel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.acceleration {
            Some(a) => write!(f, "{}+{}", self.base.name, a.name()),
            None => f.write_str(self.base.name),
        }
    }
}

/// Every label the catalogue knows, in registry order, each method followed by its
/// accelerated variants.
pub fn labels() -> impl Iterator<Item = MethodLabel> {
    METHODS.iter().flat_map(|m| std::iter::once(MethodLabel::plain(m)).chain(variants(m)))
}

/// The accelerated labels, in registry order.
pub fn accelerated_labels() -> impl Iterator<Item = MethodLabel> {
    METHODS.iter().flat_map(variants)
}

fn variants(m: &'static MethodInfo) -> impl Iterator<Item = MethodLabel> {
    m.accelerations.iter().map(move |&a| MethodLabel { base: m, acceleration: Some(a) })
}

/// The labels whose iterations converge to the backward-Euler step (see
/// [`MethodInfo::converges_to_implicit`]), plain and accelerated: the convergence
/// study's default.
pub fn implicit_converging_labels() -> impl Iterator<Item = MethodLabel> {
    labels().filter(|l| l.base.converges_to_implicit)
}

/// The rows the extended preset adds to the study's, with their iteration counts: the
/// accelerated variants of the study's methods at their plain versions' study counts,
/// then each method outside the study with [`MethodInfo::extended`] counts, plain and
/// accelerated, at those counts.
pub fn extended_additions() -> Vec<(MethodLabel, &'static [usize])> {
    let mut out = Vec::new();
    for m in METHODS {
        match (m.study, m.extended) {
            (Some(counts), _) => out.extend(variants(m).map(|l| (l, counts))),
            (None, Some(counts)) => {
                out.extend(std::iter::once(MethodLabel::plain(m)).chain(variants(m)).map(|l| (l, counts)))
            }
            (None, None) => {}
        }
    }
    out
}

/// The names of the study's methods (plain, [`MethodInfo::study`] set) in one of
/// `families`, in registry order: the groups the conclusions compare.
pub fn study_family(families: &[Family]) -> Vec<&'static str> {
    METHODS.iter().filter(|m| m.study.is_some() && families.contains(&m.family)).map(|m| m.name).collect()
}

/// The colour of `label` among the labels `shown` together (a chart's methods, an
/// animation's tracks): the catalogue's colour for a known label, else the
/// [`CUSTOM_COLORS`] in the order the unknown labels first appear in `shown`. The same as
/// [`crate::Methods::color`] of [`crate::Methods::builtin`]; a set with methods added from
/// outside core gives theirs the colours their entries declare.
pub fn color<S: AsRef<str>>(label: &str, shown: &[S]) -> [u8; 3] {
    if let Ok(l) = MethodLabel::parse(label) {
        return l.color();
    }
    let mut unknown: Vec<&str> = Vec::new();
    for s in shown.iter().map(|s| s.as_ref()) {
        if MethodLabel::parse(s).is_err() && !unknown.contains(&s) {
            unknown.push(s);
        }
    }
    let i = unknown.iter().position(|s| *s == label).unwrap_or(0);
    CUSTOM_COLORS[i % CUSTOM_COLORS.len()]
}
