//! Compiled expressions: parameters folded to constants, `.func` calls
//! inlined, voltage probes resolved to the edge's branch voltage, evaluated
//! with forward-mode dual numbers so that slopes are exact.
//!
//! Functions follow ngspice 39's B-source semantics (checked by running
//! ngspice): `x^y`, `x**y` and `pow(x,y)` are |x|^y; `pwr(x,y)` is
//! sgn(x)·|x|^y; `u(0) = 0.5`; `sgn(0) = 0`; `ln` and `log` are natural
//! logarithms; `pwl(x, x1,y1, …)` interpolates linearly and extrapolates with
//! the end segments. Where ngspice aborts or clamps (sqrt or log of a negative
//! number, division by zero), the result here is not finite and the solver
//! reports the edge and tension instead of continuing.
//!
//! Constants (`.param`, element values, everything outside a B-source) are
//! evaluated in ngspice by its other parser, numparam, which swaps two
//! functions: there `pwr(x,y)` is |x|^y and `pow(x,y)` is C's `pow` (−8 for
//! pow(−2,3), NaN for pow(−2,0.5)). [`Compiler`] follows that in constant
//! context (no probe scope), so a deck means in sncircuit what it means in
//! ngspice.

use sncircuit_netlist::ast::{BinOp, Name, SExpr, SExprKind, UnOp};
use sncircuit_netlist::{Diagnostic, Span};
use std::collections::{HashMap, HashSet};
use std::sync::Arc;

/// Built-in functions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Builtin {
    Abs,
    Sgn,
    Pwr,
    Pow,
    /// C's `pow` (numparam's `pow`): x^y with the sign of x for integer y.
    RealPow,
    Sqrt,
    Exp,
    Ln,
    Log10,
    Sin,
    Cos,
    Tan,
    Tanh,
    Sinh,
    Cosh,
    Atan,
    Asin,
    Acos,
    Asinh,
    Acosh,
    Atanh,
    Min,
    Max,
    U,
    Uramp,
    Floor,
    Ceil,
    Nint,
}

impl Builtin {
    pub fn lookup(name: &str) -> Option<(Builtin, usize)> {
        use Builtin::*;
        Some(match name {
            "abs" => (Abs, 1),
            "sgn" | "sign" => (Sgn, 1),
            "pwr" => (Pwr, 2),
            "pow" => (Pow, 2),
            "sqrt" => (Sqrt, 1),
            "exp" => (Exp, 1),
            "ln" | "log" => (Ln, 1),
            "log10" => (Log10, 1),
            "sin" => (Sin, 1),
            "cos" => (Cos, 1),
            "tan" => (Tan, 1),
            "tanh" => (Tanh, 1),
            "sinh" => (Sinh, 1),
            "cosh" => (Cosh, 1),
            "atan" | "arctan" => (Atan, 1),
            "asin" => (Asin, 1),
            "acos" => (Acos, 1),
            "asinh" => (Asinh, 1),
            "acosh" => (Acosh, 1),
            "atanh" => (Atanh, 1),
            "min" => (Min, 2),
            "max" => (Max, 2),
            "u" => (U, 1),
            "uramp" => (Uramp, 1),
            "floor" => (Floor, 1),
            "ceil" => (Ceil, 1),
            "nint" => (Nint, 1),
            _ => return None,
        })
    }

    pub fn name(self) -> &'static str {
        use Builtin::*;
        match self {
            Abs => "abs",
            Sgn => "sgn",
            Pwr => "pwr",
            Pow | RealPow => "pow",
            Sqrt => "sqrt",
            Exp => "exp",
            Ln => "ln",
            Log10 => "log10",
            Sin => "sin",
            Cos => "cos",
            Tan => "tan",
            Tanh => "tanh",
            Sinh => "sinh",
            Cosh => "cosh",
            Atan => "atan",
            Asin => "asin",
            Acos => "acos",
            Asinh => "asinh",
            Acosh => "acosh",
            Atanh => "atanh",
            Min => "min",
            Max => "max",
            U => "u",
            Uramp => "uramp",
            Floor => "floor",
            Ceil => "ceil",
            Nint => "nint",
        }
    }
}

/// Names of every built-in function (for suggestions).
pub const BUILTIN_NAMES: &[&str] = &[
    "abs", "sgn", "pwr", "pow", "sqrt", "exp", "ln", "log", "log10", "sin", "cos", "tan", "tanh",
    "sinh", "cosh", "atan", "asin", "acos", "asinh", "acosh", "atanh", "min", "max", "u", "uramp",
    "floor", "ceil", "nint", "pwl",
];

/// A compiled expression in one variable `v` (the branch voltage).
#[derive(Debug, Clone, PartialEq)]
pub enum CExpr {
    Const(f64),
    Var,
    Un(UnOp, Box<CExpr>),
    Bin(BinOp, Box<CExpr>, Box<CExpr>),
    Tern(Box<CExpr>, Box<CExpr>, Box<CExpr>),
    Call(Builtin, Vec<CExpr>),
    Pwl(Box<CExpr>, Arc<[(f64, f64)]>),
}

/// A value and its derivative with respect to `v`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dual {
    pub v: f64,
    pub d: f64,
}

impl Dual {
    fn c(v: f64) -> Dual {
        Dual { v, d: 0.0 }
    }
    /// Chain rule that keeps a zero inner derivative exact (no 0·∞ = NaN).
    fn chain(v: f64, outer: f64, inner: f64) -> Dual {
        Dual {
            v,
            d: if inner == 0.0 { 0.0 } else { outer * inner },
        }
    }
}

fn step(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        0.0
    } else {
        0.5
    }
}

fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// |x|^y as a dual number (ngspice `^`, `**`, `pow`).
fn abs_pow(x: Dual, y: Dual) -> Dual {
    let a = x.v.abs();
    let v = a.powf(y.v);
    let mut d = 0.0;
    if x.d != 0.0 {
        let dx = if a == 0.0 {
            if y.v > 1.0 {
                0.0
            } else if y.v == 1.0 {
                sgn(x.v)
            } else {
                f64::INFINITY
            }
        } else {
            y.v * v / a * sgn(x.v)
        };
        d += dx * x.d;
    }
    if y.d != 0.0 && a > 0.0 {
        d += v * a.ln() * y.d;
    }
    Dual { v, d }
}

/// sgn(x)·|x|^y (ngspice `pwr`).
fn pwr(x: Dual, y: Dual) -> Dual {
    let p = abs_pow(x, y);
    let s = sgn(x.v);
    let dx_part = if x.d != 0.0 {
        let a = x.v.abs();
        if a == 0.0 {
            if y.v > 1.0 {
                0.0
            } else if y.v == 1.0 {
                x.d
            } else {
                f64::INFINITY * x.d.signum()
            }
        } else {
            y.v * p.v / a * x.d
        }
    } else {
        0.0
    };
    let dy_part = if y.d != 0.0 && x.v != 0.0 {
        s * p.v * x.v.abs().ln() * y.d
    } else {
        0.0
    };
    Dual {
        v: s * p.v,
        d: dx_part + dy_part,
    }
}

/// Linear interpolation with linear extrapolation (ngspice `pwl`).
pub fn pwl_eval(pts: &[(f64, f64)], x: f64) -> (f64, f64) {
    let n = pts.len();
    if n == 1 {
        return (pts[0].1, 0.0);
    }
    let k = match pts.binary_search_by(|p| p.0.partial_cmp(&x).unwrap_or(std::cmp::Ordering::Less))
    {
        Ok(i) => i.min(n - 2),
        Err(i) => i.clamp(1, n - 1) - 1,
    };
    let (x0, y0) = pts[k];
    let (x1, y1) = pts[k + 1];
    let s = (y1 - y0) / (x1 - x0);
    // Anchor at the nearer end so that values near a breakpoint (e.g. 0) keep
    // full relative accuracy.
    if (x - x0).abs() <= (x - x1).abs() {
        (y0 + s * (x - x0), s)
    } else {
        (y1 + s * (x - x1), s)
    }
}

impl CExpr {
    /// Evaluates value and exact derivative at branch voltage `v`.
    pub fn eval(&self, v: f64) -> Dual {
        use Builtin::*;
        match self {
            CExpr::Const(c) => Dual::c(*c),
            CExpr::Var => Dual { v, d: 1.0 },
            CExpr::Un(op, a) => {
                let a = a.eval(v);
                match op {
                    UnOp::Neg => Dual { v: -a.v, d: -a.d },
                    UnOp::Plus => a,
                    UnOp::Not => Dual::c(if a.v == 0.0 { 1.0 } else { 0.0 }),
                }
            }
            CExpr::Bin(op, a, b) => {
                let x = a.eval(v);
                let y = b.eval(v);
                let t = |c: bool| Dual::c(if c { 1.0 } else { 0.0 });
                match op {
                    BinOp::Add => Dual {
                        v: x.v + y.v,
                        d: x.d + y.d,
                    },
                    BinOp::Sub => Dual {
                        v: x.v - y.v,
                        d: x.d - y.d,
                    },
                    BinOp::Mul => Dual {
                        v: x.v * y.v,
                        d: (if x.d == 0.0 { 0.0 } else { x.d * y.v })
                            + (if y.d == 0.0 { 0.0 } else { x.v * y.d }),
                    },
                    BinOp::Div => Dual {
                        v: x.v / y.v,
                        d: (x.d * y.v - x.v * y.d) / (y.v * y.v),
                    },
                    BinOp::Pow => abs_pow(x, y),
                    BinOp::Lt => t(x.v < y.v),
                    BinOp::Le => t(x.v <= y.v),
                    BinOp::Gt => t(x.v > y.v),
                    BinOp::Ge => t(x.v >= y.v),
                    BinOp::Eq => t(x.v == y.v),
                    BinOp::Ne => t(x.v != y.v),
                    BinOp::And => t(x.v != 0.0 && y.v != 0.0),
                    BinOp::Or => t(x.v != 0.0 || y.v != 0.0),
                }
            }
            CExpr::Tern(c, a, b) => {
                if c.eval(v).v != 0.0 {
                    a.eval(v)
                } else {
                    b.eval(v)
                }
            }
            CExpr::Pwl(x, pts) => {
                let x = x.eval(v);
                let (y, s) = pwl_eval(pts, x.v);
                Dual::chain(y, s, x.d)
            }
            CExpr::Call(f, args) => {
                let x = args[0].eval(v);
                let c = |val: f64, outer: f64| Dual::chain(val, outer, x.d);
                match f {
                    Abs => c(x.v.abs(), sgn(x.v)),
                    Sgn => Dual::c(sgn(x.v)),
                    Pwr => pwr(x, args[1].eval(v)),
                    Pow => abs_pow(x, args[1].eval(v)),
                    RealPow => {
                        let y = args[1].eval(v);
                        let p = x.v.powf(y.v);
                        let mut d = 0.0;
                        if x.d != 0.0 {
                            d += y.v * x.v.powf(y.v - 1.0) * x.d;
                        }
                        if y.d != 0.0 {
                            d += p * x.v.ln() * y.d;
                        }
                        Dual { v: p, d }
                    }
                    Sqrt => {
                        let s = x.v.sqrt();
                        c(s, 0.5 / s)
                    }
                    Exp => {
                        let e = x.v.exp();
                        c(e, e)
                    }
                    Ln => c(x.v.ln(), 1.0 / x.v),
                    Log10 => c(x.v.log10(), 1.0 / (x.v * std::f64::consts::LN_10)),
                    Sin => c(x.v.sin(), x.v.cos()),
                    Cos => c(x.v.cos(), -x.v.sin()),
                    Tan => {
                        let t = x.v.tan();
                        c(t, 1.0 + t * t)
                    }
                    Tanh => {
                        let t = x.v.tanh();
                        c(t, 1.0 - t * t)
                    }
                    Sinh => c(x.v.sinh(), x.v.cosh()),
                    Cosh => c(x.v.cosh(), x.v.sinh()),
                    Atan => c(x.v.atan(), 1.0 / (1.0 + x.v * x.v)),
                    Asin => c(x.v.asin(), 1.0 / (1.0 - x.v * x.v).sqrt()),
                    Acos => c(x.v.acos(), -1.0 / (1.0 - x.v * x.v).sqrt()),
                    Asinh => c(x.v.asinh(), 1.0 / (x.v * x.v + 1.0).sqrt()),
                    Acosh => c(x.v.acosh(), 1.0 / (x.v * x.v - 1.0).sqrt()),
                    Atanh => c(x.v.atanh(), 1.0 / (1.0 - x.v * x.v)),
                    Min | Max => {
                        let y = args[1].eval(v);
                        let pick_x = if *f == Min { x.v <= y.v } else { x.v >= y.v };
                        if pick_x {
                            x
                        } else {
                            y
                        }
                    }
                    U => Dual::c(step(x.v)),
                    Uramp => c(x.v * step(x.v), step(x.v)),
                    Floor => Dual::c(x.v.floor()),
                    Ceil => Dual::c(x.v.ceil()),
                    Nint => Dual::c(x.v.round_ties_even()),
                }
            }
        }
    }

    /// Folds constant subtrees.
    pub fn fold(self) -> CExpr {
        match self {
            CExpr::Un(op, a) => {
                let a = a.fold();
                let e = CExpr::Un(op, Box::new(a));
                e.const_or_self()
            }
            CExpr::Bin(op, a, b) => {
                CExpr::Bin(op, Box::new(a.fold()), Box::new(b.fold())).const_or_self()
            }
            CExpr::Tern(c, a, b) => {
                let c = c.fold();
                if let CExpr::Const(k) = c {
                    return if k != 0.0 { a.fold() } else { b.fold() };
                }
                CExpr::Tern(Box::new(c), Box::new(a.fold()), Box::new(b.fold()))
            }
            CExpr::Call(f, args) => {
                CExpr::Call(f, args.into_iter().map(CExpr::fold).collect()).const_or_self()
            }
            CExpr::Pwl(x, p) => CExpr::Pwl(Box::new(x.fold()), p).const_or_self(),
            e => e,
        }
    }

    fn const_or_self(self) -> CExpr {
        if self.is_const() {
            CExpr::Const(self.eval(0.0).v)
        } else {
            self
        }
    }

    pub fn is_const(&self) -> bool {
        match self {
            CExpr::Const(_) => true,
            CExpr::Var => false,
            CExpr::Un(_, a) => a.is_const(),
            CExpr::Bin(_, a, b) => a.is_const() && b.is_const(),
            CExpr::Tern(c, a, b) => c.is_const() && a.is_const() && b.is_const(),
            CExpr::Call(_, args) => args.iter().all(CExpr::is_const),
            CExpr::Pwl(x, _) => x.is_const(),
        }
    }

    /// Writes the expression in ngspice syntax with `v` substituted.
    pub fn to_ngspice(&self, v: &str) -> String {
        use crate::family::num;
        match self {
            CExpr::Const(c) => {
                if *c < 0.0 {
                    format!("({})", num(*c))
                } else {
                    num(*c)
                }
            }
            CExpr::Var => v.to_string(),
            CExpr::Un(op, a) => {
                let s = a.to_ngspice(v);
                match op {
                    UnOp::Neg => format!("(-{s})"),
                    UnOp::Plus => s,
                    UnOp::Not => format!("(!{s})"),
                }
            }
            CExpr::Bin(op, a, b) => {
                format!("({}{}{})", a.to_ngspice(v), op.symbol(), b.to_ngspice(v))
            }
            CExpr::Tern(c, a, b) => format!(
                "({} ? {} : {})",
                c.to_ngspice(v),
                a.to_ngspice(v),
                b.to_ngspice(v)
            ),
            CExpr::Call(f, args) => format!(
                "{}({})",
                f.name(),
                args.iter()
                    .map(|a| a.to_ngspice(v))
                    .collect::<Vec<_>>()
                    .join(",")
            ),
            CExpr::Pwl(x, pts) => {
                let mut s = format!("pwl({}", x.to_ngspice(v));
                for (a, b) in pts.iter() {
                    s.push_str(&format!(",{},{}", num(*a), num(*b)));
                }
                s.push(')');
                s
            }
        }
    }
}

/// How an edge's probes map to its branch voltage.
#[derive(Debug, Clone)]
pub struct ProbeScope {
    /// The element's own terminals (lower-case names; `None` for ground).
    pub pos: Option<String>,
    pub neg: Option<String>,
    /// Every node of the circuit (to tell a typo from another node).
    pub known_nodes: std::collections::HashSet<String>,
    /// Element name, for messages.
    pub element: String,
}

/// Dependence of a sub-expression on the node potentials.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Dep {
    Const,
    /// ca·y_pos + cb·y_neg (+ constant).
    Affine(f64, f64),
    /// A nonlinear function of y_pos − y_neg only.
    Branch,
}

/// User functions: name → (argument names, body).
pub type Funcs = HashMap<String, (Vec<String>, SExpr)>;

/// Compiles expressions against parameters, functions and an optional probe scope.
pub struct Compiler<'a> {
    pub params: &'a HashMap<String, f64>,
    pub funcs: &'a Funcs,
    pub scope: Option<&'a ProbeScope>,
    /// Function-argument bindings while inlining a `.func`: the compiled
    /// argument, its dependence, tree height and node count.
    bindings: Vec<HashMap<String, (CExpr, Dep, usize, usize)>>,
    /// Heights of the sub-expressions compiled so far (see `compile`).
    heights: Vec<usize>,
    /// Nodes compiled so far, argument copies included.
    size: usize,
    stack: Vec<String>,
    /// Names (parameters, functions) and nodes whose definition already
    /// failed with an error: uses of them are reported as [`codes::FOLLOW_ON`].
    failed: Option<(&'a HashSet<String>, &'a HashSet<String>)>,
}

pub mod codes {
    pub const OTHER_VOLTAGE: &str = "E0201";
    pub const UNKNOWN_PARAM: &str = "E0202";
    pub const UNKNOWN_FUNC: &str = "E0203";
    pub const ARITY: &str = "E0204";
    pub const RECURSION: &str = "E0211";
    pub const CURRENT_PROBE: &str = "E0219";
    pub const NOT_CONSTANT: &str = "E0220";
    pub const PWL_ARGS: &str = "E0221";
    pub const UNKNOWN_NODE: &str = "E0222";
    /// Not shown: an error caused by an earlier error (a use of a parameter,
    /// function, model or node whose definition failed). `elaborate` drops
    /// these from its diagnostics.
    pub const FOLLOW_ON: &str = "E0299";
    pub const TOO_COMPLEX: &str = "E0225";
}

/// Maximum height of a compiled expression: evaluation, folding and
/// dropping recurse on it. Above the parser's limit, so that only `.func`
/// inlining can reach it.
pub const MAX_HEIGHT: usize = 800;
/// Maximum number of nodes of a compiled expression after `.func` calls are
/// inlined (each call copies its body and every use of an argument copies
/// the argument, so nested calls can grow exponentially).
pub const MAX_SIZE: usize = 200_000;

#[cold]
#[inline(never)]
fn too_complex(span: Span) -> Diagnostic {
    Diagnostic::error(
        codes::TOO_COMPLEX,
        format!(
            "expression too large after expanding `.func` calls \
             (more than {MAX_SIZE} operations or nested deeper than {MAX_HEIGHT})"
        ),
    )
    .at(span)
    .label("expands to too large an expression")
    .help("simplify the expression or its functions; every use of a .func argument copies it")
}

/// Notes that an error arose inside a `.func` call, one note for the whole
/// chain of nested calls (outermost first).
fn expansion_note(mut d: Diagnostic, name: &str) -> Diagnostic {
    const ONE: &str = "while expanding a call of function ";
    const MANY: &str = "while expanding nested calls of functions ";
    match d.notes.last_mut() {
        Some(n) if n.starts_with(ONE) => *n = format!("{MANY}`{name}` -> {}", &n[ONE.len()..]),
        Some(n) if n.starts_with(MANY) => *n = format!("{MANY}`{name}` -> {}", &n[MANY.len()..]),
        _ => d.notes.push(format!("{ONE}`{name}`")),
    }
    d
}

/// An error that only repeats an earlier one (dropped by `elaborate`).
pub fn follow_on(span: Span) -> Diagnostic {
    Diagnostic::error(codes::FOLLOW_ON, "follows from an earlier error").at(span)
}

/// The dependence of `a op b` when it stays affine in the node potentials
/// (sums, differences, products with constants).
#[inline(never)]
fn affine(op: BinOp, ca: &CExpr, cb: &CExpr, da: Dep, db: Dep) -> Option<Dep> {
    match (op, da, db) {
        (_, Dep::Const, Dep::Const) => Some(Dep::Const),
        (BinOp::Add, Dep::Affine(x1, y1), Dep::Affine(x2, y2)) => {
            Some(Dep::Affine(x1 + x2, y1 + y2))
        }
        (BinOp::Sub, Dep::Affine(x1, y1), Dep::Affine(x2, y2)) => {
            Some(Dep::Affine(x1 - x2, y1 - y2))
        }
        (BinOp::Add | BinOp::Sub, Dep::Affine(x, y), Dep::Const) => Some(Dep::Affine(x, y)),
        (BinOp::Add, Dep::Const, Dep::Affine(x, y)) => Some(Dep::Affine(x, y)),
        (BinOp::Sub, Dep::Const, Dep::Affine(x, y)) => Some(Dep::Affine(-x, -y)),
        (BinOp::Mul | BinOp::Div, Dep::Affine(x, y), Dep::Const) => {
            let k = cb.clone().fold();
            match k {
                CExpr::Const(k) => {
                    let k = if op == BinOp::Mul { k } else { 1.0 / k };
                    Some(Dep::Affine(x * k, y * k))
                }
                _ => None,
            }
        }
        (BinOp::Mul, Dep::Const, Dep::Affine(x, y)) => match ca.clone().fold() {
            CExpr::Const(k) => Some(Dep::Affine(x * k, y * k)),
            _ => None,
        },
        _ => None,
    }
}

impl<'a> Compiler<'a> {
    pub fn new(
        params: &'a HashMap<String, f64>,
        funcs: &'a Funcs,
        scope: Option<&'a ProbeScope>,
    ) -> Compiler<'a> {
        Compiler {
            params,
            funcs,
            scope,
            bindings: Vec::new(),
            heights: Vec::new(),
            size: 0,
            stack: Vec::new(),
            failed: None,
        }
    }

    /// Treats uses of these names (parameters, functions) and nodes as
    /// consequences of earlier errors rather than as unknown.
    pub fn with_failed(
        mut self,
        names: &'a HashSet<String>,
        nodes: &'a HashSet<String>,
    ) -> Compiler<'a> {
        self.failed = Some((names, nodes));
        self
    }

    fn failed_name(&self, name: &str) -> bool {
        self.failed.is_some_and(|(n, _)| n.contains(name))
    }

    fn failed_node(&self, node: &str) -> bool {
        self.failed.is_some_and(|(_, n)| n.contains(node))
    }

    /// Compiles to a constant (element values, model parameters).
    pub fn constant(&mut self, e: &SExpr, what: &str) -> Result<f64, Diagnostic> {
        let (c, _) = self.compile(e)?;
        match c.fold() {
            CExpr::Const(v) => Ok(v),
            _ => Err(
                Diagnostic::error(codes::NOT_CONSTANT, format!("{what} must be a constant"))
                    .at(e.span)
                    .label("depends on a voltage")
                    .help("only B-source current expressions may use V(...)"),
            ),
        }
    }

    /// Compiles a B-source current expression to a function of its branch
    /// voltage, checking that it depends on nothing else.
    pub fn branch_function(&mut self, e: &SExpr) -> Result<CExpr, Diagnostic> {
        let (c, dep) = self.compile(e)?;
        if let Dep::Affine(a, b) = dep {
            if !self.aligned(a, b) {
                return Err(self.other_voltage(e.span));
            }
        }
        Ok(c.fold())
    }

    fn aligned(&self, a: f64, b: f64) -> bool {
        let s = self.scope.expect("scope");
        s.pos.is_none() || s.neg.is_none() || (a + b).abs() <= 1e-12 * (a.abs() + b.abs())
    }

    fn other_voltage(&self, span: Span) -> Diagnostic {
        let s = self.scope.expect("scope");
        let br = format!(
            "V({},{})",
            s.pos.as_deref().unwrap_or("0"),
            s.neg.as_deref().unwrap_or("0")
        );
        Diagnostic::error(
            codes::OTHER_VOLTAGE,
            format!(
                "B-source edge `{}` must depend only on its own branch voltage {br}",
                s.element
            ),
        )
        .at(span)
        .label("depends on the node potentials separately, not only on their difference")
        .help(format!("write the current as a function of {br}"))
    }

    /// Combines dependences for a nonlinear operation.
    fn nonlinear(&self, deps: &[(Dep, Span)]) -> Result<Dep, Diagnostic> {
        let mut out = Dep::Const;
        for (d, span) in deps {
            match d {
                Dep::Const => {}
                Dep::Branch => out = Dep::Branch,
                Dep::Affine(a, b) => {
                    if !self.aligned(*a, *b) {
                        return Err(self.other_voltage(*span));
                    }
                    out = Dep::Branch;
                }
            }
        }
        Ok(out)
    }

    /// Compiles one node, keeping track of the height and size of the result
    /// so that `.func` inlining cannot build a tree too deep to evaluate or too
    /// large to hold. The height of every compiled sub-expression is pushed on
    /// `heights`; a node's height is one more than the largest pushed while it
    /// was compiled (a conservative bound).
    fn compile(&mut self, e: &SExpr) -> Result<(CExpr, Dep), Diagnostic> {
        let mark = self.heights.len();
        self.size += 1;
        let r = if self.size > MAX_SIZE {
            Err(too_complex(e.span))
        } else {
            self.compile_node(e)
        };
        let h = 1 + self.heights.drain(mark..).max().unwrap_or(0);
        self.heights.push(h);
        if r.is_ok() && (h > MAX_HEIGHT || self.size > MAX_SIZE) {
            return Err(too_complex(e.span));
        }
        r
    }

    fn compile_node(&mut self, e: &SExpr) -> Result<(CExpr, Dep), Diagnostic> {
        match &e.kind {
            SExprKind::Num(v) => Ok((CExpr::Const(*v), Dep::Const)),
            SExprKind::Ident(name) => self.ident(e, name),
            SExprKind::Voltage { pos, neg } => self.voltage(e, pos, neg.as_ref()),
            SExprKind::Current(dev) => Err(self.current_probe(e, dev)),
            SExprKind::Unary(op, a) => self.unary(*op, a),
            SExprKind::Binary(op, a, b) => self.binary(*op, a, b),
            SExprKind::Ternary(c, a, b) => self.ternary(c, a, b),
            SExprKind::Call(name, args) => self.call(e, name, args),
        }
    }

    // One function per node kind, so that the recursion only pays for the
    // stack frame of the kind at hand (unoptimised builds give a function
    // one slot per local of every match arm).
    #[inline(never)]
    fn unary(&mut self, op: UnOp, a: &SExpr) -> Result<(CExpr, Dep), Diagnostic> {
        let (c, d) = self.compile(a)?;
        let dep = match (op, d) {
            (UnOp::Not, Dep::Affine(..)) => self.nonlinear(&[(d, a.span)])?,
            (UnOp::Neg, Dep::Affine(x, y)) => Dep::Affine(-x, -y),
            (_, d) => d,
        };
        Ok((CExpr::Un(op, Box::new(c)), dep))
    }

    #[inline(never)]
    fn binary(&mut self, op: BinOp, a: &SExpr, b: &SExpr) -> Result<(CExpr, Dep), Diagnostic> {
        let (ca, da) = self.compile(a)?;
        let (cb, db) = self.compile(b)?;
        let dep = match affine(op, &ca, &cb, da, db) {
            Some(d) => d,
            None => self.nonlinear(&[(da, a.span), (db, b.span)])?,
        };
        Ok((CExpr::Bin(op, Box::new(ca), Box::new(cb)), dep))
    }

    #[inline(never)]
    fn ternary(&mut self, c: &SExpr, a: &SExpr, b: &SExpr) -> Result<(CExpr, Dep), Diagnostic> {
        let (cc, dc) = self.compile(c)?;
        let (ca, da) = self.compile(a)?;
        let (cb, db) = self.compile(b)?;
        let dep = self.nonlinear(&[(dc, c.span), (da, a.span), (db, b.span)])?;
        Ok((CExpr::Tern(Box::new(cc), Box::new(ca), Box::new(cb)), dep))
    }

    /// A parameter, function argument or constant.
    #[inline(never)]
    fn ident(&mut self, e: &SExpr, name: &str) -> Result<(CExpr, Dep), Diagnostic> {
        if let Some((c, d, h, n)) = self.bindings.last().and_then(|b| b.get(name)) {
            // A copy of the argument: count its nodes and height.
            let (c, d, h, n) = (c.clone(), *d, *h, *n);
            self.size += n;
            self.heights.push(h.saturating_sub(1));
            return Ok((c, d));
        }
        if let Some(v) = self.params.get(name) {
            return Ok((CExpr::Const(*v), Dep::Const));
        }
        match name {
            "pi" => return Ok((CExpr::Const(std::f64::consts::PI), Dep::Const)),
            "e" => return Ok((CExpr::Const(std::f64::consts::E), Dep::Const)),
            _ => {}
        }
        if self.failed_name(name) {
            return Err(follow_on(e.span));
        }
        let names: Vec<&str> = self.params.keys().map(String::as_str).collect();
        let mut d = Diagnostic::error(codes::UNKNOWN_PARAM, format!("unknown parameter `{name}`"))
            .at(e.span)
            .label("not defined");
        d = match sncircuit_netlist::suggest(name, &names) {
            Some(s) => d.help(format!("did you mean `{s}`?")),
            None => d.help(format!("define it with .param {name}=value")),
        };
        Err(d)
    }

    /// `V(pos)` or `V(pos,neg)` in terms of the branch voltage.
    #[inline(never)]
    fn voltage(
        &mut self,
        e: &SExpr,
        pos: &Name,
        neg: Option<&Name>,
    ) -> Result<(CExpr, Dep), Diagnostic> {
        let Some(scope) = self.scope else {
            return Err(Diagnostic::error(codes::NOT_CONSTANT, "a voltage cannot be used here")
                .at(e.span)
                .label("V(...) outside a B-source")
                .help("only B-source current expressions may use V(...); parameters and values are constants"));
        };
        let coef = |t: &str, nspan: Span| -> Result<(f64, f64), Diagnostic> {
            if t == "0" || t == "gnd" {
                return Ok((0.0, 0.0));
            }
            if scope.pos.as_deref() == Some(t) {
                return Ok((1.0, 0.0));
            }
            if scope.neg.as_deref() == Some(t) {
                return Ok((0.0, 1.0));
            }
            if self.failed_node(t) {
                return Err(follow_on(nspan));
            }
            if scope.known_nodes.contains(t) {
                Err(Diagnostic::error(
                    codes::OTHER_VOLTAGE,
                    format!(
                        "B-source edge `{}` must depend only on its own branch voltage V({},{})",
                        scope.element,
                        scope.pos.as_deref().unwrap_or("0"),
                        scope.neg.as_deref().unwrap_or("0")
                    ),
                )
                .at(nspan)
                .label(format!("`{t}` is not a terminal of {}", scope.element))
                .help("an edge's current may depend only on the voltage across it"))
            } else {
                let names: Vec<&str> = scope.known_nodes.iter().map(String::as_str).collect();
                let d = Diagnostic::error(codes::UNKNOWN_NODE, format!("unknown node `{t}`"))
                    .at(nspan)
                    .label("no element connects to this node");
                Err(match sncircuit_netlist::suggest(t, &names) {
                    Some(s) => d.help(format!("did you mean `{s}`?")),
                    None => d.help("check the node name"),
                })
            }
        };
        let (a1, b1) = coef(&pos.text, pos.span)?;
        let (a2, b2) = match neg {
            Some(n) => coef(&n.text, n.span)?,
            None => (0.0, 0.0),
        };
        let (ca, cb) = (a1 - a2, b1 - b2);
        // Substitution: (y_pos, y_neg) = (v, 0), or (0, −v) when pos is ground.
        let k = if scope.pos.is_none() { -cb } else { ca };
        let c = if k == 0.0 {
            CExpr::Const(0.0)
        } else if k == 1.0 {
            CExpr::Var
        } else {
            CExpr::Bin(BinOp::Mul, Box::new(CExpr::Const(k)), Box::new(CExpr::Var))
        };
        let dep = if ca == 0.0 && cb == 0.0 {
            Dep::Const
        } else {
            Dep::Affine(ca, cb)
        };
        Ok((c, dep))
    }

    #[inline(never)]
    fn current_probe(&self, e: &SExpr, dev: &str) -> Diagnostic {
        Diagnostic::error(
            codes::CURRENT_PROBE,
            format!("current probe I({dev}) is not allowed"),
        )
        .at(e.span)
        .label("current-controlled")
        .help("edges are voltage-controlled: write the current as a function of the branch voltage")
    }

    fn call(&mut self, e: &SExpr, name: &str, args: &[SExpr]) -> Result<(CExpr, Dep), Diagnostic> {
        if let Some((params, body)) = self.funcs.get(name) {
            if params.len() != args.len() {
                return Err(Diagnostic::error(
                    codes::ARITY,
                    format!(
                        "function `{name}` takes {} argument(s), given {}",
                        params.len(),
                        args.len()
                    ),
                )
                .at(e.span)
                .label(format!("{} argument(s) given", args.len()))
                .help(format!("call it as {name}({})", params.join(", "))));
            }
            if self.stack.iter().any(|s| s == name) || self.stack.len() > 64 {
                let msg = if self.stack.iter().any(|s| s == name) {
                    format!("function `{name}` calls itself")
                } else {
                    format!("`.func` calls nested deeper than 64 (calling `{name}`)")
                };
                return Err(Diagnostic::error(codes::RECURSION, msg)
                    .at(e.span)
                    .label("recursive call")
                    .note(format!("call chain: {} -> {name}", self.stack.join(" -> ")))
                    .help(".func definitions may not be recursive"));
            }
            let mut bind = HashMap::new();
            for (p, a) in params.iter().zip(args) {
                let size0 = self.size;
                let (c, d) = self.compile(a)?;
                let h = self.heights.last().copied().unwrap_or(1);
                bind.insert(p.clone(), (c, d, h, self.size - size0));
            }
            self.bindings.push(bind);
            self.stack.push(name.to_string());
            let body = body.clone();
            let r = self.compile(&body);
            self.stack.pop();
            self.bindings.pop();
            return r.map_err(|d| expansion_note(d, name));
        }
        if name == "pwl" {
            if args.len() < 3 || args.len() % 2 == 0 {
                return Err(Diagnostic::error(
                    codes::PWL_ARGS,
                    "pwl(x, x1,y1, x2,y2, ...) needs x and at least one (x,y) pair",
                )
                .at(e.span)
                .help("write pwl(V(a,b), -1,-1, 0,0, 1,2)"));
            }
            let (x, dx) = self.compile(&args[0])?;
            let mut pts = Vec::new();
            for pair in args[1..].chunks(2) {
                let a = self.constant(&pair[0], "a pwl point")?;
                let b = self.constant(&pair[1], "a pwl point")?;
                pts.push((a, b));
            }
            for w in pts.windows(2) {
                if !(w[1].0 > w[0].0) {
                    return Err(Diagnostic::error(
                        codes::PWL_ARGS,
                        "pwl x values must increase strictly",
                    )
                    .at(e.span)
                    .label(format!(
                        "{} is followed by {}",
                        crate::family::num(w[0].0),
                        crate::family::num(w[1].0)
                    ))
                    .help("sort the points by their x value"));
                }
            }
            let dep = self.nonlinear(&[(dx, args[0].span)])?;
            return Ok((CExpr::Pwl(Box::new(x), pts.into()), dep));
        }
        let Some((mut b, arity)) = Builtin::lookup(name) else {
            if self.failed_name(name) {
                return Err(follow_on(e.span));
            }
            let mut names: Vec<&str> = BUILTIN_NAMES.to_vec();
            names.extend(self.funcs.keys().map(String::as_str));
            let d = Diagnostic::error(codes::UNKNOWN_FUNC, format!("unknown function `{name}`"))
                .at(e.span)
                .label("not a built-in or .func");
            return Err(match sncircuit_netlist::suggest(name, &names) {
                Some(s) => d.help(format!("did you mean `{s}`?")),
                None => d.help(
                    "define it with .func, or see docs/netlist.md for the built-in functions",
                ),
            });
        };
        if args.len() != arity {
            return Err(Diagnostic::error(
                codes::ARITY,
                format!("`{name}` takes {arity} argument(s), given {}", args.len()),
            )
            .at(e.span)
            .label(format!("{} argument(s) given", args.len()))
            .help(if arity == 1 {
                format!("call it as {name}(x)")
            } else {
                format!("call it as {name}(x, y)")
            }));
        }
        if self.scope.is_none() {
            // Constant context: ngspice's numparam meanings (module docs).
            b = match b {
                Builtin::Pwr => Builtin::Pow,
                Builtin::Pow => Builtin::RealPow,
                b => b,
            };
        }
        let mut cs = Vec::new();
        let mut deps = Vec::new();
        for a in args {
            let (c, d) = self.compile(a)?;
            cs.push(c);
            deps.push((d, a.span));
        }
        let dep = self.nonlinear(&deps)?;
        Ok((CExpr::Call(b, cs), dep))
    }
}

/// Recognises closed-form families in a compiled branch function:
/// `k·v` → linear, `w·pwr(k·v, α)` → power law.
pub fn recognise(e: &CExpr) -> Option<Recognised> {
    fn scale_of_var(e: &CExpr) -> Option<f64> {
        match e {
            CExpr::Var => Some(1.0),
            CExpr::Un(UnOp::Neg, a) => scale_of_var(a).map(|k| -k),
            CExpr::Un(UnOp::Plus, a) => scale_of_var(a),
            CExpr::Bin(BinOp::Mul, a, b) => match (&**a, &**b) {
                (CExpr::Const(k), x) | (x, CExpr::Const(k)) => scale_of_var(x).map(|s| s * k),
                _ => None,
            },
            CExpr::Bin(BinOp::Div, a, b) => match &**b {
                CExpr::Const(k) => scale_of_var(a).map(|s| s / k),
                _ => None,
            },
            // V(a)-V(b) in B1 a b compiles to v - 0 (V(b) is 0 in branch terms).
            CExpr::Bin(op @ (BinOp::Add | BinOp::Sub), a, b) => match (&**a, &**b) {
                (x, CExpr::Const(z)) if *z == 0.0 => scale_of_var(x),
                (CExpr::Const(z), x) if *z == 0.0 => {
                    scale_of_var(x).map(|s| if *op == BinOp::Sub { -s } else { s })
                }
                _ => None,
            },
            _ => None,
        }
    }
    fn power_of(e: &CExpr) -> Option<(f64, f64)> {
        match e {
            CExpr::Call(Builtin::Pwr, args) => {
                let k = scale_of_var(&args[0])?;
                let CExpr::Const(a) = args[1] else {
                    return None;
                };
                if !(a > 0.0) {
                    return None;
                }
                Some((k.signum() * k.abs().powf(a), a))
            }
            CExpr::Un(UnOp::Neg, a) => power_of(a).map(|(w, al)| (-w, al)),
            CExpr::Un(UnOp::Plus, a) => power_of(a),
            CExpr::Bin(BinOp::Mul, a, b) => match (&**a, &**b) {
                (CExpr::Const(k), x) | (x, CExpr::Const(k)) => {
                    power_of(x).map(|(w, al)| (w * k, al))
                }
                _ => None,
            },
            CExpr::Bin(BinOp::Div, a, b) => match &**b {
                CExpr::Const(k) => power_of(a).map(|(w, al)| (w / k, al)),
                _ => None,
            },
            _ => None,
        }
    }
    // A scale that overflows (V(a)*1e308*10) is left to the expression,
    // which evaluates it as written (0 at v = 0, not inf·0).
    if let Some(k) = scale_of_var(e) {
        return k.is_finite().then_some(Recognised::Linear(k));
    }
    power_of(e)
        .filter(|(w, a)| w.is_finite() && a.is_finite())
        .map(|(w, a)| Recognised::Power(w, a))
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Recognised {
    Linear(f64),
    Power(f64, f64),
}
