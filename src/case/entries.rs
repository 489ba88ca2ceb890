//! Typed reads of single entries from OpenFOAM's own dictionaries, with
//! errors that name file, line, column and key.
//!
//! OpenFOAM's files carry many entries fbi does not use, so these readers
//! pick the entries they need instead of deserialising whole files.

use std::path::Path;

use crate::foam::{Dict, FoamError, Span, Token};

/// An error about entry `key` of `dict` (at the entry, or at the dictionary
/// when the entry is missing).
pub fn value_error(file: &Path, dict: &Dict, key: &str, msg: impl Into<String>) -> FoamError {
    let span = dict.get(key).map(|e| e.span).unwrap_or(dict.span);
    at(file, span, key, msg)
}

/// An error at a given place.
pub fn at(file: &Path, span: Span, key: &str, msg: impl Into<String>) -> FoamError {
    FoamError::at(file, span, key, msg)
}

/// The error for a missing entry `key`: at the entry of `dict` whose
/// name is close to `key` with a did-you-mean (`deltaTT` for `deltaT`),
/// else at the dictionary.
pub fn missing(file: &Path, dict: &Dict, key: &str) -> FoamError {
    let close = dict
        .keys()
        .into_iter()
        .filter(|k| *k != key && !k.is_empty())
        .map(|k| (crate::foam::de::edit_distance(k, key), k))
        .filter(|(d, _)| *d <= (key.chars().count() / 3).max(2))
        .min();
    match close.and_then(|(_, k)| dict.get(k).map(|e| (k, e.span))) {
        Some((k, span)) => at(file, span, key, format!("missing entry; found '{k}': did you mean '{key}'?")),
        None => value_error(file, dict, key, "missing entry"),
    }
}

/// The single token of a primitive entry.
pub fn single<'a>(file: &Path, dict: &'a Dict, key: &str) -> Result<&'a Token, FoamError> {
    let toks = dict.tokens(key).ok_or_else(|| {
        if dict.get(key).is_some() {
            value_error(file, dict, key, "expected a value, found a dictionary")
        } else {
            missing(file, dict, key)
        }
    })?;
    match toks {
        [t] => Ok(&t.token),
        [] => Err(value_error(file, dict, key, "expected a value, found nothing")),
        [_, second, ..] => Err(at(file, second.span, key, format!("expected one value, found also {}", second.token.describe()))),
    }
}

/// A scalar entry.
pub fn scalar(file: &Path, dict: &Dict, key: &str) -> Result<f64, FoamError> {
    let t = single(file, dict, key)?;
    t.as_f64().ok_or_else(|| value_error(file, dict, key, format!("expected a number, found {}", t.describe())))
}

/// A scalar entry that may be absent.
pub fn scalar_or(file: &Path, dict: &Dict, key: &str, default: f64) -> Result<f64, FoamError> {
    if dict.get(key).is_none() {
        return Ok(default);
    }
    scalar(file, dict, key)
}

/// A positive finite scalar.
pub fn positive(file: &Path, dict: &Dict, key: &str) -> Result<f64, FoamError> {
    let x = scalar(file, dict, key)?;
    if !(x > 0.0 && x.is_finite()) {
        return Err(value_error(file, dict, key, format!("must be positive, found {x}")));
    }
    Ok(x)
}

/// An OpenFOAM `Switch` (yes/no, on/off, true/false, y/n, none), or
/// `default` when the entry is absent.
pub fn switch_or(file: &Path, dict: &Dict, key: &str, default: bool) -> Result<bool, FoamError> {
    if dict.get(key).is_none() {
        return Ok(default);
    }
    let t = single(file, dict, key)?;
    t.as_word()
        .and_then(crate::foam::truth)
        .ok_or_else(|| value_error(file, dict, key, format!("expected yes or no, found {}", t.describe())))
}

/// A word entry.
pub fn word<'a>(file: &Path, dict: &'a Dict, key: &str) -> Result<&'a str, FoamError> {
    let t = single(file, dict, key)?;
    t.as_word().ok_or_else(|| value_error(file, dict, key, format!("expected a word, found {}", t.describe())))
}

/// A scalar that may be written with a dimension set (`nu [0 2 -1 0 0 0 0] 0.01;`
/// or `nu 0.01;`); the dimensions are not checked.
pub fn dimensioned_scalar(file: &Path, dict: &Dict, key: &str) -> Result<f64, FoamError> {
    let toks = dict.tokens(key).ok_or_else(|| missing(file, dict, key))?;
    let numbers: Vec<f64> = toks
        .iter()
        .filter(|t| !matches!(t.token, Token::Bracket(_)) && t.token.as_word() != Some(key))
        .filter_map(|t| t.token.as_f64())
        .collect();
    match numbers.as_slice() {
        [x] => Ok(*x),
        _ => Err(value_error(file, dict, key, "expected [dimensions] value or a single number")),
    }
}

/// Reads a dictionary file under the case, naming the file in errors.
pub fn read_dict(path: &Path) -> Result<Dict, FoamError> {
    Ok(crate::foam::read_file(path)?.body)
}
