//! Named parameters of strategies and deformers (`alpha`, `beta`, ...), as a
//! script or the CLI sets them.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// A parameter value.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ParamValue {
    Bool(bool),
    Number(f64),
    Text(String),
}

/// Parameters by name.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Params(pub BTreeMap<String, ParamValue>);

impl Params {
    /// No parameters.
    pub fn new() -> Self {
        Self::default()
    }

    /// Sets a parameter (builder style).
    pub fn with(mut self, name: &str, value: ParamValue) -> Self {
        self.0.insert(name.to_owned(), value);
        self
    }

    /// A number, or `default` when absent.
    ///
    /// # Errors
    /// [`Error::Invalid`] when present but not a finite number.
    pub fn number(&self, owner: &str, name: &str, default: f64) -> Result<f64> {
        match self.0.get(name) {
            None => Ok(default),
            Some(ParamValue::Number(x)) if x.is_finite() => Ok(*x),
            Some(other) => Err(Error::invalid(owner, format!("parameter `{name}` is {other:?}"), format!("give `{name}` a finite number"))),
        }
    }

    /// A boolean, or `default` when absent.
    ///
    /// # Errors
    /// [`Error::Invalid`] when present but not a boolean.
    pub fn flag(&self, owner: &str, name: &str, default: bool) -> Result<bool> {
        match self.0.get(name) {
            None => Ok(default),
            Some(ParamValue::Bool(b)) => Ok(*b),
            Some(other) => Err(Error::invalid(owner, format!("parameter `{name}` is {other:?}"), format!("give `{name}` true or false"))),
        }
    }

    /// A text value, or `default` when absent.
    ///
    /// # Errors
    /// [`Error::Invalid`] when present but not text.
    pub fn text<'a>(&'a self, owner: &str, name: &str, default: &'a str) -> Result<&'a str> {
        match self.0.get(name) {
            None => Ok(default),
            Some(ParamValue::Text(s)) => Ok(s),
            Some(other) => Err(Error::invalid(owner, format!("parameter `{name}` is {other:?}"), format!("give `{name}` a text value"))),
        }
    }

    /// A declared number (or whole number): the value set, checked against
    /// `spec`, or else `spec`'s own default, so a plugin states its default
    /// once, in the declaration.
    ///
    /// # Errors
    /// [`Error::Invalid`] when the value set is outside the declaration, or
    /// the declaration's default is not a number (use
    /// [`Params::get_derived`] for a default worked out from the problem).
    pub fn get_number(&self, owner: &str, spec: &ParamSpec) -> Result<f64> {
        match (self.get_derived(owner, spec)?, spec.default) {
            (Some(x), _) => Ok(x),
            (None, ParamDefault::Number(x)) => Ok(x),
            (None, other) => Err(Error::invalid(
                owner,
                format!("parameter `{}` has no number default ({other})", spec.name),
                "declare a number default, or read it with get_derived",
            )),
        }
    }

    /// A declared number whose default is worked out from the problem: the
    /// value set (checked against `spec`), `None` when unset and the default
    /// is derived, the declared number otherwise.
    ///
    /// # Errors
    /// [`Error::Invalid`] when the value set is outside the declaration.
    pub fn get_derived(&self, owner: &str, spec: &ParamSpec) -> Result<Option<f64>> {
        match self.0.get(spec.name) {
            Some(v @ ParamValue::Number(x)) => spec.check(owner, v).map(|()| Some(*x)),
            Some(other) => spec.check(owner, other).map(|()| None),
            None => Ok(match spec.default {
                ParamDefault::Number(x) => Some(x),
                _ => None,
            }),
        }
    }

    /// A declared flag: the value set, or `spec`'s default.
    ///
    /// # Errors
    /// [`Error::Invalid`] when the value set is not a flag, or the
    /// declaration's default is not one.
    pub fn get_flag(&self, owner: &str, spec: &ParamSpec) -> Result<bool> {
        match (self.0.get(spec.name), spec.default) {
            (Some(v @ ParamValue::Bool(b)), _) => spec.check(owner, v).map(|()| *b),
            (Some(other), _) => spec.check(owner, other).map(|()| false),
            (None, ParamDefault::Flag(b)) => Ok(b),
            (None, other) => {
                Err(Error::invalid(owner, format!("parameter `{}` has no flag default ({other})", spec.name), "declare a flag default"))
            }
        }
    }

    /// A declared text or choice: the value set, or `spec`'s default.
    ///
    /// # Errors
    /// [`Error::Invalid`] when the value set is not text, not one of the
    /// choices, or the declaration's default is not text.
    pub fn get_text<'a>(&'a self, owner: &str, spec: &ParamSpec) -> Result<&'a str> {
        match (self.0.get(spec.name), spec.default) {
            (Some(v @ ParamValue::Text(t)), _) => spec.check(owner, v).map(|()| t.as_str()),
            (Some(other), _) => spec.check(owner, other).map(|()| ""),
            (None, ParamDefault::Text(t)) => Ok(t),
            (None, other) => {
                Err(Error::invalid(owner, format!("parameter `{}` has no text default ({other})", spec.name), "declare a text default"))
            }
        }
    }

    /// Rejects parameters not in `known` (catches typos such as `aplha`).
    ///
    /// # Errors
    /// [`Error::Invalid`] naming the unknown parameter.
    pub fn check_known(&self, owner: &str, known: &[&str]) -> Result<()> {
        for k in self.0.keys() {
            if !known.contains(&k.as_str()) {
                return Err(Error::invalid(owner, format!("unknown parameter `{k}`"), format!("known parameters: {}", known.join(", "))));
            }
        }
        Ok(())
    }
}

/// What values a declared parameter takes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamKind {
    /// A number in `min..=max` (either may be infinite); `log`: a slider
    /// for it should be logarithmic (it spans orders of magnitude).
    Number { min: f64, max: f64, log: bool },
    /// A whole number in `min..=max`.
    Integer { min: i64, max: i64 },
    /// `true` or `false`.
    Flag,
    /// One of these words.
    Choice(&'static [&'static str]),
    /// Free text in the plugin's own syntax (e.g. `fit.dmb`'s `bounds`).
    Text,
}

/// A parameter's default.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamDefault {
    Number(f64),
    Flag(bool),
    Text(&'static str),
    /// Worked out from the problem; the text says how.
    Derived(&'static str),
}

impl std::fmt::Display for ParamDefault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Number(x) => write!(f, "{x}"),
            Self::Flag(b) => write!(f, "{b}"),
            Self::Text(t) => write!(f, "\"{t}\""),
            Self::Derived(how) => write!(f, "({how})"),
        }
    }
}

/// One parameter a plugin takes: name, kind, default and a line of doc.
/// Validation, `sketchface plugins --json`, the job-script docs and the
/// monitor's sliders all come from these declarations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamSpec {
    pub name: &'static str,
    pub kind: ParamKind,
    pub default: ParamDefault,
    pub doc: &'static str,
}

impl ParamSpec {
    /// A number in `min..=max`.
    pub const fn number(name: &'static str, default: f64, min: f64, max: f64, doc: &'static str) -> Self {
        Self { name, kind: ParamKind::Number { min, max, log: false }, default: ParamDefault::Number(default), doc }
    }

    /// A number in `min..=max` spanning orders of magnitude.
    pub const fn log_number(name: &'static str, default: f64, min: f64, max: f64, doc: &'static str) -> Self {
        Self { name, kind: ParamKind::Number { min, max, log: true }, default: ParamDefault::Number(default), doc }
    }

    /// A whole number in `min..=max`.
    pub const fn integer(name: &'static str, default: ParamDefault, min: i64, max: i64, doc: &'static str) -> Self {
        Self { name, kind: ParamKind::Integer { min, max }, default, doc }
    }

    /// `true` or `false`.
    pub const fn flag(name: &'static str, default: bool, doc: &'static str) -> Self {
        Self { name, kind: ParamKind::Flag, default: ParamDefault::Flag(default), doc }
    }

    /// One of `choices`.
    pub const fn choice(name: &'static str, default: &'static str, choices: &'static [&'static str], doc: &'static str) -> Self {
        Self { name, kind: ParamKind::Choice(choices), default: ParamDefault::Text(default), doc }
    }

    /// Free text.
    pub const fn text(name: &'static str, default: &'static str, doc: &'static str) -> Self {
        Self { name, kind: ParamKind::Text, default: ParamDefault::Text(default), doc }
    }

    /// What values it takes, in words (`0 to 10`, `cotangent | uniform`).
    pub fn range_text(&self) -> String {
        let num = |x: f64| if x.is_infinite() { if x > 0.0 { "∞".to_owned() } else { "-∞".to_owned() } } else { format!("{x}") };
        match self.kind {
            ParamKind::Number { min, max, .. } => format!("{} to {}", num(min), num(max)),
            ParamKind::Integer { min, max } => format!("{min} to {max} (whole)"),
            ParamKind::Flag => "true | false".into(),
            ParamKind::Choice(c) => c.join(" | "),
            ParamKind::Text => "text".into(),
        }
    }

    /// The declaration as JSON (`sketchface plugins --json`).
    pub fn to_json(&self) -> serde_json::Value {
        let finite = |x: f64| if x.is_finite() { serde_json::json!(x) } else { serde_json::Value::Null };
        let (kind, min, max, choices, log) = match self.kind {
            ParamKind::Number { min, max, log } => ("number", finite(min), finite(max), None, log),
            ParamKind::Integer { min, max } => ("integer", serde_json::json!(min), serde_json::json!(max), None, false),
            ParamKind::Flag => ("flag", serde_json::Value::Null, serde_json::Value::Null, None, false),
            ParamKind::Choice(c) => ("choice", serde_json::Value::Null, serde_json::Value::Null, Some(c), false),
            ParamKind::Text => ("text", serde_json::Value::Null, serde_json::Value::Null, None, false),
        };
        let default = match self.default {
            ParamDefault::Number(x) => serde_json::json!(x),
            ParamDefault::Flag(b) => serde_json::json!(b),
            ParamDefault::Text(t) => serde_json::json!(t),
            ParamDefault::Derived(how) => serde_json::json!({ "derived": how }),
        };
        let mut v = serde_json::json!({ "name": self.name, "kind": kind, "default": default, "doc": self.doc });
        if kind == "number" || kind == "integer" {
            v["min"] = min;
            v["max"] = max;
        }
        if log {
            v["log"] = serde_json::json!(true);
        }
        if let Some(c) = choices {
            v["choices"] = serde_json::json!(c);
        }
        v
    }

    fn check(&self, owner: &str, value: &ParamValue) -> Result<()> {
        let bad = |what: String| {
            Err(Error::invalid(
                owner,
                format!("parameter `{}` is {what}", self.name),
                format!("give `{}` {} ({})", self.name, self.range_text(), self.doc),
            ))
        };
        match (self.kind, value) {
            (ParamKind::Number { min, max, .. }, ParamValue::Number(x)) => {
                if !x.is_finite() || *x < min || *x > max {
                    return bad(format!("{x}"));
                }
            }
            (ParamKind::Integer { min, max }, ParamValue::Number(x)) => {
                if !x.is_finite() || x.fract() != 0.0 || *x < min as f64 || *x > max as f64 {
                    return bad(format!("{x}"));
                }
            }
            (ParamKind::Flag, ParamValue::Bool(_)) | (ParamKind::Text, ParamValue::Text(_)) => {}
            (ParamKind::Choice(c), ParamValue::Text(t)) => {
                if !c.contains(&t.as_str()) {
                    return bad(format!("`{t}`"));
                }
            }
            (_, other) => return bad(describe(other).to_string()),
        }
        Ok(())
    }
}

fn describe(v: &ParamValue) -> String {
    match v {
        ParamValue::Bool(b) => format!("{b}"),
        ParamValue::Number(x) => format!("{x}"),
        ParamValue::Text(t) => format!("\"{t}\""),
    }
}

/// The known name nearest `name` (fewest single-character edits, case
/// ignored), when it is near enough to be a slip for it: a third of its
/// length, at least two.
pub fn nearest<'a>(name: &str, known: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let lower = name.to_lowercase();
    known
        .into_iter()
        .map(|k| (strsim::levenshtein(&lower, &k.to_lowercase()), k))
        .min()
        .filter(|(d, _)| *d <= (name.chars().count() / 3).max(2))
        .map(|(_, k)| k)
}

impl Params {
    /// Checks every parameter against a plugin's declarations: a name it
    /// does not declare is an error naming the nearest it does (a plugin
    /// that declares none takes none), a value of the wrong kind or out of
    /// range names what it takes.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming the plugin (`owner`) and the parameter.
    pub fn validate(&self, owner: &str, specs: &[ParamSpec]) -> Result<()> {
        for (name, value) in &self.0 {
            let Some(spec) = specs.iter().find(|s| s.name == name) else {
                let names: Vec<&str> = specs.iter().map(|s| s.name).collect();
                let fix = match nearest(name, names.iter().copied()) {
                    Some(n) => format!("did you mean `{n}`? {owner} takes: {}", names.join(", ")),
                    None if names.is_empty() => format!("{owner} takes no parameters"),
                    None => format!("{owner} takes: {}", names.join(", ")),
                };
                return Err(Error::invalid(owner, format!("unknown parameter `{name}`"), fix));
            };
            spec.check(owner, value)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPECS: [ParamSpec; 4] = [
        ParamSpec::number("falloff", 0.4, 0.0, 1e6, "reach"),
        ParamSpec::integer("refine", ParamDefault::Number(1.0), 0, 50, "passes"),
        ParamSpec::flag("transforms", true, "implicit transforms"),
        ParamSpec::choice("laplacian", "cotangent", &["cotangent", "uniform"], "weights"),
    ];

    #[test]
    fn declarations_catch_misspellings_kinds_and_ranges() {
        let ok = Params::new().with("falloff", ParamValue::Number(0.5)).with("refine", ParamValue::Number(3.0));
        ok.validate("deform.x", &SPECS).unwrap();
        let e = Params::new().with("falof", ParamValue::Number(1.0)).validate("deform.x", &SPECS).unwrap_err().to_string();
        assert!(e.contains("unknown parameter `falof`") && e.contains("did you mean `falloff`?"), "{e}");
        let e = Params::new().with("zzz", ParamValue::Number(1.0)).validate("deform.x", &SPECS).unwrap_err().to_string();
        assert!(!e.contains("did you mean") && e.contains("falloff, refine"), "{e}");
        let e = Params::new().with("refine", ParamValue::Number(2.5)).validate("deform.x", &SPECS).unwrap_err().to_string();
        assert!(e.contains("`refine` is 2.5") && e.contains("0 to 50 (whole)"), "{e}");
        let e = Params::new().with("falloff", ParamValue::Number(-1.0)).validate("deform.x", &SPECS).unwrap_err().to_string();
        assert!(e.contains("0 to 1000000"), "{e}");
        let e = Params::new().with("laplacian", ParamValue::Text("cot".into())).validate("deform.x", &SPECS).unwrap_err().to_string();
        assert!(e.contains("cotangent | uniform"), "{e}");
        let e = Params::new().with("transforms", ParamValue::Number(1.0)).validate("deform.x", &SPECS).unwrap_err().to_string();
        assert!(e.contains("true | false"), "{e}");
        let e = Params::new().with("a", ParamValue::Number(1.0)).validate("deform.y", &[]).unwrap_err().to_string();
        assert!(e.contains("takes no parameters"), "{e}");
        assert_eq!(nearest("aplha", ["alpha", "beta"]), Some("alpha"));
        assert_eq!(nearest("gamma", ["alpha", "beta"]), None);
    }

    #[test]
    fn values_come_from_the_job_or_else_from_the_declaration_only() {
        let none = Params::new();
        assert_eq!(none.get_number("deform.x", &SPECS[0]).unwrap(), 0.4);
        assert_eq!(none.get_number("deform.x", &SPECS[1]).unwrap(), 1.0);
        assert!(none.get_flag("deform.x", &SPECS[2]).unwrap());
        assert_eq!(none.get_text("deform.x", &SPECS[3]).unwrap(), "cotangent");
        let set = Params::new()
            .with("falloff", ParamValue::Number(2.5))
            .with("refine", ParamValue::Number(7.0))
            .with("transforms", ParamValue::Bool(false))
            .with("laplacian", ParamValue::Text("uniform".into()));
        assert_eq!(set.get_number("deform.x", &SPECS[0]).unwrap(), 2.5);
        assert_eq!(set.get_number("deform.x", &SPECS[1]).unwrap(), 7.0);
        assert!(!set.get_flag("deform.x", &SPECS[2]).unwrap());
        assert_eq!(set.get_text("deform.x", &SPECS[3]).unwrap(), "uniform");
        // A value outside its declaration is refused where it is read, too.
        let bad = Params::new().with("falloff", ParamValue::Number(-1.0)).with("laplacian", ParamValue::Text("cot".into()));
        assert!(bad.get_number("deform.x", &SPECS[0]).unwrap_err().to_string().contains("0 to 1000000"));
        assert!(bad.get_text("deform.x", &SPECS[3]).unwrap_err().to_string().contains("cotangent | uniform"));
        assert!(Params::new().with("transforms", ParamValue::Number(1.0)).get_flag("deform.x", &SPECS[2]).is_err());
        // A derived default is no number until the plugin works it out.
        let derived = ParamSpec::number("spread", 0.0, 0.0, 1.0, "spread");
        let derived = ParamSpec { default: ParamDefault::Derived("from the face size"), ..derived };
        assert_eq!(none.get_derived("x", &derived).unwrap(), None);
        assert!(none.get_number("x", &derived).is_err());
        assert_eq!(Params::new().with("spread", ParamValue::Number(0.5)).get_derived("x", &derived).unwrap(), Some(0.5));
    }
}
