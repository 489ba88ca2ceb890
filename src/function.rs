//! Scalar functions of time, shared by fluid boundary conditions, beam
//! loads and prescribed motions, and their reading from OpenFOAM's
//! `Function1` syntax.
//!
//! Supported `Function1` forms (v1912): a plain value (`1`, `(1 0 0)`);
//! `constant v`; `table ((t v) ...)`; `polynomial ((c e) ...)`; the ramps
//! `linearRamp`, `quadraticRamp`, `halfCosineRamp`, `quarterSineRamp`,
//! `quarterCosineRamp` (coefficients `start`, `duration`); `sine`
//! (`amplitude`, `frequency`, `level`, `scale`, `t0`); `scale` (`scale`,
//! `value`); `zero`, `one`; each in the inline, the `{ type X; ... }` and the
//! `key X; keyCoeffs { ... }` spellings. fbi adds `expression "..."` (see
//! [`Expression`]) for the native path only — OpenFOAM does not know it.
//!
//! Vector-valued functions become one scalar function per component.

use std::path::Path;
use std::sync::Arc;

use crate::foam::{Dict, FoamError, Span, Tok, Token, Value};

use evalexpr::{
    ContextWithMutableFunctions, ContextWithMutableVariables, DefaultNumericTypes, Function, HashMapContext, Node, Value as ExprValue,
};

/// Errors building or evaluating a [`TimeFunction`].
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum TimeFunctionError {
    #[error("table needs at least one point")]
    EmptyTable,
    #[error("table abscissae must increase strictly: entry {index} has t = {t} after {previous}")]
    TableNotIncreasing { index: usize, t: f64, previous: f64 },
    #[error("table entry {index} is not finite: ({t}, {value})")]
    TableNotFinite { index: usize, t: f64, value: f64 },
    #[error("cannot parse expression '{expr}': {reason}")]
    Parse { expr: String, reason: String },
    #[error("cannot evaluate expression '{expr}' at t = {t}: {reason}")]
    Eval {
        expr: String,
        t: f64,
        reason: String,
    },
}

/// A compiled scalar expression of the time `t`.
///
/// Syntax is evalexpr's (`+ - * / ^`, parentheses) with every number taken as
/// a float (so `1/2` is 0.5), the constants `pi` and `e`, and the functions
/// `sin cos tan asin acos atan exp ln log10 sqrt abs floor ceil min max tanh
/// sinh cosh`, e.g. `0.5*(1-cos(10*pi*t))`.
#[derive(Clone)]
pub struct Expression {
    source: String,
    tree: Arc<Node<DefaultNumericTypes>>,
}

impl std::fmt::Debug for Expression {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Expression({:?})", self.source)
    }
}

impl Expression {
    /// Parses `source` and checks that it evaluates to a number at t = 0.
    pub fn parse(source: &str) -> Result<Self, TimeFunctionError> {
        let floats = floatify_literals(source);
        let tree = evalexpr::build_operator_tree::<DefaultNumericTypes>(&floats).map_err(|e| {
            TimeFunctionError::Parse {
                expr: source.to_string(),
                reason: e.to_string(),
            }
        })?;
        let expr = Expression {
            source: source.to_string(),
            tree: Arc::new(tree),
        };
        expr.eval(0.0)?;
        Ok(expr)
    }

    /// The text the expression was parsed from.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// Evaluates at time `t`.
    pub fn eval(&self, t: f64) -> Result<f64, TimeFunctionError> {
        let err = |reason: String| TimeFunctionError::Eval {
            expr: self.source.clone(),
            t,
            reason,
        };
        // Building the context (constants and ~20 functions) costs far more
        // than evaluating a short expression: build it once per thread and
        // only set t (integrals of prescribed motions evaluate hundreds of
        // times per step).
        thread_local! {
            static CONTEXT: std::cell::RefCell<Option<HashMapContext<DefaultNumericTypes>>> =
                const { std::cell::RefCell::new(None) };
        }
        CONTEXT.with(|c| {
            let mut c = c.borrow_mut();
            if c.is_none() {
                *c = Some(expression_context(t).map_err(|e| err(e.to_string()))?);
            }
            let ctx = c.as_mut().expect("built above");
            ctx.set_value("t".into(), ExprValue::Float(t))
                .map_err(|e| err(e.to_string()))?;
            self.tree
                .eval_number_with_context(ctx)
                .map_err(|e| err(e.to_string()))
        })
    }
}

/// Appends `.0` to integer literals so evalexpr computes in floats.
pub(crate) fn floatify_literals(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = String::with_capacity(s.len() + 8);
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        let starts_ident_char =
            |j: usize| j > 0 && (b[j - 1].is_ascii_alphanumeric() || b[j - 1] == b'_');
        if c.is_ascii_digit() && !starts_ident_char(i) {
            let start = i;
            let mut is_float = false;
            while i < b.len() && b[i].is_ascii_digit() {
                i += 1;
            }
            if i < b.len() && b[i] == b'.' {
                is_float = true;
                i += 1;
                while i < b.len() && b[i].is_ascii_digit() {
                    i += 1;
                }
            }
            if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
                let mut j = i + 1;
                if j < b.len() && (b[j] == b'+' || b[j] == b'-') {
                    j += 1;
                }
                if j < b.len() && b[j].is_ascii_digit() {
                    is_float = true;
                    i = j;
                    while i < b.len() && b[i].is_ascii_digit() {
                        i += 1;
                    }
                }
            }
            out.push_str(&s[start..i]);
            if !is_float {
                out.push_str(".0");
            }
        } else {
            out.push(c as char);
            i += 1;
        }
    }
    out
}

pub(crate) fn expression_context(
    t: f64,
) -> evalexpr::EvalexprResult<HashMapContext<DefaultNumericTypes>, DefaultNumericTypes> {
    let mut ctx = HashMapContext::<DefaultNumericTypes>::new();
    ctx.set_value("t".into(), ExprValue::Float(t))?;
    ctx.set_value("pi".into(), ExprValue::Float(std::f64::consts::PI))?;
    ctx.set_value("e".into(), ExprValue::Float(std::f64::consts::E))?;
    let unary: [(&str, fn(f64) -> f64); 17] = [
        ("sin", f64::sin),
        ("cos", f64::cos),
        ("tan", f64::tan),
        ("asin", f64::asin),
        ("acos", f64::acos),
        ("atan", f64::atan),
        ("sinh", f64::sinh),
        ("cosh", f64::cosh),
        ("tanh", f64::tanh),
        ("exp", f64::exp),
        ("ln", f64::ln),
        ("log", f64::ln),
        ("log10", f64::log10),
        ("sqrt", f64::sqrt),
        ("abs", f64::abs),
        ("floor", f64::floor),
        ("ceil", f64::ceil),
    ];
    for (name, f) in unary {
        ctx.set_function(
            name.into(),
            Function::new(move |a: &ExprValue<DefaultNumericTypes>| {
                Ok(ExprValue::Float(f(a.as_number()?)))
            }),
        )?;
    }
    let binary: [(&str, fn(f64, f64) -> f64); 3] =
        [("min", f64::min), ("max", f64::max), ("pow", f64::powf)];
    for (name, f) in binary {
        ctx.set_function(
            name.into(),
            Function::new(move |a: &ExprValue<DefaultNumericTypes>| {
                let v = a.as_fixed_len_tuple(2)?;
                Ok(ExprValue::Float(f(v[0].as_number()?, v[1].as_number()?)))
            }),
        )?;
    }
    Ok(ctx)
}

/// The shape of a ramp from 0 at `start` to 1 at `start + duration`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RampKind {
    Linear,
    Quadratic,
    HalfCosine,
    QuarterSine,
    QuarterCosine,
}

/// A scalar function of time.
#[derive(Clone, Debug)]
pub enum TimeFunction {
    Constant(f64),
    /// t / end, not clamped: the load factor of a static analysis (which
    /// may continue past `end`).
    Proportional { end: f64 },
    /// Piecewise linear through `(t, value)`, clamped outside.
    Table(Vec<(f64, f64)>),
    Expression(Expression),
    Ramp { kind: RampKind, start: f64, duration: f64 },
    /// amplitude(t) * sin(2 pi frequency (t - t0)) * scale(t) + level(t)
    Sine { amplitude: Arc<TimeFunction>, frequency: f64, t0: f64, scale: Arc<TimeFunction>, level: Arc<TimeFunction> },
    /// sum c_i t^e_i
    Polynomial(Vec<(f64, f64)>),
    /// The product of two functions (OpenFOAM's `scale`).
    Product(Arc<TimeFunction>, Arc<TimeFunction>),
}

impl TimeFunction {
    /// The constant `c`.
    pub fn constant(c: f64) -> Self {
        TimeFunction::Constant(c)
    }

    /// t / t_end, not clamped (see [`TimeFunction::Proportional`]).
    pub fn proportional(t_end: f64) -> Self {
        TimeFunction::Proportional { end: t_end }
    }

    /// A checked piecewise-linear table (strictly increasing, finite).
    pub fn table(points: Vec<(f64, f64)>) -> Result<Self, TimeFunctionError> {
        if points.is_empty() {
            return Err(TimeFunctionError::EmptyTable);
        }
        for (i, &(t, v)) in points.iter().enumerate() {
            if !t.is_finite() || !v.is_finite() {
                return Err(TimeFunctionError::TableNotFinite { index: i, t, value: v });
            }
            if i > 0 && t <= points[i - 1].0 {
                return Err(TimeFunctionError::TableNotIncreasing { index: i, t, previous: points[i - 1].0 });
            }
        }
        Ok(TimeFunction::Table(points))
    }

    /// A parsed expression of `t`.
    pub fn expression(source: &str) -> Result<Self, TimeFunctionError> {
        Ok(TimeFunction::Expression(Expression::parse(source)?))
    }

    /// The value at time `t`.
    pub fn eval(&self, t: f64) -> Result<f64, TimeFunctionError> {
        Ok(match self {
            TimeFunction::Constant(v) => *v,
            TimeFunction::Proportional { end } => t / end,
            TimeFunction::Table(p) => interpolate(p, t),
            TimeFunction::Expression(e) => e.eval(t)?,
            TimeFunction::Ramp { kind, start, duration } => {
                let x = ((t - start) / duration).clamp(0.0, 1.0);
                let pi = std::f64::consts::PI;
                match kind {
                    RampKind::Linear => x,
                    RampKind::Quadratic => x * x,
                    RampKind::HalfCosine => 0.5 * (1.0 - (pi * x).cos()),
                    RampKind::QuarterSine => (0.5 * pi * x).sin(),
                    RampKind::QuarterCosine => 1.0 - (0.5 * pi * x).cos(),
                }
            }
            TimeFunction::Sine { amplitude, frequency, t0, scale, level } => {
                amplitude.eval(t)? * (2.0 * std::f64::consts::PI * frequency * (t - t0)).sin() * scale.eval(t)?
                    + level.eval(t)?
            }
            TimeFunction::Polynomial(terms) => terms.iter().map(|(c, e)| c * t.powf(*e)).sum(),
            TimeFunction::Product(a, b) => a.eval(t)? * b.eval(t)?,
        })
    }

    /// `c * self`, simplified where it is cheap.
    pub fn scaled(&self, c: f64) -> TimeFunction {
        match self {
            TimeFunction::Constant(v) => TimeFunction::Constant(c * v),
            TimeFunction::Table(p) => TimeFunction::Table(p.iter().map(|&(t, v)| (t, c * v)).collect()),
            f => TimeFunction::Product(Arc::new(TimeFunction::Constant(c)), Arc::new(f.clone())),
        }
    }

    /// d/dt by central differences (step relative to the time scale).
    pub fn derivative(&self, t: f64) -> Result<f64, TimeFunctionError> {
        let h = 1e-6 * (1.0 + t.abs());
        Ok((self.eval(t + h)? - self.eval(t - h)?) / (2.0 * h))
    }

    /// The integral from `a` to `b` (composite 4-point Gauss–Legendre on 64
    /// equal panels; exact for piecewise cubics whose kinks fall on panel
    /// boundaries, accurate otherwise). The beams' rigid rotations take
    /// their angle from it, and their results were computed with this rule.
    pub fn integral(&self, a: f64, b: f64) -> Result<f64, TimeFunctionError> {
        if a == b {
            return Ok(0.0);
        }
        let (x, w) = crate::quadrature::gauss_legendre(4);
        let n = 64;
        let h = (b - a) / n as f64;
        let mut s = 0.0;
        for k in 0..n {
            let c = a + (k as f64 + 0.5) * h;
            for (xi, wi) in x.iter().zip(&w) {
                s += wi * self.eval(c + 0.5 * h * xi)?;
            }
        }
        Ok(0.5 * h * s)
    }
}

fn interpolate(p: &[(f64, f64)], t: f64) -> f64 {
    let (Some(first), Some(last)) = (p.first(), p.last()) else { return 0.0 };
    if t <= first.0 {
        return first.1;
    }
    if t >= last.0 {
        return last.1;
    }
    let k = p.partition_point(|q| q.0 <= t);
    let ((t0, v0), (t1, v1)) = (p[k - 1], p[k]);
    v0 + (v1 - v0) * (t - t0) / (t1 - t0)
}

/// Reads the `Function1` under `key` of `dict` with `ncomp` components
/// (1 for scalars, 3 for vectors) into one function per component.
pub fn read_function1(file: &Path, dict: &Dict, key: &str, ncomp: usize) -> Result<Vec<TimeFunction>, FoamError> {
    let entry = dict.get(key).ok_or_else(|| err(file, dict.span, key, "missing entry"))?;
    match &entry.value {
        Value::Dict(d) => {
            let kind = d
                .tokens("type")
                .and_then(|t| t.first())
                .and_then(|t| t.token.as_word())
                .ok_or_else(|| err(file, d.span, key, "a Function1 dictionary needs 'type'"))?;
            typed(file, key, kind, &[], Some(d), entry.span, ncomp)
        }
        Value::Tokens(toks) => {
            let Some(first) = toks.first() else { return Err(err(file, entry.span, key, "expected a value")) };
            match &first.token {
                Token::Word(kind) => {
                    let coeffs = dict.dict(&format!("{key}Coeffs"));
                    typed(file, key, kind, &toks[1..], coeffs, first.span, ncomp)
                }
                _ => constant(file, key, toks, entry.span, ncomp),
            }
        }
    }
}

fn err(file: &Path, span: Span, key: &str, msg: impl Into<String>) -> FoamError {
    FoamError::at(file, span, key, msg)
}

/// Flattens a number or a list of numbers.
fn numbers(t: &Token) -> Option<Vec<f64>> {
    match t {
        Token::Int(_) | Token::Float(_) => Some(vec![t.as_f64()?]),
        Token::List(l) => {
            let mut out = Vec::new();
            for x in l {
                out.extend(numbers(&x.token)?);
            }
            Some(out)
        }
        Token::Numeric(n) => Some(n.values.clone()),
        _ => None,
    }
}

fn constant(file: &Path, key: &str, toks: &[Tok], span: Span, ncomp: usize) -> Result<Vec<TimeFunction>, FoamError> {
    let v = match toks {
        [t] => numbers(&t.token),
        _ => None,
    }
    .filter(|v| v.len() == ncomp)
    .ok_or_else(|| err(file, span, key, format!("expected a value with {ncomp} component(s)")))?;
    Ok(v.into_iter().map(TimeFunction::Constant).collect())
}

/// A scalar coefficient of a Function1 (from its dictionary or coeffs).
fn coeff(file: &Path, key: &str, d: Option<&Dict>, name: &str, default: Option<f64>, span: Span) -> Result<f64, FoamError> {
    match d.and_then(|d| d.tokens(name)).and_then(|t| t.first()) {
        Some(t) => t.token.as_f64().ok_or_else(|| err(file, t.span, &format!("{key}/{name}"), format!("expected a number, found {}", t.token.describe()))),
        None => default.ok_or_else(|| err(file, d.map(|d| d.span).unwrap_or(span), &format!("{key}/{name}"), "missing coefficient")),
    }
}

fn typed(
    file: &Path,
    key: &str,
    kind: &str,
    args: &[Tok],
    coeffs: Option<&Dict>,
    span: Span,
    ncomp: usize,
) -> Result<Vec<TimeFunction>, FoamError> {
    let scalar_only = |f: TimeFunction| -> Result<Vec<TimeFunction>, FoamError> {
        if ncomp != 1 {
            return Err(err(file, span, key, format!("'{kind}' is a scalar function; wrap it in 'scale' for a vector")));
        }
        Ok(vec![f])
    };
    let inline_or = |name: &str| -> Option<&Tok> { args.first().or_else(|| coeffs?.tokens(name)?.first()) };
    match kind {
        "constant" | "uniform" => {
            if args.is_empty() {
                let d = coeffs.ok_or_else(|| err(file, span, key, "constant needs a value"))?;
                return read_function1(file, d, "value", ncomp);
            }
            constant(file, key, args, span, ncomp)
        }
        "zero" => Ok(vec![TimeFunction::Constant(0.0); ncomp]),
        "one" => Ok(vec![TimeFunction::Constant(1.0); ncomp]),
        "table" => {
            let t = inline_or("values").ok_or_else(|| err(file, span, key, "table needs its ((t value) ...) list"))?;
            table(file, key, t, ncomp)
        }
        "tableFile" => {
            let d = coeffs.ok_or_else(|| err(file, span, key, "tableFile needs a coefficient dictionary with 'file'"))?;
            let name = d
                .tokens("file")
                .and_then(|t| t.first())
                .and_then(|t| t.token.as_str().or(t.token.as_word()).map(str::to_owned))
                .ok_or_else(|| err(file, d.span, key, "tableFile needs 'file'"))?;
            // OpenFOAM resolves a relative table file against the case
            // directory (the solver's working directory).
            let case = file.parent().and_then(Path::parent).unwrap_or(Path::new("."));
            let case = std::path::absolute(case).unwrap_or_else(|_| case.to_path_buf());
            let name = name.replace("$FOAM_CASE", &case.to_string_lossy());
            let path = case.join(&name);
            let f = crate::foam::read_file(&path)?;
            let t = f
                .data
                .as_ref()
                .and_then(|d| d.iter().find(|t| matches!(t.token, Token::List(_) | Token::Numeric(_))))
                .ok_or_else(|| err(file, d.span, key, format!("{}: expected a ((t value) ...) list", path.display())))?;
            table(&path, key, t, ncomp)
        }
        "polynomial" => {
            let t = inline_or("coeffs").ok_or_else(|| err(file, span, key, "polynomial needs ((coeff exponent) ...)"))?;
            let l = t.token.as_list().ok_or_else(|| err(file, t.span, key, "polynomial needs ((coeff exponent) ...)"))?;
            let terms = l
                .iter()
                .map(|x| match numbers(&x.token).as_deref() {
                    Some([c, e]) => Ok((*c, *e)),
                    _ => Err(err(file, x.span, key, "each polynomial term is (coefficient exponent)")),
                })
                .collect::<Result<_, _>>()?;
            scalar_only(TimeFunction::Polynomial(terms))
        }
        "linearRamp" | "quadraticRamp" | "halfCosineRamp" | "quarterSineRamp" | "quarterCosineRamp" => {
            let kind_enum = match kind {
                "linearRamp" => RampKind::Linear,
                "quadraticRamp" => RampKind::Quadratic,
                "halfCosineRamp" => RampKind::HalfCosine,
                "quarterSineRamp" => RampKind::QuarterSine,
                _ => RampKind::QuarterCosine,
            };
            let start = coeff(file, key, coeffs, "start", Some(0.0), span)?;
            let duration = coeff(file, key, coeffs, "duration", None, span)?;
            if !(duration > 0.0) {
                return Err(err(file, span, &format!("{key}/duration"), format!("must be positive, found {duration}")));
            }
            scalar_only(TimeFunction::Ramp { kind: kind_enum, start, duration })
        }
        "sine" => {
            let d = coeffs.ok_or_else(|| err(file, span, key, "sine needs its coefficients"))?;
            let sub = |name: &str, default: f64| -> Result<Arc<TimeFunction>, FoamError> {
                if d.get(name).is_none() {
                    return Ok(Arc::new(TimeFunction::Constant(default)));
                }
                Ok(Arc::new(read_function1(file, d, name, 1)?.remove(0)))
            };
            let f = TimeFunction::Sine {
                amplitude: sub("amplitude", 1.0)?,
                frequency: coeff(file, key, Some(d), "frequency", None, span)?,
                t0: coeff(file, key, Some(d), "t0", Some(0.0), span)?,
                scale: sub("scale", 1.0)?,
                level: sub("level", 0.0)?,
            };
            scalar_only(f)
        }
        "scale" => {
            let d = coeffs.ok_or_else(|| err(file, span, key, "scale needs 'scale' and 'value'"))?;
            let s = Arc::new(read_function1(file, d, "scale", 1)?.remove(0));
            let v = read_function1(file, d, "value", ncomp)?;
            Ok(v.into_iter()
                .map(|vi| match vi {
                    TimeFunction::Constant(c) => s.scaled(c),
                    vi => TimeFunction::Product(s.clone(), Arc::new(vi)),
                })
                .collect())
        }
        "expression" => {
            let t = inline_or("expression").ok_or_else(|| err(file, span, key, "expression needs a quoted expression of t"))?;
            let src = t.token.as_str().ok_or_else(|| err(file, t.span, key, "expression needs a quoted expression of t"))?;
            let f = Expression::parse(src).map_err(|e| err(file, t.span, key, e.to_string()))?;
            scalar_only(TimeFunction::Expression(f))
        }
        other => Err(err(
            file,
            span,
            key,
            format!(
                "unsupported Function1 type '{other}' (fbi knows constant, table, tableFile, polynomial, linearRamp, quadraticRamp, \
                 halfCosineRamp, quarterSineRamp, quarterCosineRamp, sine, scale, zero, one, expression)"
            ),
        )),
    }
}

fn table(file: &Path, key: &str, t: &Tok, ncomp: usize) -> Result<Vec<TimeFunction>, FoamError> {
    let bad = |span: Span| err(file, span, key, format!("table rows are (t value) with a {ncomp}-component value"));
    let rows: Vec<Vec<f64>> = match &t.token {
        Token::List(l) => l.iter().map(|r| numbers(&r.token).filter(|v| v.len() == ncomp + 1).ok_or_else(|| bad(r.span))).collect::<Result<_, _>>()?,
        Token::Numeric(n) => n.elements().map(|e| e.to_vec()).filter(|e| e.len() == ncomp + 1).collect(),
        _ => return Err(bad(t.span)),
    };
    if rows.is_empty() {
        return Err(err(file, t.span, key, "table is empty"));
    }
    for w in rows.windows(2) {
        if !(w[1][0] > w[0][0]) {
            return Err(err(file, t.span, key, format!("table times must increase: {} after {}", w[1][0], w[0][0])));
        }
    }
    Ok((0..ncomp).map(|c| TimeFunction::Table(rows.iter().map(|r| (r[0], r[c + 1])).collect())).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str, ncomp: usize) -> Result<Vec<TimeFunction>, FoamError> {
        let f = crate::foam::parse_str(text, "test/0/U").unwrap();
        read_function1(Path::new("test/0/U"), &f.body, "uniformValue", ncomp)
    }

    fn at(f: &[TimeFunction], t: f64) -> Vec<f64> {
        f.iter().map(|g| g.eval(t).unwrap()).collect()
    }

    #[test]
    fn paper_inflow_in_all_three_spellings() {
        let exact = |t: f64| if t < 0.1 { 0.5 * (1.0 - (10.0 * std::f64::consts::PI * t).cos()) } else { 1.0 };
        let dict_form = "uniformValue { type scale; scale { type halfCosineRamp; start 0; duration 0.1; } value constant (1 0 0); }";
        let coeffs_form = "uniformValue scale; uniformValueCoeffs { scale halfCosineRamp; scaleCoeffs { start 0; duration 0.1; } value constant (1 0 0); }";
        for text in [dict_form, coeffs_form] {
            let f = read(text, 3).unwrap();
            for t in [0.0, 0.013, 0.05, 0.0999, 0.2] {
                let v = at(&f, t);
                assert!((v[0] - exact(t)).abs() < 1e-15 && v[1] == 0.0 && v[2] == 0.0, "{text} at {t}: {v:?}");
            }
        }
        let f = read("uniformValue expression \"0.5*(1-cos(10*pi*t))\";", 1).unwrap();
        assert!((f[0].eval(0.03).unwrap() - exact(0.03)).abs() < 1e-14);
    }

    #[test]
    fn tables_constants_sine_polynomial() {
        let f = read("uniformValue table ((0 (0 0 0)) (1 (2 0 -1)));", 3).unwrap();
        assert_eq!(at(&f, 0.5), vec![1.0, 0.0, -0.5]);
        assert_eq!(at(&read("uniformValue (1 2 3);", 3).unwrap(), 7.0), vec![1.0, 2.0, 3.0]);
        assert_eq!(at(&read("uniformValue constant 4;", 1).unwrap(), 1.0), vec![4.0]);
        let s = read("uniformValue sine; uniformValueCoeffs { frequency 2; amplitude 3; level 1; }", 1).unwrap();
        assert!((s[0].eval(0.125).unwrap() - 4.0).abs() < 1e-14);
        let p = read("uniformValue polynomial ((1 0) (2 2));", 1).unwrap();
        assert_eq!(p[0].eval(3.0).unwrap(), 19.0);
        assert!((p[0].integral(0.0, 3.0).unwrap() - 21.0).abs() < 1e-12);
    }

    #[test]
    fn bad_function1_names_place() {
        let e = read("uniformValue\n    cosineRamp;", 1).unwrap_err().to_string();
        assert!(e.contains("test/0/U:2:5: uniformValue: unsupported Function1 type 'cosineRamp'"), "{e}");
        let e = read("uniformValue table ((0 1) (0 2));", 1).unwrap_err().to_string();
        assert!(e.contains("table times must increase"), "{e}");
        let e = read("uniformValue (1 2);", 3).unwrap_err().to_string();
        assert!(e.contains("expected a value with 3 component(s)"), "{e}");
        let e = read("uniformValue { type linearRamp; duration -1; }", 1).unwrap_err().to_string();
        assert!(e.contains("uniformValue/duration: must be positive"), "{e}");
    }

    #[test]
    fn table_interpolates_and_clamps() {
        let f = TimeFunction::table(vec![(0.0, 0.0), (1.0, 50.0), (2.0, 0.0)]).unwrap();
        assert_eq!(f.eval(-1.0).unwrap(), 0.0);
        assert_eq!(f.eval(0.5).unwrap(), 25.0);
        assert_eq!(f.eval(1.5).unwrap(), 25.0);
        assert_eq!(f.eval(3.0).unwrap(), 0.0);
        assert!((f.integral(0.0, 2.0).unwrap() - 50.0).abs() < 1e-9);
    }

    #[test]
    fn integral_and_derivative_of_smooth_function() {
        let f = TimeFunction::expression("cos(t)").unwrap();
        assert!((f.integral(0.0, 2.0).unwrap() - 2f64.sin()).abs() < 1e-12);
        assert!((f.derivative(0.3).unwrap() + 0.3f64.sin()).abs() < 1e-8);
    }

    #[test]
    fn the_static_load_ramp_is_not_clamped() {
        let f = TimeFunction::proportional(2.0);
        assert_eq!(f.eval(1.0).unwrap(), 0.5);
        assert_eq!(f.eval(3.0).unwrap(), 1.5);
        assert_eq!(f.eval(-2.0).unwrap(), -1.0);
    }
}
