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
