//! A serde `Deserializer` over the dictionary AST, so configuration structs
//! derive `Deserialize` and read from OpenFOAM dictionaries.
//!
//! Mapping:
//!
//! | Rust | dictionary |
//! |---|---|
//! | struct, map | sub-dictionary `key { ... }` (also a list of `name { ... }` pairs for maps) |
//! | `f64`, `f32` | a number; also OpenFOAM's dimensioned form `nu [0 2 -1 0 0 0 0] 1e-6;` or `nu nu [..] 1e-6;` |
//! | integers | an integer literal (`1.0` is refused) |
//! | `bool` | `on/off`, `true/false`, `yes/no`, `y/n`, `none`, `0/1` |
//! | `String` | a word or quoted string; several tokens join with spaces (`Gauss linear`) |
//! | `Vec`, arrays, tuples | `( ... )` (also `[ ... ]` and numeric lists); `[f64; 3]` from `(x y z)` |
//! | `Option` | missing key -> `None`; `key;` (no value) -> `None` |
//! | unit enum variant | a word: `solver PCG;` |
//! | enum with data (externally tagged) | `model { elastic { E 1e9; } }` (one entry named after the variant) or `model elastic { E 1e9; };` / `shape circle 0.5;` (the variant word, then its value) |
//! | internally tagged enum `#[serde(tag = "type")]` | OpenFOAM's run-time selection: `{ type fixedValue; value 1; }`. Serde buffers these, so inside them bools must be `true`/`false` and errors point at the enclosing dictionary. |
//!
//! Errors carry file:line:col of the innermost token and the key path
//! (`beams/fibre/material/E: expected a number, found word 'abc'`); unknown
//! keywords under `deny_unknown_fields` get an edit-distance hint.

use std::fmt;
use std::path::Path;

use serde::de::{self, DeserializeOwned, DeserializeSeed, IntoDeserializer, Visitor};

use super::dict::{pattern_of, Dict, NumList, NumShape, Span, Tok, Token, Value};
use super::error::FoamError;

/// Deserializes a dictionary (a file body or a sub-dictionary) into `T`.
pub fn from_dict<T: DeserializeOwned>(dict: &Dict, file: &Path) -> Result<T, FoamError> {
    T::deserialize(DictDe { dict }).map_err(|e| e.into_foam(file, &[]))
}

/// Deserializes the sub-dictionary (or any entry) at a slash-separated key
/// path (`"beams/fibre"`) of `dict`; errors name the full path.
pub fn from_sub_dict<T: DeserializeOwned>(
    dict: &Dict,
    file: &Path,
    key_path: &str,
) -> Result<T, FoamError> {
    let parts: Vec<&str> = key_path.split('/').filter(|p| !p.is_empty()).collect();
    let mut cur = dict;
    let mut span = dict.span;
    for (i, part) in parts.iter().enumerate() {
        let Some(e) = cur.get(part) else {
            let err = DeError::new(format!("missing keyword '{part}'")).at(span);
            return Err(err.into_foam(file, &parts[..i]));
        };
        span = e.span;
        if i + 1 == parts.len() {
            return T::deserialize(ValueDe {
                value: &e.value,
                span,
            })
            .map_err(|err| err.into_foam(file, &parts));
        }
        match &e.value {
            Value::Dict(d) => cur = d,
            Value::Tokens(_) => {
                let err = DeError::new("expected a dictionary".to_string()).at(span);
                return Err(err.into_foam(file, &parts[..=i]));
            }
        }
    }
    from_dict(cur, file)
}

/// The deserializer's error: a message, the innermost place, and the key
/// path collected (innermost first) while the error travels outwards.
#[derive(Debug, Clone, PartialEq)]
pub struct DeError {
    msg: String,
    span: Option<Span>,
    path: Vec<String>,
}

impl DeError {
    fn new(msg: String) -> Self {
        DeError {
            msg,
            span: None,
            path: Vec::new(),
        }
    }

    /// Sets the place if no inner place is known yet.
    fn at(mut self, span: Span) -> Self {
        if self.span.is_none() && span != Span::default() {
            self.span = Some(span);
        }
        self
    }

    fn under(mut self, key: &str) -> Self {
        self.path.push(key.to_string());
        self
    }

    fn into_foam(self, file: &Path, prefix: &[&str]) -> FoamError {
        let mut parts: Vec<String> = prefix.iter().map(|s| s.to_string()).collect();
        parts.extend(self.path.into_iter().rev());
        let key = if parts.is_empty() {
            "(top level)".to_string()
        } else {
            parts.join("/")
        };
        let span = self.span.unwrap_or_default();
        FoamError::Value {
            file: file.to_path_buf(),
            line: span.line,
            col: span.col,
            key,
            msg: self.msg,
        }
    }
}

impl fmt::Display for DeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.msg)
    }
}

impl std::error::Error for DeError {}

impl de::Error for DeError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        DeError::new(msg.to_string())
    }

    fn unknown_field(field: &str, expected: &'static [&'static str]) -> Self {
        DeError::new(format!(
            "unknown keyword '{field}'{}",
            hint(field, expected)
        ))
    }

    fn unknown_variant(variant: &str, expected: &'static [&'static str]) -> Self {
        DeError::new(format!(
            "unknown choice '{variant}'{}",
            hint(variant, expected)
        ))
    }

    fn missing_field(field: &'static str) -> Self {
        DeError::new(format!("missing keyword '{field}'"))
    }
}

/// "; did you mean 'x'?" for a close name, else the list of known names.
fn hint(name: &str, expected: &[&str]) -> String {
    if expected.is_empty() {
        return "; no keywords are allowed here".into();
    }
    let best = expected.iter().map(|e| (edit_distance(name, e), *e)).min();
    match best {
        Some((d, e)) if d <= (name.chars().count() / 3).max(2) => format!("; did you mean '{e}'?"),
        _ => format!("; expected one of: {}", expected.join(", ")),
    }
}

/// Levenshtein distance.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, &cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

type R<T> = Result<T, DeError>;

fn unquote(key: &str) -> &str {
    pattern_of(key).unwrap_or(key)
}

fn truth(w: &str) -> Option<bool> {
    match w {
        "on" | "true" | "yes" | "y" | "t" => Some(true),
        "off" | "false" | "no" | "n" | "f" | "none" => Some(false),
        _ => None,
    }
}

// ----- dictionaries ------------------------------------------------------

#[derive(Clone, Copy)]
struct DictDe<'a> {
    dict: &'a Dict,
}

struct DictAccess<'a> {
    entries: std::vec::IntoIter<&'a super::dict::Entry>,
    current: Option<&'a super::dict::Entry>,
}

impl<'a> DictAccess<'a> {
    /// The entries in file order, or with the entry `first` (a tag) moved to the front.
    fn new(dict: &'a Dict, first: Option<&str>) -> Self {
        let mut order: Vec<&super::dict::Entry> = dict.entries.iter().collect();
        if let Some(k) = first.and_then(|t| order.iter().position(|e| unquote(&e.key) == t)) {
            let e = order.remove(k);
            order.insert(0, e);
        }
        DictAccess {
            entries: order.into_iter(),
            current: None,
        }
    }
}

impl<'de> de::MapAccess<'de> for DictAccess<'de> {
    type Error = DeError;

    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> R<Option<K::Value>> {
        let Some(e) = self.entries.next() else {
            return Ok(None);
        };
        self.current = Some(e);
        let key = unquote(&e.key);
        seed.deserialize(KeyDe { key })
            .map(Some)
            .map_err(|err| err.at(e.span).under(key))
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> R<V::Value> {
        let Some(e) = self.current else {
            return Err(DeError::new("value without a key".into()));
        };
        seed.deserialize(ValueDe {
            value: &e.value,
            span: e.span,
        })
        .map_err(|err| err.at(e.span).under(unquote(&e.key)))
    }
}

impl<'de> de::Deserializer<'de> for DictDe<'de> {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        let span = self.dict.span;
        v.visit_map(DictAccess::new(self.dict, None))
            .map_err(|e| e.at(span))
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        fields: &'static [&'static str],
        v: V,
    ) -> R<V::Value> {
        // A tagged choice ([`deserialize_tagged`]) reads its tag first.
        let first = (name == TAGGED).then(|| fields.first().copied()).flatten();
        let span = self.dict.span;
        v.visit_map(DictAccess::new(self.dict, first))
            .map_err(|e| e.at(span))
    }

    fn deserialize_option<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        v.visit_some(self)
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(self, _: &'static str, v: V) -> R<V::Value> {
        v.visit_newtype_struct(self)
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _: &'static str,
        _: &'static [&'static str],
        v: V,
    ) -> R<V::Value> {
        match self.dict.entries.as_slice() {
            [e] => v
                .visit_enum(EnumDe { variant: unquote(&e.key), content: Content::Value(&e.value, e.span), span: e.span })
                .map_err(|err| err.at(e.span)),
            _ => Err(DeError::new(format!(
                "expected a choice: a dictionary with exactly one entry named after it, found {} entries",
                self.dict.entries.len()
            ))
            .at(self.dict.span)),
        }
    }

    fn deserialize_ignored_any<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        v.visit_unit()
    }

    fn deserialize_seq<V: Visitor<'de>>(self, _: V) -> R<V::Value> {
        Err(DeError::new("expected a list, found a dictionary".into()).at(self.dict.span))
    }

    fn deserialize_f64<V: Visitor<'de>>(self, _: V) -> R<V::Value> {
        Err(DeError::new("expected a number, found a dictionary".into()).at(self.dict.span))
    }

    fn deserialize_str<V: Visitor<'de>>(self, _: V) -> R<V::Value> {
        Err(DeError::new("expected a word, found a dictionary".into()).at(self.dict.span))
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 char string
        bytes byte_buf unit unit_struct tuple tuple_struct map identifier
    }
}

/// A key as an identifier or string.
struct KeyDe<'a> {
    key: &'a str,
}

impl<'de> de::Deserializer<'de> for KeyDe<'de> {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        v.visit_borrowed_str(self.key)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
        bytes byte_buf option unit unit_struct newtype_struct seq tuple
        tuple_struct map struct enum identifier ignored_any
    }
}

// ----- entry values --------------------------------------------------------

/// The value of an entry: a dictionary or a token stream.
struct ValueDe<'a> {
    value: &'a Value,
    span: Span,
}

impl<'a> ValueDe<'a> {
    fn toks(&self) -> Option<&'a [Tok]> {
        match self.value {
            Value::Tokens(t) => Some(t),
            Value::Dict(_) => None,
        }
    }

    /// A single token, or an error describing what is there instead.
    fn single(&self, what: &str) -> R<&'a Tok> {
        match self.value {
            Value::Dict(_) => {
                Err(DeError::new(format!("expected {what}, found a dictionary")).at(self.span))
            }
            Value::Tokens(t) => match t.as_slice() {
                [one] => Ok(one),
                [] => Err(
                    DeError::new(format!("expected {what}, found nothing before ';'"))
                        .at(self.span),
                ),
                many => {
                    let lines =
                        many.first().map(|t| t.span.line) != many.last().map(|t| t.span.line);
                    let extra = if lines {
                        format!(
                            " (spanning lines {}-{}: is a ';' missing after '{}'?)",
                            many[0].span.line,
                            many[many.len() - 1].span.line,
                            short(&many[0].token)
                        )
                    } else {
                        String::new()
                    };
                    Err(DeError::new(format!(
                        "expected {what}, found {} tokens{extra}",
                        many.len()
                    ))
                    .at(many[0].span))
                }
            },
        }
    }

    /// OpenFOAM's dimensioned form `[name] [dims] value` reduced to the value.
    fn number_tok(&self) -> R<&'a Tok> {
        if let Some(t) = self.toks() {
            let mut rest = t;
            if let [Tok {
                token: Token::Word(_),
                ..
            }, tail @ ..] = rest
            {
                if tail.len() >= 2 {
                    rest = tail;
                }
            }
            if let [Tok {
                token: Token::Bracket(_),
                ..
            }, n] = rest
            {
                return Ok(n);
            }
        }
        self.single("a number")
    }
}

fn short(t: &Token) -> String {
    match t {
        Token::Word(w) | Token::Str(w) => w.clone(),
        Token::Int(i) => i.to_string(),
        Token::Float(x) => x.to_string(),
        other => other.describe(),
    }
}

macro_rules! value_single {
    ($($m:ident => $what:expr),* $(,)?) => {$(
        fn $m<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
            let t = self.single($what)?;
            TokDe { tok: &t.token, span: t.span }.$m(v)
        }
    )*};
}

macro_rules! value_number {
    ($($m:ident),* $(,)?) => {$(
        fn $m<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
            let t = self.number_tok()?;
            TokDe { tok: &t.token, span: t.span }.$m(v)
        }
    )*};
}

impl<'de> de::Deserializer<'de> for ValueDe<'de> {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        match self.value {
            Value::Dict(d) => DictDe { dict: d }.deserialize_any(v),
            Value::Tokens(t) => match t.as_slice() {
                [one] => TokDe {
                    tok: &one.token,
                    span: one.span,
                }
                .deserialize_any(v),
                [] => v.visit_unit(),
                many => v.visit_seq(TokSeq {
                    toks: many,
                    i: 0,
                    span: self.span,
                }),
            },
        }
    }

    value_number!(
        deserialize_f64,
        deserialize_f32,
        deserialize_i8,
        deserialize_i16,
        deserialize_i32,
        deserialize_i64,
        deserialize_i128,
        deserialize_u8,
        deserialize_u16,
        deserialize_u32,
        deserialize_u64,
        deserialize_u128
    );

    value_single!(deserialize_bool => "on/off", deserialize_char => "a character",
        deserialize_bytes => "bytes", deserialize_byte_buf => "bytes", deserialize_identifier => "a word");

    fn deserialize_str<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        self.deserialize_string(v)
    }

    fn deserialize_string<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        match self.toks() {
            Some(t)
                if t.len() > 1
                    && t.iter().all(|t| {
                        matches!(
                            t.token,
                            Token::Word(_) | Token::Str(_) | Token::Int(_) | Token::Float(_)
                        )
                    }) =>
            {
                let s: Vec<String> = t.iter().map(|t| short(&t.token)).collect();
                v.visit_string(s.join(" "))
                    .map_err(|e: DeError| e.at(self.span))
            }
            _ => {
                let t = self.single("a word")?;
                TokDe {
                    tok: &t.token,
                    span: t.span,
                }
                .deserialize_string(v)
            }
        }
    }

    fn deserialize_option<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        match self.toks() {
            Some([]) => v.visit_none(),
            _ => v.visit_some(self),
        }
    }

    fn deserialize_unit<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        match self.toks() {
            Some([]) => v.visit_unit(),
            _ => Err(DeError::new("expected no value".into()).at(self.span)),
        }
    }

    fn deserialize_unit_struct<V: Visitor<'de>>(self, _: &'static str, v: V) -> R<V::Value> {
        self.deserialize_unit(v)
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(self, _: &'static str, v: V) -> R<V::Value> {
        v.visit_newtype_struct(self)
    }

    fn deserialize_seq<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        // `List<T> N(...)`: the type word only announces the list.
        let toks = match self.toks() {
            Some(
                [Tok {
                    token: Token::Word(w),
                    ..
                }, list],
            ) if super::dict::is_list_word(w) => Some(std::slice::from_ref(list)),
            t => t,
        };
        match toks {
            Some([one]) => TokDe {
                tok: &one.token,
                span: one.span,
            }
            .deserialize_seq(v),
            Some(many) => v
                .visit_seq(TokSeq {
                    toks: many,
                    i: 0,
                    span: self.span,
                })
                .map_err(|e: DeError| e.at(self.span)),
            None => Err(DeError::new("expected a list, found a dictionary".into()).at(self.span)),
        }
    }

    fn deserialize_tuple<V: Visitor<'de>>(self, len: usize, v: V) -> R<V::Value> {
        match self.toks() {
            Some(
                [Tok {
                    token: Token::Word(w),
                    ..
                }, one],
            ) if super::dict::is_list_word(w) => TokDe {
                tok: &one.token,
                span: one.span,
            }
            .deserialize_tuple(len, v),
            Some([one]) => TokDe {
                tok: &one.token,
                span: one.span,
            }
            .deserialize_tuple(len, v),
            Some(many) if !many.is_empty() && count_elements(many) != len => {
                Err(wrong_length(len, count_elements(many)).at(self.span))
            }
            _ => self.deserialize_seq(v),
        }
    }

    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        _: usize,
        v: V,
    ) -> R<V::Value> {
        self.deserialize_seq(v)
    }

    fn deserialize_map<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        match self.value {
            Value::Dict(d) => DictDe { dict: d }.deserialize_map(v),
            Value::Tokens(_) => {
                let t = self.single("a dictionary")?;
                TokDe {
                    tok: &t.token,
                    span: t.span,
                }
                .deserialize_map(v)
            }
        }
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        fields: &'static [&'static str],
        v: V,
    ) -> R<V::Value> {
        match self.value {
            Value::Dict(d) => DictDe { dict: d }.deserialize_struct(name, fields, v),
            Value::Tokens(_) => {
                let t = self.single("a dictionary")?;
                match &t.token {
                    Token::Dict(d) => DictDe { dict: d }
                        .deserialize_struct(name, fields, v)
                        .map_err(|e| e.at(t.span)),
                    tok => TokDe { tok, span: t.span }.deserialize_map(v),
                }
            }
        }
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        name: &'static str,
        variants: &'static [&'static str],
        v: V,
    ) -> R<V::Value> {
        match self.value {
            Value::Dict(d) => DictDe { dict: d }.deserialize_enum(name, variants, v),
            Value::Tokens(t) => match t.as_slice() {
                [one] => TokDe {
                    tok: &one.token,
                    span: one.span,
                }
                .deserialize_enum(name, variants, v),
                [Tok {
                    token: Token::Word(w),
                    span,
                }, rest @ ..]
                    if !rest.is_empty() =>
                {
                    let content = match rest {
                        [one] => Content::Tok(one),
                        many => Content::Toks(many, *span),
                    };
                    v.visit_enum(EnumDe {
                        variant: w,
                        content,
                        span: *span,
                    })
                    .map_err(|e| e.at(*span))
                }
                _ => Err(DeError::new("expected a choice (a word)".into()).at(self.span)),
            },
        }
    }

    fn deserialize_ignored_any<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        v.visit_unit()
    }
}

// ----- single tokens -----------------------------------------------------

struct TokDe<'a> {
    tok: &'a Token,
    span: Span,
}

impl TokDe<'_> {
    fn wrong(&self, what: &str) -> DeError {
        let found = match self.tok {
            Token::Var(v) => format!("unresolved variable '${v}'"),
            other => other.describe(),
        };
        DeError::new(format!("expected {what}, found {found}")).at(self.span)
    }
}

impl<'de> de::Deserializer<'de> for TokDe<'de> {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        let span = self.span;
        match self.tok {
            Token::Int(i) => v.visit_i64(*i),
            Token::Float(x) => v.visit_f64(*x),
            Token::Word(w) if w == "true" => v.visit_bool(true),
            Token::Word(w) if w == "false" => v.visit_bool(false),
            Token::Word(w) | Token::Str(w) => v.visit_borrowed_str(w),
            Token::List(l) | Token::Bracket(l) => v.visit_seq(TokSeq {
                toks: l,
                i: 0,
                span,
            }),
            Token::Numeric(n) => v.visit_seq(NumSeq {
                list: n,
                i: 0,
                span,
            }),
            Token::Dict(d) => DictDe { dict: d }.deserialize_any(v),
            _ => Err(self.wrong("a value")),
        }
        .map_err(|e| e.at(span))
    }

    fn deserialize_bool<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        let b = match self.tok {
            Token::Word(w) | Token::Str(w) => truth(w),
            Token::Int(0) => Some(false),
            Token::Int(1) => Some(true),
            _ => None,
        };
        match b {
            Some(b) => v.visit_bool(b).map_err(|e: DeError| e.at(self.span)),
            None => Err(self.wrong("on/off, true/false or yes/no")),
        }
    }

    fn deserialize_i64<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        match self.tok {
            Token::Int(i) => v.visit_i64(*i).map_err(|e: DeError| e.at(self.span)),
            _ => Err(self.wrong("an integer")),
        }
    }

    fn deserialize_u64<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        match self.tok {
            Token::Int(i) if *i >= 0 => {
                v.visit_u64(*i as u64).map_err(|e: DeError| e.at(self.span))
            }
            Token::Int(_) => Err(self.wrong("a non-negative integer")),
            _ => Err(self.wrong("an integer")),
        }
    }

    fn deserialize_f64<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        match self.tok.as_f64() {
            Some(x) => v.visit_f64(x).map_err(|e: DeError| e.at(self.span)),
            None => Err(self.wrong("a number")),
        }
    }

    fn deserialize_f32<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        self.deserialize_f64(v)
    }

    fn deserialize_i8<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        self.deserialize_i64(v)
    }
    fn deserialize_i16<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        self.deserialize_i64(v)
    }
    fn deserialize_i32<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        self.deserialize_i64(v)
    }
    fn deserialize_i128<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        self.deserialize_i64(v)
    }
    fn deserialize_u8<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        self.deserialize_u64(v)
    }
    fn deserialize_u16<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        self.deserialize_u64(v)
    }
    fn deserialize_u32<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        self.deserialize_u64(v)
    }
    fn deserialize_u128<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        self.deserialize_u64(v)
    }

    fn deserialize_char<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        match self.tok {
            Token::Word(w) | Token::Str(w) if w.chars().count() == 1 => v
                .visit_char(w.chars().next().unwrap_or(' '))
                .map_err(|e: DeError| e.at(self.span)),
            _ => Err(self.wrong("a single character")),
        }
    }

    fn deserialize_str<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        match self.tok {
            Token::Word(w) | Token::Str(w) => v.visit_borrowed_str(w),
            Token::Int(i) => v.visit_string(i.to_string()),
            Token::Float(x) => v.visit_string(x.to_string()),
            _ => Err(self.wrong("a word")),
        }
        .map_err(|e: DeError| e.at(self.span))
    }

    fn deserialize_string<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        self.deserialize_str(v)
    }

    fn deserialize_identifier<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        self.deserialize_str(v)
    }

    fn deserialize_bytes<V: Visitor<'de>>(self, _: V) -> R<V::Value> {
        Err(self.wrong("bytes"))
    }

    fn deserialize_byte_buf<V: Visitor<'de>>(self, _: V) -> R<V::Value> {
        Err(self.wrong("bytes"))
    }

    fn deserialize_option<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        v.visit_some(self)
    }

    fn deserialize_unit<V: Visitor<'de>>(self, _: V) -> R<V::Value> {
        Err(self.wrong("no value"))
    }

    fn deserialize_unit_struct<V: Visitor<'de>>(self, _: &'static str, v: V) -> R<V::Value> {
        self.deserialize_unit(v)
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(self, _: &'static str, v: V) -> R<V::Value> {
        v.visit_newtype_struct(self)
    }

    fn deserialize_seq<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        let span = self.span;
        match self.tok {
            Token::List(l) | Token::Bracket(l) => v.visit_seq(TokSeq {
                toks: l,
                i: 0,
                span,
            }),
            Token::Numeric(n) => v.visit_seq(NumSeq {
                list: n,
                i: 0,
                span,
            }),
            _ => Err(self.wrong("a list")),
        }
        .map_err(|e| e.at(span))
    }

    fn deserialize_tuple<V: Visitor<'de>>(self, len: usize, v: V) -> R<V::Value> {
        // A fixed-size list (`[f64; 3]` from `(x y z)`) of the wrong length
        // says so in the file's terms, not serde's ("an array of length 3").
        let n = match self.tok {
            Token::List(l) | Token::Bracket(l) => Some(count_elements(l)),
            Token::Numeric(n) => Some(n.len()),
            _ => None,
        };
        match n {
            Some(n) if n != len => Err(wrong_length(len, n).at(self.span)),
            _ => self.deserialize_seq(v),
        }
    }

    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        _: usize,
        v: V,
    ) -> R<V::Value> {
        self.deserialize_seq(v)
    }

    fn deserialize_map<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        let span = self.span;
        match self.tok {
            Token::Dict(d) => DictDe { dict: d }.deserialize_map(v),
            Token::List(l) => v.visit_map(PairMap { toks: l, i: 0 }),
            _ => Err(self.wrong("a dictionary")),
        }
        .map_err(|e| e.at(span))
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        fields: &'static [&'static str],
        v: V,
    ) -> R<V::Value> {
        let span = self.span;
        match self.tok {
            Token::Dict(d) => DictDe { dict: d }.deserialize_struct(name, fields, v),
            Token::List(l) => v.visit_seq(TokSeq {
                toks: l,
                i: 0,
                span,
            }),
            _ => Err(self.wrong("a dictionary")),
        }
        .map_err(|e| e.at(span))
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        name: &'static str,
        variants: &'static [&'static str],
        v: V,
    ) -> R<V::Value> {
        let span = self.span;
        match self.tok {
            Token::Word(w) | Token::Str(w) => v
                .visit_enum(IntoDeserializer::<DeError>::into_deserializer(w.as_str()))
                .map_err(|e: DeError| e.at(span)),
            Token::Dict(d) => DictDe { dict: d }.deserialize_enum(name, variants, v),
            _ => Err(self.wrong("a choice (a word)")),
        }
    }

    fn deserialize_ignored_any<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        v.visit_unit()
    }
}

// ----- entry paths of syntax errors -----------------------------------------

/// The key path of the entry at `line:col` of a dictionary text
/// (`beams/fibre/geometry/start`), from a light scan of the text up to
/// there: comments, strings, braces, parentheses and the first word of
/// every entry. For syntax errors, which the parser reports before any
/// dictionary exists. `None` at the top level outside every entry.
pub fn entry_path_at(text: &[u8], line: u32, col: u32) -> Option<String> {
    // Levels of braces: (key of the dictionary, parentheses open inside
    // it, whether it is an element of a list: then the key is the list's).
    let mut levels: Vec<(Option<String>, usize, bool)> = vec![(None, 0, false)];
    let mut key: Option<String> = None;
    let mut expect_key = true;
    let (mut l, mut c) = (1u32, 1u32);
    let mut i = 0;
    let at_or_past = |l: u32, c: u32| l > line || (l == line && c >= col);
    let step = |i: &mut usize, l: &mut u32, c: &mut u32| {
        if text[*i] == b'\n' {
            *l += 1;
            *c = 1;
        } else {
            *c += 1;
        }
        *i += 1;
    };
    while i < text.len() && !at_or_past(l, c) {
        let b = text[i];
        let next = text.get(i + 1).copied();
        match b {
            b'/' if next == Some(b'/') => {
                while i < text.len() && text[i] != b'\n' {
                    step(&mut i, &mut l, &mut c);
                }
            }
            b'/' if next == Some(b'*') => {
                step(&mut i, &mut l, &mut c);
                step(&mut i, &mut l, &mut c);
                while i < text.len() && !(text[i] == b'*' && text.get(i + 1) == Some(&b'/')) {
                    step(&mut i, &mut l, &mut c);
                }
                if i < text.len() {
                    step(&mut i, &mut l, &mut c);
                    step(&mut i, &mut l, &mut c);
                }
            }
            b'"' => {
                let start = i + 1;
                step(&mut i, &mut l, &mut c);
                while i < text.len() && text[i] != b'"' {
                    if text[i] == b'\\' && i + 1 < text.len() {
                        step(&mut i, &mut l, &mut c);
                    }
                    step(&mut i, &mut l, &mut c);
                }
                let word = String::from_utf8_lossy(&text[start..i.min(text.len())]).to_string();
                if i < text.len() {
                    step(&mut i, &mut l, &mut c);
                }
                if expect_key && levels.last().is_some_and(|v| v.1 == 0) {
                    key = Some(word);
                    expect_key = false;
                }
            }
            b'#' if expect_key => {
                // A directive line (#include ...): not an entry.
                while i < text.len() && text[i] != b'\n' {
                    step(&mut i, &mut l, &mut c);
                }
            }
            b'{' => {
                let inside_list = levels.last().is_some_and(|v| v.1 > 0);
                levels.push((key.take(), 0, inside_list));
                expect_key = true;
                step(&mut i, &mut l, &mut c);
            }
            b'}' => {
                key = None;
                if levels.len() > 1 {
                    if let Some((k, _, true)) = levels.pop() {
                        key = k;
                    }
                }
                expect_key = levels.last().is_some_and(|v| v.1 == 0);
                step(&mut i, &mut l, &mut c);
            }
            b'(' | b'[' => {
                if let Some(v) = levels.last_mut() {
                    v.1 += 1;
                }
                expect_key = false;
                step(&mut i, &mut l, &mut c);
            }
            b')' | b']' => {
                if let Some(v) = levels.last_mut() {
                    v.1 = v.1.saturating_sub(1);
                }
                step(&mut i, &mut l, &mut c);
            }
            b';' => {
                if levels.last().is_some_and(|v| v.1 == 0) {
                    key = None;
                    expect_key = true;
                }
                step(&mut i, &mut l, &mut c);
            }
            b if b.is_ascii_whitespace() => step(&mut i, &mut l, &mut c),
            _ => {
                let start = i;
                while i < text.len()
                    && !text[i].is_ascii_whitespace()
                    && !matches!(
                        text[i],
                        b'{' | b'}' | b'(' | b')' | b'[' | b']' | b';' | b'"'
                    )
                    && !at_or_past(l, c)
                {
                    if text[i] == b'/' && matches!(text.get(i + 1), Some(b'/' | b'*')) {
                        break;
                    }
                    step(&mut i, &mut l, &mut c);
                }
                if i == start {
                    step(&mut i, &mut l, &mut c);
                    continue;
                }
                if expect_key && levels.last().is_some_and(|v| v.1 == 0) {
                    key = Some(String::from_utf8_lossy(&text[start..i]).to_string());
                    expect_key = false;
                }
            }
        }
    }
    let parts: Vec<String> = levels.into_iter().filter_map(|v| v.0).chain(key).collect();
    (!parts.is_empty()).then(|| parts.join("/"))
}

/// A syntax error of `file` (whose text is `text`) with the key path of
/// its place put before the message (`beams/fibre/geometry/start: ...`).
pub fn with_entry_path(e: FoamError, text: &[u8]) -> FoamError {
    match e {
        FoamError::Syntax {
            file,
            line,
            col,
            msg,
        } => {
            let msg = match entry_path_at(text, line, col) {
                Some(p) if !msg.starts_with(&p) => format!("{p}: {msg}"),
                _ => msg,
            };
            FoamError::Syntax {
                file,
                line,
                col,
                msg,
            }
        }
        other => other,
    }
}

// ----- tagged choices ----------------------------------------------------

/// The struct name by which [`deserialize_tagged`] asks this deserializer
/// to hand out the tag entry first.
pub const TAGGED: &str = "$fbi::foam::tagged";

/// An enum read in OpenFOAM's run-time selection form `{ type line; start
/// (0 0 0); ... }` with the tag read first and the variant's fields read
/// from the same dictionary, so that their errors keep file, line and key
/// path (`beams/fibre/geometry/end: ...`), which serde's internally tagged
/// enums lose (they buffer the dictionary before reading the tag).
///
/// Derive `Deserialize` on the enum in the *externally* tagged form with
/// `#[serde(remote = "Self")]` (so the derived code becomes the inherent
/// `Self::deserialize` that [`Tagged::variant`] calls) and implement the
/// trait `Deserialize` with [`deserialize_tagged`]:
///
/// ```ignore
/// #[derive(Deserialize)]
/// #[serde(remote = "Self", rename_all = "camelCase", deny_unknown_fields)]
/// enum Shape { Circle { radius: f64 }, Point }
/// impl Tagged for Shape {
///     const VARIANTS: &'static [&'static str] = &["circle", "point"];
///     fn variant<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> { Shape::deserialize(d) }
/// }
/// impl<'de> Deserialize<'de> for Shape {
///     fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> { deserialize_tagged(d) }
/// }
/// ```
///
/// Other formats (JSON) work too: when the tag is not the first key, the
/// entries are buffered (as `serde_json::Value`) until it is found.
pub trait Tagged: Sized {
    /// The tag's key. Default `type`.
    const TAG: &'static str = "type";
    /// The tag values, as spelt in the input.
    const VARIANTS: &'static [&'static str];
    /// Reads the variant from an externally tagged form (`deserialize_enum`).
    fn variant<'de, D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error>;
}

/// [`Deserialize`](serde::Deserialize) of a [`Tagged`] enum.
pub fn deserialize_tagged<'de, D: de::Deserializer<'de>, T: Tagged>(d: D) -> Result<T, D::Error> {
    struct V<T>(std::marker::PhantomData<T>);
    impl<'de, T: Tagged> Visitor<'de> for V<T> {
        type Value = T;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            write!(
                f,
                "a dictionary with '{}' one of {}",
                T::TAG,
                T::VARIANTS.join(", ")
            )
        }
        fn visit_map<M: de::MapAccess<'de>>(self, mut map: M) -> Result<T, M::Error> {
            let Some(first) = map.next_key::<String>()? else {
                return Err(de::Error::missing_field(T::TAG));
            };
            if first == T::TAG {
                let tag = map.next_value_seed(TagSeed(T::VARIANTS))?;
                return T::variant(Rest { tag, map });
            }
            // Not ours: buffer until the tag shows up.
            let mut buf = serde_json::Map::new();
            let mut tag = None;
            let mut key = Some(first);
            while let Some(k) = key {
                if k == T::TAG {
                    tag = Some(map.next_value_seed(TagSeed(T::VARIANTS))?);
                } else {
                    buf.insert(k, map.next_value::<serde_json::Value>()?);
                }
                key = map.next_key::<String>()?;
            }
            let tag = tag.ok_or_else(|| de::Error::missing_field(T::TAG))?;
            let value = if buf.is_empty() {
                serde_json::Value::String(tag)
            } else {
                serde_json::Value::Object(
                    [(tag, serde_json::Value::Object(buf))]
                        .into_iter()
                        .collect(),
                )
            };
            T::variant(value).map_err(de::Error::custom)
        }
    }
    d.deserialize_struct(TAGGED, &[T::TAG], V(std::marker::PhantomData))
}

/// The tag's value, checked against the variants (so that an unknown one
/// is reported at the tag entry).
struct TagSeed(&'static [&'static str]);

impl<'de> DeserializeSeed<'de> for TagSeed {
    type Value = String;
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<String, D::Error> {
        let s = String::deserialize(d)?;
        if self.0.contains(&s.as_str()) {
            Ok(s)
        } else {
            Err(de::Error::unknown_variant(&s, self.0))
        }
    }
}

use serde::Deserialize as _;

/// The rest of a tagged dictionary after its tag: an externally tagged
/// enum's access whose variant reads the remaining entries.
struct Rest<M> {
    tag: String,
    map: M,
}

impl<'de, M: de::MapAccess<'de>> de::Deserializer<'de> for Rest<M> {
    type Error = M::Error;

    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, M::Error> {
        v.visit_enum(self)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
        bytes byte_buf option unit unit_struct newtype_struct seq tuple
        tuple_struct map struct enum identifier ignored_any
    }
}

impl<'de, M: de::MapAccess<'de>> de::EnumAccess<'de> for Rest<M> {
    type Error = M::Error;
    type Variant = Self;

    fn variant_seed<S: DeserializeSeed<'de>>(self, seed: S) -> Result<(S::Value, Self), M::Error> {
        let v = seed.deserialize(de::value::StrDeserializer::<M::Error>::new(&self.tag))?;
        Ok((v, self))
    }
}

/// A key that must not be there (the entries after a unit variant's tag).
struct NoKey;

impl<'de> DeserializeSeed<'de> for NoKey {
    type Value = ();
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        let k = String::deserialize(d)?;
        Err(de::Error::unknown_field(&k, &[]))
    }
}

impl<'de, M: de::MapAccess<'de>> de::VariantAccess<'de> for Rest<M> {
    type Error = M::Error;

    fn unit_variant(mut self) -> Result<(), M::Error> {
        match self.map.next_key_seed(NoKey)? {
            None => Ok(()),
            Some(()) => Err(de::Error::custom("no keywords are allowed here")),
        }
    }

    fn newtype_variant_seed<S: DeserializeSeed<'de>>(self, seed: S) -> Result<S::Value, M::Error> {
        seed.deserialize(de::value::MapAccessDeserializer::new(self.map))
    }

    fn tuple_variant<V: Visitor<'de>>(self, _: usize, _: V) -> Result<V::Value, M::Error> {
        Err(de::Error::custom(
            "a tuple variant cannot be read from a dictionary",
        ))
    }

    fn struct_variant<V: Visitor<'de>>(
        self,
        _: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, M::Error> {
        v.visit_map(self.map)
    }
}

// ----- lists -------------------------------------------------------------

/// Elements of a list's tokens (a `name { ... }` pair is one, as in [`TokSeq`]).
fn count_elements(toks: &[Tok]) -> usize {
    let (mut i, mut n) = (0, 0);
    while i < toks.len() {
        i += if is_pair(toks, i) { 2 } else { 1 };
        n += 1;
    }
    n
}

fn wrong_length(len: usize, n: usize) -> DeError {
    DeError::new(format!("expected a list of {len} values, found {n}"))
}

/// A list's tokens; a `name { ... }` pair is one element (a 2-tuple).
struct TokSeq<'a> {
    toks: &'a [Tok],
    i: usize,
    span: Span,
}

fn is_pair(toks: &[Tok], i: usize) -> bool {
    matches!(
        toks.get(i).map(|t| &t.token),
        Some(Token::Word(_) | Token::Str(_))
    ) && matches!(toks.get(i + 1).map(|t| &t.token), Some(Token::Dict(_)))
}

impl<'de> de::SeqAccess<'de> for TokSeq<'de> {
    type Error = DeError;

    fn next_element_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> R<Option<T::Value>> {
        let index = self.i;
        let Some(t) = self.toks.get(self.i) else {
            return Ok(None);
        };
        let element = if is_pair(self.toks, self.i) {
            self.i += 2;
            seed.deserialize(PairDe {
                name: &t.token,
                dict: &self.toks[index + 1],
            })
        } else {
            self.i += 1;
            seed.deserialize(TokDe {
                tok: &t.token,
                span: t.span,
            })
        };
        element
            .map(Some)
            .map_err(|e| e.at(t.span).at(self.span).under(&index.to_string()))
    }
}

/// A `name { ... }` pair in a list: a 2-tuple (name, dict) or a one-entry map.
struct PairDe<'a> {
    name: &'a Token,
    dict: &'a Tok,
}

impl<'de> de::Deserializer<'de> for PairDe<'de> {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        let toks = std::slice::from_ref(self.dict);
        v.visit_seq(PairSeq {
            name: Some(self.name),
            dict: toks,
        })
    }

    fn deserialize_map<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        v.visit_map(OnePair {
            name: Some(self.name),
            dict: self.dict,
        })
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
        bytes byte_buf option unit unit_struct newtype_struct seq tuple
        tuple_struct struct enum identifier ignored_any
    }
}

struct PairSeq<'a> {
    name: Option<&'a Token>,
    dict: &'a [Tok],
}

impl<'de> de::SeqAccess<'de> for PairSeq<'de> {
    type Error = DeError;

    fn next_element_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> R<Option<T::Value>> {
        if let Some(n) = self.name.take() {
            return seed
                .deserialize(TokDe {
                    tok: n,
                    span: Span::default(),
                })
                .map(Some);
        }
        match self.dict.split_first() {
            Some((d, rest)) => {
                self.dict = rest;
                seed.deserialize(TokDe {
                    tok: &d.token,
                    span: d.span,
                })
                .map(Some)
            }
            None => Ok(None),
        }
    }
}

struct OnePair<'a> {
    name: Option<&'a Token>,
    dict: &'a Tok,
}

impl<'de> de::MapAccess<'de> for OnePair<'de> {
    type Error = DeError;

    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> R<Option<K::Value>> {
        match self.name {
            Some(n) => seed
                .deserialize(TokDe {
                    tok: n,
                    span: self.dict.span,
                })
                .map(Some),
            None => Ok(None),
        }
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> R<V::Value> {
        let key = self.name.take().map(short).unwrap_or_default();
        seed.deserialize(TokDe {
            tok: &self.dict.token,
            span: self.dict.span,
        })
        .map_err(|e| e.under(&key))
    }
}

/// A list of `name value` pairs read as a map (`( inlet { ... } outlet { ... } )`).
struct PairMap<'a> {
    toks: &'a [Tok],
    i: usize,
}

impl<'de> de::MapAccess<'de> for PairMap<'de> {
    type Error = DeError;

    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> R<Option<K::Value>> {
        let Some(k) = self.toks.get(self.i) else {
            return Ok(None);
        };
        if self.i + 1 >= self.toks.len() {
            return Err(
                DeError::new(format!("key {} without a value", k.token.describe())).at(k.span),
            );
        }
        seed.deserialize(TokDe {
            tok: &k.token,
            span: k.span,
        })
        .map(Some)
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> R<V::Value> {
        let key = self
            .toks
            .get(self.i)
            .map(|t| short(&t.token))
            .unwrap_or_default();
        let Some(t) = self.toks.get(self.i + 1) else {
            return Err(DeError::new("missing value".into()));
        };
        self.i += 2;
        seed.deserialize(TokDe {
            tok: &t.token,
            span: t.span,
        })
        .map_err(|e| e.at(t.span).under(&key))
    }
}

/// A numeric list: flat lists give numbers, others give lists of numbers.
struct NumSeq<'a> {
    list: &'a NumList,
    i: usize,
    span: Span,
}

impl<'de> de::SeqAccess<'de> for NumSeq<'de> {
    type Error = DeError;

    fn next_element_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> R<Option<T::Value>> {
        let Some(e) = self.list.element(self.i) else {
            return Ok(None);
        };
        let index = self.i;
        self.i += 1;
        let r = if self.list.shape == NumShape::Flat {
            seed.deserialize(NumDe {
                x: e[0],
                integer: self.list.integer,
            })
        } else {
            seed.deserialize(de::value::SeqDeserializer::<_, DeError>::new(e.iter().map(
                |&x| NumDe {
                    x,
                    integer: self.list.integer,
                },
            )))
        };
        r.map(Some)
            .map_err(|e| e.at(self.span).under(&index.to_string()))
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.list.len().saturating_sub(self.i))
    }
}

struct NumDe {
    x: f64,
    integer: bool,
}

impl<'de> IntoDeserializer<'de, DeError> for NumDe {
    type Deserializer = NumDe;
    fn into_deserializer(self) -> NumDe {
        self
    }
}

impl<'de> de::Deserializer<'de> for NumDe {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        if self.integer && self.x.fract() == 0.0 && self.x.abs() < 9.0e15 {
            if self.x >= 0.0 {
                v.visit_u64(self.x as u64)
            } else {
                v.visit_i64(self.x as i64)
            }
        } else {
            v.visit_f64(self.x)
        }
    }

    fn deserialize_f64<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        v.visit_f64(self.x)
    }

    fn deserialize_f32<V: Visitor<'de>>(self, v: V) -> R<V::Value> {
        v.visit_f64(self.x)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 char str string
        bytes byte_buf option unit unit_struct newtype_struct seq tuple
        tuple_struct map struct enum identifier ignored_any
    }
}

// ----- enums -------------------------------------------------------------

enum Content<'a> {
    Value(&'a Value, Span),
    Tok(&'a Tok),
    Toks(&'a [Tok], Span),
}

struct EnumDe<'a> {
    variant: &'a str,
    content: Content<'a>,
    span: Span,
}

impl<'de> de::EnumAccess<'de> for EnumDe<'de> {
    type Error = DeError;
    type Variant = Self;

    fn variant_seed<V: DeserializeSeed<'de>>(self, seed: V) -> R<(V::Value, Self)> {
        let v = seed
            .deserialize(KeyDe { key: self.variant })
            .map_err(|e: DeError| e.at(self.span))?;
        Ok((v, self))
    }
}

impl<'de> EnumDe<'de> {
    fn with<T>(self, f: impl FnOnce(AnyDe<'de>) -> R<T>) -> R<T> {
        let variant = self.variant;
        let d = match self.content {
            Content::Value(v, span) => AnyDe::Value(ValueDe { value: v, span }),
            Content::Tok(t) => AnyDe::Tok(TokDe {
                tok: &t.token,
                span: t.span,
            }),
            Content::Toks(t, span) => AnyDe::Seq(TokSeq {
                toks: t,
                i: 0,
                span,
            }),
        };
        f(d).map_err(|e| e.under(variant))
    }
}

enum AnyDe<'a> {
    Value(ValueDe<'a>),
    Tok(TokDe<'a>),
    Seq(TokSeq<'a>),
}

impl<'de> de::VariantAccess<'de> for EnumDe<'de> {
    type Error = DeError;

    fn unit_variant(self) -> R<()> {
        match &self.content {
            Content::Value(Value::Tokens(t), _) if t.is_empty() => Ok(()),
            _ => {
                Err(DeError::new(format!("choice '{}' takes no value", self.variant)).at(self.span))
            }
        }
    }

    fn newtype_variant_seed<T: DeserializeSeed<'de>>(self, seed: T) -> R<T::Value> {
        self.with(|d| match d {
            AnyDe::Value(v) => seed.deserialize(v),
            AnyDe::Tok(t) => seed.deserialize(t),
            AnyDe::Seq(s) => seed.deserialize(de::value::SeqAccessDeserializer::new(s)),
        })
    }

    fn tuple_variant<V: Visitor<'de>>(self, _: usize, v: V) -> R<V::Value> {
        self.with(|d| match d {
            AnyDe::Value(x) => de::Deserializer::deserialize_seq(x, v),
            AnyDe::Tok(t) => de::Deserializer::deserialize_seq(t, v),
            AnyDe::Seq(s) => v.visit_seq(s),
        })
    }

    fn struct_variant<V: Visitor<'de>>(self, _: &'static [&'static str], v: V) -> R<V::Value> {
        self.with(|d| match d {
            AnyDe::Value(x) => de::Deserializer::deserialize_map(x, v),
            AnyDe::Tok(t) => de::Deserializer::deserialize_map(t, v),
            AnyDe::Seq(s) => v.visit_seq(s),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::foam::parse_str;
    use serde::Deserialize;
    use std::collections::BTreeMap;

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Material {
        #[serde(rename = "E")]
        e: f64,
        nu: f64,
    }

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Fibre {
        material: Material,
        penalty: f64,
        elements: usize,
        start: [f64; 3],
        clamped: bool,
        label: Option<String>,
        kind: Kind,
    }

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(rename_all = "camelCase")]
    enum Kind {
        TorsionFree,
        SimoReissner,
    }

    fn parse(src: &str) -> Dict {
        parse_str(src, "constant/beamProperties").unwrap().body
    }

    const GOOD: &str = "beams { fibre { material { E 1e9; nu 0.3; } penalty 1e4; elements 8; start (0 0.5 1); clamped on; kind torsionFree; } }";

    #[test]
    fn structs_from_dictionaries() {
        let d = parse(GOOD);
        let f: Fibre = from_sub_dict(&d, Path::new("b"), "beams/fibre").unwrap();
        assert_eq!(
            f,
            Fibre {
                material: Material { e: 1e9, nu: 0.3 },
                penalty: 1e4,
                elements: 8,
                start: [0.0, 0.5, 1.0],
                clamped: true,
                label: None,
                kind: Kind::TorsionFree
            }
        );
    }

    #[test]
    fn errors_carry_place_and_key_path() {
        let d = parse("beams\n{\n    fibre\n    {\n        material { E abc; nu 0.3; }\n        penalty 1; elements 8; start (0 0 0); clamped no; kind simoReissner;\n    }\n}\n");
        let e = from_sub_dict::<Fibre>(&d, Path::new("constant/beamProperties"), "beams/fibre")
            .unwrap_err();
        assert_eq!(e.to_string(), "constant/beamProperties:5:22: beams/fibre/material/E: expected a number, found word 'abc'");
        #[derive(Debug, Deserialize)]
        #[allow(dead_code)]
        struct Top {
            beams: BTreeMap<String, Fibre>,
        }
        let e = from_dict::<Top>(&d, Path::new("bp"))
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "bp:5:22: beams/fibre/material/E: expected a number, found word 'abc'"
        );
    }

    #[test]
    fn unknown_keywords_get_a_hint() {
        let d = parse("penalty 1; elements 2; start (0 0 0); clamped yes; kind torsionFree; material { E 1; nu 0; }\npennalty 3;");
        let e = from_dict::<Fibre>(&d, Path::new("f"))
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "f:2:1: pennalty: unknown keyword 'pennalty'; did you mean 'penalty'?"
        );
        let d = parse("a 1; zzzzzzzz 2;");
        #[derive(Debug, Deserialize)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct A {
            a: i32,
        }
        let e = from_dict::<A>(&d, Path::new("f")).unwrap_err().to_string();
        assert!(
            e.ends_with("unknown keyword 'zzzzzzzz'; expected one of: a"),
            "{e}"
        );
        let d = parse("penalty 1; elements 2; start (0 0 0); clamped yes; kind torsionFre; material { E 1; nu 0; }");
        let e = from_dict::<Fibre>(&d, Path::new("f"))
            .unwrap_err()
            .to_string();
        assert!(
            e.ends_with("kind: unknown choice 'torsionFre'; did you mean 'torsionFree'?"),
            "{e}"
        );
    }

    #[test]
    fn missing_keywords_and_wrong_types() {
        let d = parse("penalty 1; elements 2.5;");
        let e = from_dict::<Fibre>(&d, Path::new("f"))
            .unwrap_err()
            .to_string();
        assert_eq!(e, "f:1:21: elements: expected an integer, found number 2.5");
        let d = parse("x 1;");
        #[derive(Debug, Deserialize)]
        #[allow(dead_code)]
        struct B {
            x: i32,
            y: i32,
        }
        let e = from_dict::<B>(&d, Path::new("f")).unwrap_err().to_string();
        assert!(e.contains("missing keyword 'y'"), "{e}");
        let d = parse("x 1\n  2;");
        #[derive(Debug, Deserialize)]
        #[allow(dead_code)]
        struct C {
            x: f64,
        }
        let e = from_dict::<C>(&d, Path::new("f")).unwrap_err().to_string();
        assert!(e.contains("expected a number, found 2 tokens (spanning lines 1-2: is a ';' missing after '1'?)"), "{e}");
    }

    #[test]
    fn openfoam_idioms() {
        #[derive(Debug, Deserialize, PartialEq)]
        #[serde(rename_all = "camelCase")]
        struct T {
            nu: f64,
            default: String,
            write_interval: u32,
            libs: Vec<String>,
            flag: Option<bool>,
            points: Vec<[f64; 3]>,
            weights: Vec<f64>,
        }
        let d = parse("nu [0 2 -1 0 0 0 0] 1e-5; default Gauss linear; writeInterval 20; libs (\"a.so\" b); flag; points List<vector> 2((0 0 0)(1 2 3)); weights 3{0.5};");
        let t: T = from_dict(&d, Path::new("f")).unwrap();
        assert_eq!(t.nu, 1e-5);
        assert_eq!(t.default, "Gauss linear");
        assert_eq!(t.libs, vec!["a.so", "b"]);
        assert_eq!(t.flag, None);
        assert_eq!(t.points, vec![[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]]);
        assert_eq!(t.weights, vec![0.5; 3]);
        let d = parse("nu nu [0 2 -1 0 0 0 0] 2e-5;");
        #[derive(Debug, Deserialize)]
        struct N {
            nu: f64,
        }
        assert_eq!(from_dict::<N>(&d, Path::new("f")).unwrap().nu, 2e-5);
    }

    #[test]
    fn tagged_choices() {
        #[derive(Debug, Deserialize, PartialEq)]
        #[serde(rename_all = "camelCase")]
        enum Shape {
            Circle { radius: f64 },
            Square(f64),
            Point,
        }
        #[derive(Debug, Deserialize, PartialEq)]
        struct S {
            a: Shape,
            b: Shape,
            c: Shape,
            d: Shape,
        }
        let d = parse("a { circle { radius 2; } } b circle { radius 3; }; c square 0.5; d point;");
        let s: S = from_dict(&d, Path::new("f")).unwrap();
        assert_eq!(
            s,
            S {
                a: Shape::Circle { radius: 2.0 },
                b: Shape::Circle { radius: 3.0 },
                c: Shape::Square(0.5),
                d: Shape::Point
            }
        );

        #[derive(Debug, Deserialize, PartialEq)]
        #[serde(tag = "type", rename_all = "camelCase")]
        enum Bc {
            FixedValue { value: f64 },
            ZeroGradient,
        }
        let d = parse("inlet { type fixedValue; value 1.5; } outlet { type zeroGradient; }");
        let m: BTreeMap<String, Bc> = from_dict(&d, Path::new("f")).unwrap();
        assert_eq!(m["inlet"], Bc::FixedValue { value: 1.5 });
        assert_eq!(m["outlet"], Bc::ZeroGradient);
    }

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(remote = "Self", rename_all = "camelCase", deny_unknown_fields)]
    enum Geo {
        Line {
            start: [f64; 3],
            end: [f64; 3],
            elements: usize,
            closed: Option<bool>,
        },
        Point,
    }

    impl Tagged for Geo {
        const VARIANTS: &'static [&'static str] = &["line", "point"];
        fn variant<'de, D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            Geo::deserialize(d)
        }
    }

    impl<'de> Deserialize<'de> for Geo {
        fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            deserialize_tagged(d)
        }
    }

    #[derive(Debug, Deserialize, PartialEq)]
    struct G {
        geometry: BTreeMap<String, Geo>,
    }

    fn geo_err(src: &str) -> String {
        from_dict::<G>(&parse(src), Path::new("constant/beamProperties"))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn tagged_choices_read_tag_first_and_name_inner_entries() {
        // The tag anywhere, switches in any spelling, unit variants.
        let d = parse(
            "geometry { a { start (0 0 0); type line; end (1 0 0); elements 4; closed on; } b { type point; } }",
        );
        let g: G = from_dict(&d, Path::new("f")).unwrap();
        assert_eq!(
            g.geometry["a"],
            Geo::Line {
                start: [0.0; 3],
                end: [1.0, 0.0, 0.0],
                elements: 4,
                closed: Some(true)
            }
        );
        assert_eq!(g.geometry["b"], Geo::Point);
        // Errors inside the variant: file, line of the entry, full key path.
        let e = geo_err("geometry\n{\n    a\n    {\n        type line;\n        start (0 0 0);\n        end (1 0);\n        elements 4;\n    }\n}\n");
        assert!(e.starts_with("constant/beamProperties:7:"), "{e}");
        assert!(
            e.contains("geometry/a/end: expected a list of 3 values, found 2"),
            "{e}"
        );
        let e = geo_err("geometry { a { type line; start (0 0 0); end (1 0 0); elements -4; } }");
        assert!(
            e.contains("geometry/a/elements: expected a non-negative integer"),
            "{e}"
        );
        let e = geo_err("geometry { a { type line; start 0; end (1 0 0); elements 4; } }");
        assert!(e.contains("geometry/a/start: expected a list"), "{e}");
        let e = geo_err("geometry { a { type line; start (0 0 0); end (1 0 0); elemnts 4; } }");
        assert!(
            e.contains("geometry/a/elemnts: unknown keyword 'elemnts'; did you mean 'elements'?"),
            "{e}"
        );
        let e = geo_err("geometry { a { type line; start (0 0 0); elements 4; } }");
        assert!(e.contains("geometry/a: missing keyword 'end'"), "{e}");
        let e = geo_err("geometry { a { type lien; } }");
        assert!(
            e.contains("geometry/a/type: unknown choice 'lien'; did you mean 'line'?"),
            "{e}"
        );
        let e = geo_err("geometry { a { start (0 0 0); } }");
        assert!(e.contains("geometry/a: missing keyword 'type'"), "{e}");
        let e = geo_err("geometry { a { type point; start (0 0 0); } }");
        assert!(
            e.contains("geometry/a/start: unknown keyword 'start'"),
            "{e}"
        );
        // Other formats: the tag after the fields (serde_json sorts keys).
        let j = serde_json::json!({"elements": 2, "end": [1, 0, 0], "start": [0, 0, 0], "type": "line"});
        let g: Geo = serde_json::from_value(j).unwrap();
        assert!(matches!(g, Geo::Line { elements: 2, .. }));
        let g: Geo = serde_json::from_value(serde_json::json!({"type": "point"})).unwrap();
        assert_eq!(g, Geo::Point);
        let e = serde_json::from_value::<Geo>(serde_json::json!({"type": "line", "start": [0, 0]}))
            .unwrap_err()
            .to_string();
        assert!(e.contains("length 2"), "{e}");
    }

    #[test]
    fn syntax_errors_get_the_entry_path_of_their_place() {
        let text = b"FoamFile { version 2.0; }\n// c { d\nbeams\n{\n    fibre\n    {\n        geometry { type line; start (1 2 /* ( */ 3); \"end\" 3(1 2); }\n        dirichlet ( { node 0; dofs (x); } );\n    }\n}\nrest 1;\n";
        let at = |needle: &str| {
            let s = std::str::from_utf8(text).unwrap();
            let k = s.find(needle).unwrap();
            let line = s[..k].matches('\n').count() as u32 + 1;
            let col = (k - s[..k].rfind('\n').map_or(0, |j| j + 1)) as u32 + 1;
            entry_path_at(text, line, col)
        };
        assert_eq!(at("3(1 2)").as_deref(), Some("beams/fibre/geometry/end"));
        assert_eq!(at("3);").as_deref(), Some("beams/fibre/geometry/start"));
        assert_eq!(at("line;").as_deref(), Some("beams/fibre/geometry/type"));
        assert_eq!(at("(x)").as_deref(), Some("beams/fibre/dirichlet/dofs"));
        assert_eq!(at(");\n    }").as_deref(), Some("beams/fibre/dirichlet"));
        assert_eq!(at("1;\n").as_deref(), Some("rest"));
        // At the start of a key, the key is not read yet.
        assert_eq!(at("fibre").as_deref(), Some("beams"));
        assert_eq!(at("beams"), None);
        let e = FoamError::Syntax {
            file: "f".into(),
            line: 7,
            col: 60,
            msg: "bad".into(),
        };
        let e = with_entry_path(e, text);
        assert!(
            e.to_string().starts_with("f:7:60: beams/fibre/geometry"),
            "{e}"
        );
    }

    #[test]
    fn named_dictionary_lists_as_maps_and_pairs() {
        #[derive(Debug, Deserialize, PartialEq)]
        struct P {
            r#type: String,
        }
        #[derive(Debug, Deserialize)]
        struct B {
            boundary: BTreeMap<String, P>,
            ordered: Vec<(String, P)>,
        }
        let d = parse("boundary ( inlet { type patch; } wall { type wall; } ); ordered ( b { type x; } a { type y; } );");
        let b: B = from_dict(&d, Path::new("f")).unwrap();
        assert_eq!(
            b.boundary["wall"],
            P {
                r#type: "wall".into()
            }
        );
        assert_eq!(b.ordered[0].0, "b");
        assert_eq!(b.ordered[1].1, P { r#type: "y".into() });
    }

    #[test]
    fn edit_distance_basics() {
        assert_eq!(edit_distance("pennalty", "penalty"), 1);
        assert_eq!(edit_distance("", "abc"), 3);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
    }
}
