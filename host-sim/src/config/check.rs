//! The machinery under the preset schema: the `section!` macro that declares a preset table
//! together with each key's unit, allowed range and the reason for it, and the walks it generates
//! (missing and unknown keys, range checks, the key reference).
//!
//! Key paths are never typed by hand: the macro derives them from the field names
//! (`stringify!`), and `field!` does the same for the cross-key checks of `validate.rs`.

use std::fmt;

/// A numeric key's allowed interval; each end open or closed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub lo: f64,
    pub lo_closed: bool,
    pub hi: f64,
    pub hi_closed: bool,
}

impl Limits {
    pub fn contains(&self, x: f64) -> bool {
        let above = if self.lo_closed {
            x >= self.lo
        } else {
            x > self.lo
        };
        let below = if self.hi_closed {
            x <= self.hi
        } else {
            x < self.hi
        };
        above && below
    }

    /// Whether both ends are numbers. An end computed from another key that is itself broken
    /// (NaN, infinite) skips the check: that key is reported on its own.
    fn usable(&self) -> bool {
        self.lo.is_finite() && self.hi.is_finite()
    }
}

impl fmt::Display for Limits {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}{}, {}{}",
            if self.lo_closed { '[' } else { '(' },
            Num(self.lo),
            Num(self.hi),
            if self.hi_closed { ']' } else { ')' }
        )
    }
}

/// A number as a person would write it: plain in [1e-4, 1e7), else in exponent form (never the
/// 309 digits of 1e308).
pub struct Num(pub f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let a = self.0.abs();
        if self.0 == 0.0 || !a.is_finite() || (1e-4..1e7).contains(&a) {
            write!(f, "{}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}

/// What is wrong with one key.
#[derive(Debug, Clone, PartialEq)]
pub enum Problem {
    /// A required key is absent (after the merge of common.toml, the base and the file).
    Missing,
    /// A key the schema does not have; `allowed` lists the keys of its table.
    Unknown { allowed: &'static [&'static str] },
    /// A key that was dropped from the schema, with the reason.
    Removed { reason: &'static str },
    /// Present but wrong (type, range, table shape, consistency).
    Invalid(String),
}

/// One problem with the key path it concerns (`battery_cell.ocv_v[11]`).
#[derive(Debug, Clone, PartialEq)]
pub struct KeyProblem {
    pub key: String,
    pub problem: Problem,
}

/// Collects every problem of a preset, so one error lists them all.
#[derive(Debug, Default)]
pub struct Validator {
    pub problems: Vec<KeyProblem>,
}

impl Validator {
    pub fn fail(&mut self, key: impl Into<String>, message: impl Into<String>) {
        self.problems.push(KeyProblem {
            key: key.into(),
            problem: Problem::Invalid(message.into()),
        });
    }

    /// Whether `key` or an element of it (`key[i]`) has a problem already.
    pub fn has_problem(&self, key: &str) -> bool {
        self.problems
            .iter()
            .any(|p| p.key == key || p.key.strip_prefix(key).is_some_and(|r| r.starts_with('[')))
    }

    /// `x` must lie in `lim`; `why` is the justification shown with the error.
    pub fn range(&mut self, key: &str, x: f64, lim: Limits, why: &str) {
        if !x.is_finite() {
            self.fail(key, format!("{x} is not a finite number ({why})"));
        } else if lim.usable() && !lim.contains(x) {
            self.fail(key, format!("{} is outside {lim} ({why})", Num(x)));
        }
    }
}

/// Missing and unknown keys found by walking the merged TOML against the schema.
#[derive(Debug, Default)]
pub struct KeyReport {
    pub problems: Vec<KeyProblem>,
}

impl KeyReport {
    fn push(&mut self, key: String, problem: Problem) {
        self.problems.push(KeyProblem { key, problem });
    }
}

/// Keys once in the schema and dropped, with the reason (an old file gets this instead of a
/// bare "unknown key").
pub const REMOVED_KEYS: &[(&str, &str)] = &[(
    "vehicle.v_max_kmh",
    "removed: the model has no top-speed input; the motor's n_max bounds the speed a cycle may ask \
     (MODEL.md §2), which reproduces Table 3's v_max within 0.1 % for the Sedan and SUV; delete the line",
)];

/// One key of the schema, for the reference (`Preset::reference`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct KeyInfo {
    /// Full key path; `[]` stands for every element of an array of tables.
    pub key: String,
    /// The doc comment of the field (what it is, MODEL.md section).
    pub doc: String,
    /// Unit, `1` for a ratio; empty for tables, strings and choices.
    pub unit: &'static str,
    /// The allowed range as declared (`0.0 < _ <= 1.0`); empty where none applies.
    pub range: &'static str,
    /// Why the range is what it is.
    pub why: &'static str,
    /// A table of keys rather than a value.
    pub table: bool,
}

/// `a.b`, or `b` at the top level.
pub fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

/// A type that can appear as a preset key: sections recurse, values are leaves.
pub trait Entry {
    /// A table of keys (a section), not a value.
    const TABLE: bool = false;
    /// Append the missing and unknown keys below `value`, found at `path`, and drop the unknown
    /// ones (so that the rest can still be checked and every problem reported at once).
    fn walk(_value: &mut toml::Value, _path: &str, _report: &mut KeyReport) {}
    /// Range-check every key below this value.
    fn check(&self, _path: &str, _v: &mut Validator) {}
    /// The reference of every key below `path`.
    fn describe(_path: &str, _out: &mut Vec<KeyInfo>) {}
}

/// Field `key` of table `t` (at `path`): missing, or walked.
pub fn walk_field<T: Entry>(t: &mut toml::Table, path: &str, key: &str, report: &mut KeyReport) {
    let full = join(path, key);
    match t.get_mut(key) {
        // a whole missing section lists its keys, so the error says what to write
        None if T::TABLE => T::walk(&mut toml::Value::Table(toml::Table::new()), &full, report),
        None => report.push(full, Problem::Missing),
        Some(v) => T::walk(v, &full, report),
    }
}

/// Report and remove every key of `t` not in `keys`.
pub fn walk_unknown(
    t: &mut toml::Table,
    path: &str,
    keys: &'static [&'static str],
    report: &mut KeyReport,
) {
    let unknown: Vec<String> = t
        .keys()
        .filter(|k| !keys.contains(&k.as_str()))
        .cloned()
        .collect();
    for k in unknown {
        t.remove(&k);
        let full = join(path, &k);
        let problem = match REMOVED_KEYS.iter().find(|(r, _)| *r == full) {
            Some((_, reason)) => Problem::Removed { reason },
            None => Problem::Unknown { allowed: keys },
        };
        report.push(full, problem);
    }
}

macro_rules! leaf {
    ($($t:ty),*) => { $(impl Entry for $t {})* };
}
leaf!(f64, u32, usize, String, [f64; 2]);

impl<T: Entry> Entry for Vec<T> {
    fn walk(value: &mut toml::Value, path: &str, report: &mut KeyReport) {
        if let Some(a) = value.as_array_mut() {
            for (i, x) in a.iter_mut().enumerate() {
                T::walk(x, &format!("{path}[{i}]"), report);
            }
        }
    }
    fn check(&self, path: &str, v: &mut Validator) {
        for (i, x) in self.iter().enumerate() {
            x.check(&format!("{path}[{i}]"), v);
        }
    }
    fn describe(path: &str, out: &mut Vec<KeyInfo>) {
        T::describe(&format!("{path}[]"), out);
    }
}

/// A numeric key (or list of numbers) that carries a range.
pub trait Ranged {
    fn check_range(&self, key: &str, lim: Limits, why: &str, v: &mut Validator);
}

impl Ranged for f64 {
    fn check_range(&self, key: &str, lim: Limits, why: &str, v: &mut Validator) {
        v.range(key, *self, lim, why);
    }
}

impl Ranged for u32 {
    fn check_range(&self, key: &str, lim: Limits, why: &str, v: &mut Validator) {
        v.range(key, f64::from(*self), lim, why);
    }
}

impl Ranged for usize {
    fn check_range(&self, key: &str, lim: Limits, why: &str, v: &mut Validator) {
        // exact for every count a preset can hold (< 2^53)
        v.range(key, *self as f64, lim, why);
    }
}

/// Each element, with its index in the key path.
impl Ranged for [f64] {
    fn check_range(&self, key: &str, lim: Limits, why: &str, v: &mut Validator) {
        for (i, x) in self.iter().enumerate() {
            v.range(&format!("{key}[{i}]"), *x, lim, why);
        }
    }
}

impl Ranged for Vec<f64> {
    fn check_range(&self, key: &str, lim: Limits, why: &str, v: &mut Validator) {
        self.as_slice().check_range(key, lim, why, v);
    }
}

impl Ranged for [f64; 2] {
    fn check_range(&self, key: &str, lim: Limits, why: &str, v: &mut Validator) {
        self.as_slice().check_range(key, lim, why, v);
    }
}

/// Keys that need no range: text, choices, tables. A numeric field without a range does not
/// compile, because its type does not implement this.
pub trait Unranged {}
impl Unranged for String {}
impl<T: Entry> Unranged for Vec<T> where T: Section {}

/// Marker of the types `section!` declares.
pub trait Section {}

pub fn unranged<T: Unranged + ?Sized>(_: &T) {}

/// A bound as f64 (integer literals included).
pub fn bound(x: impl Into<f64>) -> f64 {
    x.into()
}

/// Declare one preset table: the struct (serde, `deny_unknown_fields`) and its [`Entry`] impl.
///
/// ```text
/// pub struct BatteryCell |battery_cell| {
///     /// What it is (MODEL.md §4).
///     pub v_min: f64 ["V"] 1.0 <= _ < (battery_cell.v_nom), "why this range",
///     pub current_law: CurrentLaw,
/// }
/// ```
/// A numeric key carries `[unit] lo op _ op hi, "reason"` (`op` is `<` or `<=`; a bound of more
/// than one token is parenthesised and may read other keys of the table through the name between
/// the bars). The unit, range and reason are appended to the field's doc comment, so the rendered
/// docs and the check cannot disagree.
macro_rules! section {
    (
        $(#[doc = $sdoc:literal])*
        pub struct $name:ident |$s:ident| {
            $(
                $(#[doc = $doc:literal])*
                pub $field:ident : $ty:ty $([$unit:literal] $lo:tt $lop:tt _ $hop:tt $hi:tt, $why:literal)?
            ),* $(,)?
        }
    ) => {
        $(#[doc = $sdoc])*
        #[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $name {
            $(
                $(#[doc = $doc])*
                $(#[doc = concat!("\n\nUnit: ", $unit, ". Range: `", stringify!($lo $lop _ $hop $hi), "`: ", $why, ".")])?
                pub $field: $ty,
            )*
        }

        impl $name {
            /// The keys of this table, in declaration order.
            pub const KEYS: &'static [&'static str] = &[$(stringify!($field)),*];
        }

        impl $crate::config::check::Section for $name {}
        impl $crate::config::check::Unranged for $name {}

        impl $crate::config::check::Entry for $name {
            const TABLE: bool = true;

            fn walk(value: &mut toml::Value, path: &str, report: &mut $crate::config::check::KeyReport) {
                // not a table: a type error, which serde names
                let Some(t) = value.as_table_mut() else { return };
                $( $crate::config::check::walk_field::<$ty>(t, path, stringify!($field), report); )*
                $crate::config::check::walk_unknown(t, path, Self::KEYS, report);
            }

            fn check(&self, path: &str, v: &mut $crate::config::check::Validator) {
                let $s = self;
                $(
                    let key = $crate::config::check::join(path, stringify!($field));
                    section!(@range v, &key, &$s.$field $(, $lo, $lop, $hop, $hi, $why)?);
                    $crate::config::check::Entry::check(&$s.$field, &key, v);
                )*
            }

            fn describe(path: &str, out: &mut Vec<$crate::config::check::KeyInfo>) {
                $(
                    let key = $crate::config::check::join(path, stringify!($field));
                    let doc: &[&str] = &[$($doc),*];
                    out.push($crate::config::check::KeyInfo {
                        key: key.clone(),
                        doc: doc.iter().map(|l| l.trim()).collect::<Vec<_>>().join(" ").trim().to_string(),
                        unit: section!(@opt $($unit)?),
                        range: section!(@opt $(stringify!($lo $lop _ $hop $hi))?),
                        why: section!(@opt $($why)?),
                        table: <$ty as $crate::config::check::Entry>::TABLE,
                    });
                    <$ty as $crate::config::check::Entry>::describe(&key, out);
                )*
            }
        }
    };
    (@range $v:ident, $key:expr, $x:expr, $lo:tt, $lop:tt, $hop:tt, $hi:tt, $why:expr) => {
        $crate::config::check::Ranged::check_range(
            $x,
            $key,
            $crate::config::check::Limits {
                lo: $crate::config::check::bound($lo),
                lo_closed: section!(@closed $lop),
                hi: $crate::config::check::bound($hi),
                hi_closed: section!(@closed $hop),
            },
            $why,
            $v,
        )
    };
    (@range $v:ident, $key:expr, $x:expr) => {
        $crate::config::check::unranged($x)
    };
    (@closed <) => { false };
    (@closed <=) => { true };
    (@opt) => { "" };
    (@opt $x:expr) => { $x };
}

/// `field!(p.dp.soc0)` is `(&p.dp.soc0, "dp.soc0")`: the value and its key path from the same
/// tokens, so the path cannot drift from the field.
macro_rules! field {
    ($root:ident . $first:ident $(. $rest:ident)*) => {
        (&$root.$first$(.$rest)*, concat!(stringify!($first) $(, ".", stringify!($rest))*))
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    section! {
        /// A test table.
        pub struct Demo |demo| {
            /// A ratio.
            pub a: f64 ["1"] 0.0 < _ <= 1.0, "a share",
            /// Below `a`.
            pub b: f64 ["1"] 0 <= _ < (demo.a), "below a",
            /// Some integers.
            pub n: u32 ["1"] 1 <= _ <= 3, "few",
            /// Listed numbers.
            pub xs: Vec<f64> ["m"] (-1.0) <= _ <= 1.0, "unit interval",
            /// A name.
            pub label: String,
        }
    }

    fn demo(a: f64, b: f64, n: u32, xs: Vec<f64>) -> Vec<KeyProblem> {
        let d = Demo {
            a,
            b,
            n,
            xs,
            label: String::new(),
        };
        let mut v = Validator::default();
        Entry::check(&d, "demo", &mut v);
        v.problems
    }

    fn keys(p: &[KeyProblem]) -> Vec<&str> {
        p.iter().map(|p| p.key.as_str()).collect()
    }

    #[test]
    fn ranges_open_closed_and_cross_key() {
        assert!(demo(1.0, 0.0, 1, vec![-1.0, 1.0]).is_empty());
        assert_eq!(keys(&demo(0.0, 0.0, 1, vec![])), ["demo.a", "demo.b"]);
        assert_eq!(keys(&demo(0.5, 0.5, 4, vec![])), ["demo.b", "demo.n"]);
        assert_eq!(
            keys(&demo(f64::NAN, 0.1, 0, vec![0.0, 2.0, f64::INFINITY])),
            ["demo.a", "demo.n", "demo.xs[1]", "demo.xs[2]"],
            "a NaN bound skips the dependent check, a NaN value never passes"
        );
        let p = demo(0.5, 0.7, 1, vec![]);
        assert_eq!(
            p[0].problem,
            Problem::Invalid("0.7 is outside [0, 0.5) (below a)".into())
        );
    }

    #[test]
    fn walk_lists_every_missing_and_unknown_key() {
        let t: toml::Table = toml::from_str("a = 1.0\nzz = 2\n[sub]\n").unwrap();
        let mut r = KeyReport::default();
        let mut t = toml::Value::Table(t);
        Demo::walk(&mut t, "demo", &mut r);
        assert_eq!(
            t.as_table().unwrap().keys().collect::<Vec<_>>(),
            ["a"],
            "unknown keys dropped"
        );
        let got: Vec<_> = r
            .problems
            .iter()
            .map(|p| (p.key.as_str(), &p.problem))
            .collect();
        assert_eq!(
            got,
            [
                ("demo.b", &Problem::Missing),
                ("demo.n", &Problem::Missing),
                ("demo.xs", &Problem::Missing),
                ("demo.label", &Problem::Missing),
                (
                    "demo.sub",
                    &Problem::Unknown {
                        allowed: Demo::KEYS
                    }
                ),
                (
                    "demo.zz",
                    &Problem::Unknown {
                        allowed: Demo::KEYS
                    }
                ),
            ]
        );
    }

    #[test]
    fn describe_carries_unit_range_and_reason() {
        let mut out = Vec::new();
        Demo::describe("demo", &mut out);
        let b = out.iter().find(|k| k.key == "demo.b").unwrap();
        assert_eq!(
            (b.doc.as_str(), b.unit, b.range, b.why),
            ("Below `a`.", "1", "0 <= _ < (demo.a)", "below a")
        );
        assert_eq!(
            out.iter().find(|k| k.key == "demo.label").unwrap().range,
            ""
        );
    }

    #[test]
    fn field_path_follows_the_tokens() {
        struct Inner {
            soc0: Vec<f64>,
        }
        struct Outer {
            dp: Inner,
        }
        let p = Outer {
            dp: Inner { soc0: vec![0.5] },
        };
        let (x, k) = field!(p.dp.soc0);
        assert_eq!((x.as_slice(), k), (&[0.5][..], "dp.soc0"));
    }

    #[test]
    fn numbers_print_short() {
        assert_eq!(Num(3343.0).to_string(), "3343");
        assert_eq!(Num(1e308).to_string(), "1e308");
        assert_eq!(Num(1.5e-9).to_string(), "1.5e-9");
        assert_eq!(Num(0.0).to_string(), "0");
    }
}
