//! Typed method options, each declared once.
//!
//! A method's configuration is declared with `method_config!`: every field names its
//! type, its default (as the text a user would type), its unit and one line of doc. From
//! that one declaration come the struct with its rustdoc, its `Default`, the registry's
//! [`OptionInfo`] table (`springbench methods`, the Python `methods()`, the docs) and the
//! parser from [`MethodOptions`] — so a default exists once and the documented default is
//! the default by construction. Configurations shared by several methods (Chebyshev's and
//! Anderson's tuning, Newton's settings) are declared once and spliced in with `..name: Config;`.

use serde::de::DeserializeOwned;

use super::{MethodOptions, OptionInfo, OptionValue};
use crate::error::Error;

/// A method's configuration: its options and their parser (implemented by
/// `method_config!`).
pub trait MethodConfig: Sized {
    /// Every option the configuration reads, its shared parts' included, in order.
    const OPTIONS: &'static [OptionInfo];
    /// Reads every option from `options` (missing ones take their declared defaults),
    /// naming `method` and the option in errors. Unknown names are not refused here (see
    /// [`parse_config`]).
    fn read(method: &str, options: &MethodOptions) -> Result<Self, Error>;
}

/// Parses `method`'s configuration from `options`, refusing names it does not have
/// (listing the ones it has) and values of the wrong type (naming the option).
pub fn parse_config<C: MethodConfig>(method: &str, options: &MethodOptions) -> Result<C, Error> {
    check_names(method, C::OPTIONS, options)?;
    C::read(method, options)
}

/// Refuses an option of `options` that `declared` does not name (by name or alias),
/// listing the declared ones: the check of [`parse_config`], and of a method registered
/// from outside core (`crate::run::custom::Method`).
pub fn check_names(method: &str, declared: &[OptionInfo], options: &MethodOptions) -> Result<(), Error> {
    for given in options.keys() {
        if !declared.iter().any(|o| o.name == given || o.aliases.contains(&given.as_str())) {
            let known = declared.iter().map(|o| format!("`{}`", o.name)).collect::<Vec<_>>();
            let message = match known.is_empty() {
                true => format!("unknown field `{given}`: the method has no options"),
                false => format!("unknown field `{given}`, expected one of {}", known.join(", ")),
            };
            return Err(Error::MethodOption { method: method.to_string(), message });
        }
    }
    Ok(())
}

/// The configuration with every option at its declared default (what `Default` returns).
pub fn defaults<C: MethodConfig>() -> C {
    match C::read(std::any::type_name::<C>(), &MethodOptions::new()) {
        Ok(config) => config,
        // Only a declaration whose default text does not parse as its type gets here;
        // tests/method_contract.rs builds every method with its defaults.
        Err(e) => unreachable!("a declared default does not parse: {e}"),
    }
}

/// Reads the option `info` as a `T` from `options` (by its name or an alias; given once),
/// else its declared default.
pub fn read_option<T: DeserializeOwned>(method: &str, info: &OptionInfo, options: &MethodOptions) -> Result<T, Error> {
    let error = |message: String| Error::MethodOption { method: method.to_string(), message };
    let mut given = std::iter::once(info.name).chain(info.aliases.iter().copied()).filter_map(|n| options.get(n));
    let default;
    let value = match (given.next(), given.next()) {
        (Some(_), Some(_)) => return Err(error(format!("`{}` given twice (it has aliases): give it once", info.name))),
        (Some(v), None) => v,
        (None, _) => {
            default = OptionValue::parse(info.default);
            &default
        }
    };
    value.to_toml().try_into().map_err(|e: toml::de::Error| error(format!("{} in `{}`", e.message().trim(), info.name)))
}

/// The number of `names` (a configuration's own fields, in `method_config!`).
pub const fn count(names: &[&str]) -> usize {
    names.len()
}

/// `own` followed by every slice of `shared`: the option table of a configuration with
/// shared parts (`N` = the total length, checked at compile time).
pub const fn concat<const A: usize, const N: usize>(own: [OptionInfo; A], shared: &[&[OptionInfo]]) -> [OptionInfo; N] {
    let placeholder = OptionInfo { name: "", default: "", unit: "", doc: "", aliases: &[] };
    let mut out = [placeholder; N];
    let mut i = 0;
    while i < A {
        out[i] = own[i];
        i += 1;
    }
    let mut s = 0;
    while s < shared.len() {
        let mut j = 0;
        while j < shared[s].len() {
            out[i] = shared[s][j];
            i += 1;
            j += 1;
        }
        s += 1;
    }
    assert!(i == N, "option table length");
    out
}

/// Declares a method configuration (module docs): fields as
/// `name: Type = "default", "unit", "doc";` (optionally `alias "other",` after the unit,
/// and rustdoc-only `#[doc]` lines before), then `..name: Config;` parts whose
/// options follow the own ones.
macro_rules! method_config {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $(
                $(#[doc = $extra:literal])*
                $field:ident : $ty:ty = $default:literal, $unit:literal, $(alias $alias:literal,)? $doc:literal;
            )*
            $( ..$shared:ident : $sty:ty; )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, serde::Serialize)]
        pub struct $name {
            $(
                #[doc = concat!($doc, ".")]
                $(#[doc = $extra])*
                #[doc = ""]
                #[doc = concat!("Option `", stringify!($field), "`, default `", $default, "`, unit `", $unit, "`.")]
                pub $field: $ty,
            )*
            $(
                #[doc = concat!("The shared options of [`", stringify!($sty), "`].")]
                #[serde(flatten)]
                pub $shared: $sty,
            )*
        }

        impl $crate::method::options::MethodConfig for $name {
            const OPTIONS: &'static [$crate::method::OptionInfo] = &$crate::method::options::concat::<
                { $crate::method::options::count(&[$(stringify!($field)),*]) },
                { $crate::method::options::count(&[$(stringify!($field)),*]) $(+ <$sty as $crate::method::options::MethodConfig>::OPTIONS.len())* },
            >(
                [$($crate::method::OptionInfo {
                    name: stringify!($field),
                    default: $default,
                    unit: $unit,
                    doc: $doc,
                    aliases: &[$($alias)?],
                }),*],
                &[$(<$sty as $crate::method::options::MethodConfig>::OPTIONS),*],
            );

            #[allow(unused_variables)]
            fn read(method: &str, options: &$crate::method::MethodOptions) -> Result<Self, $crate::Error> {
                #[allow(unused_variables, unused_mut)]
                let mut table = <Self as $crate::method::options::MethodConfig>::OPTIONS.iter();
                Ok(Self {
                    $($field: $crate::method::options::read_option(
                        method,
                        table.next().expect("one entry per field"),
                        options,
                    )?,)*
                    $($shared: <$sty as $crate::method::options::MethodConfig>::read(method, options)?,)*
                })
            }
        }

        impl Default for $name {
            fn default() -> Self {
                $crate::method::options::defaults()
            }
        }
    };
}

pub(crate) use method_config;

/// How the iterations of a step are started: the one initial-guess type of every
/// iterative method (each accepts the variants its `OptionInfo` doc lists; see
/// [`InitialGuess::check`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InitialGuess {
    /// x⁰ = y = xₙ + dt·vₙ + dt²·M⁻¹f_ext, the inertial prediction (it carries gravity, so
    /// a truncated step from it is not a fixed point at the exact equilibrium).
    Inertial,
    /// x⁰ = xₙ, the previous positions.
    Previous,
    /// x⁰ = xₙ + dt·vₙ, the prediction without the external force (Liu et al. 2013's
    /// choice for fast mass-spring): at rest at the exact equilibrium it is xₙ, a fixed point.
    Extrapolated,
    /// VBD's (Chen et al. 2024 §3.5): xₙ + dt·vₙ + dt²·ã, ã the previous step's
    /// acceleration along gravity, clamped to [0, |g|].
    Adaptive,
}

impl InitialGuess {
    /// The name used in options.
    pub fn name(self) -> &'static str {
        match self {
            InitialGuess::Inertial => "inertial",
            InitialGuess::Previous => "previous",
            InitialGuess::Extrapolated => "extrapolated",
            InitialGuess::Adaptive => "adaptive",
        }
    }

    /// Refuses a guess `method` does not implement (its option `option` takes `allowed`).
    pub fn check(self, method: &str, option: &str, allowed: &[InitialGuess]) -> Result<Self, Error> {
        if allowed.contains(&self) {
            return Ok(self);
        }
        let names = allowed.iter().map(|g| g.name()).collect::<Vec<_>>().join(", ");
        Err(Error::MethodOption {
            method: method.to_string(),
            message: format!("{option} = {}: the method takes {names}", self.name()),
        })
    }
}

/// The initial guesses of the prefactored methods (fast mass-spring, ADMM-PD,
/// quasi-Newton): all but VBD's adaptive one.
pub const PREDICTIONS: [InitialGuess; 3] = [InitialGuess::Inertial, InitialGuess::Previous, InitialGuess::Extrapolated];

#[cfg(test)]
mod tests {
    use super::*;

    method_config! {
        /// A test configuration.
        pub struct Inner {
            depth: usize = "3", "1", "inner depth";
        }
    }

    method_config! {
        /// A test configuration with a shared part.
        pub struct Outer {
            /// Extra rustdoc only.
            count: usize = "7", "1", alias "number", "how many";
            scale: f64 = "1e-3", "m", "a length";
            guess: InitialGuess = "previous", "-", "where to start";
            ..inner: Inner;
        }
    }

    fn opts(pairs: &[(&str, &str)]) -> MethodOptions {
        pairs.iter().map(|(k, v)| (k.to_string(), OptionValue::parse(v))).collect()
    }

    #[test]
    fn the_table_lists_own_then_shared_options_with_their_declared_defaults() {
        let names: Vec<_> = Outer::OPTIONS.iter().map(|o| (o.name, o.default, o.unit)).collect();
        assert_eq!(
            names,
            [("count", "7", "1"), ("scale", "1e-3", "m"), ("guess", "previous", "-"), ("depth", "3", "1")]
        );
        assert_eq!(Outer::OPTIONS[0].aliases, ["number"]);
        let d = Outer::default();
        assert_eq!((d.count, d.scale, d.guess, d.inner.depth), (7, 1e-3, InitialGuess::Previous, 3));
    }

    #[test]
    fn options_override_defaults_by_name_or_alias_and_integers_read_as_reals() {
        let c: Outer = parse_config("m", &opts(&[("number", "2"), ("scale", "4"), ("depth", "9")])).unwrap();
        assert_eq!((c.count, c.scale, c.inner.depth), (2, 4.0, 9));
    }

    #[test]
    fn bad_options_are_refused_naming_the_option() {
        let e = parse_config::<Outer>("m", &opts(&[("bogus", "1")])).unwrap_err().to_string();
        assert!(e.contains("unknown field `bogus`, expected one of `count`, `scale`, `guess`, `depth`"), "{e}");
        let e = parse_config::<Outer>("m", &opts(&[("depth", "x")])).unwrap_err().to_string();
        assert!(e.contains("in `depth`") && e.contains("invalid type"), "{e}");
        let e = parse_config::<Outer>("m", &opts(&[("guess", "sideways")])).unwrap_err().to_string();
        assert!(e.contains("in `guess`") && e.contains("sideways"), "{e}");
        let e = parse_config::<Outer>("m", &opts(&[("count", "1"), ("number", "2")])).unwrap_err().to_string();
        assert!(e.contains("given twice"), "{e}");
        let e = parse_config::<Outer>("m", &opts(&[("count", "-1")])).unwrap_err().to_string();
        assert!(e.contains("in `count`"), "{e}");
    }

    #[test]
    fn every_methods_table_has_unique_names_and_every_default_builds_it() {
        let rope: crate::Scene<2> = crate::Rope::with_nodes(4).build().unwrap();
        for m in crate::methods() {
            let mut names: Vec<&str> =
                m.options.iter().flat_map(|o| std::iter::once(o.name).chain(o.aliases.iter().copied())).collect();
            let count = names.len();
            names.sort_unstable();
            names.dedup();
            assert_eq!(names.len(), count, "{}: an option name twice", m.name);
            // Each declared default, given explicitly, builds the method as the defaults do.
            let given: MethodOptions =
                m.options.iter().map(|o| (o.name.to_string(), OptionValue::parse(o.default))).collect();
            super::super::build_integrator(m.name, &rope, 0.01, &given).unwrap_or_else(|e| panic!("{}: {e}", m.name));
        }
    }

    #[test]
    fn a_guess_a_method_does_not_implement_is_refused_with_the_ones_it_does() {
        let e = InitialGuess::Adaptive.check("fms", "warm_start", &PREDICTIONS).unwrap_err().to_string();
        assert!(e.contains("warm_start = adaptive: the method takes inertial, previous, extrapolated"), "{e}");
        assert_eq!(InitialGuess::Previous.check("fms", "warm_start", &PREDICTIONS).unwrap(), InitialGuess::Previous);
    }
}
