//! The deck as written: cards with spans, before any name is resolved.

use crate::source::Span;

/// An expression with file spans (card offsets already mapped).
pub type Expr = SExpr;

/// Expression node with a file span.
#[derive(Debug, Clone, PartialEq)]
pub struct SExpr {
    pub kind: SExprKind,
    pub span: Span,
}

pub use crate::expr::{BinOp, UnOp};

#[derive(Debug, Clone, PartialEq)]
pub enum SExprKind {
    Num(f64),
    Ident(String),
    Voltage { pos: Name, neg: Option<Name> },
    Current(String),
    Unary(UnOp, Box<SExpr>),
    Binary(BinOp, Box<SExpr>, Box<SExpr>),
    Ternary(Box<SExpr>, Box<SExpr>, Box<SExpr>),
    Call(String, Vec<SExpr>),
}

impl SExpr {
    pub fn num(v: f64, span: Span) -> SExpr {
        SExpr {
            kind: SExprKind::Num(v),
            span,
        }
    }

    /// Visits every node (pre-order).
    pub fn walk<'a>(&'a self, f: &mut dyn FnMut(&'a SExpr)) {
        f(self);
        match &self.kind {
            SExprKind::Unary(_, a) => a.walk(f),
            SExprKind::Binary(_, a, b) => {
                a.walk(f);
                b.walk(f);
            }
            SExprKind::Ternary(a, b, c) => {
                a.walk(f);
                b.walk(f);
                c.walk(f);
            }
            SExprKind::Call(_, args) => args.iter().for_each(|a| a.walk(f)),
            _ => {}
        }
    }
}

/// A name (node, element, model, parameter), lower-cased, with its span.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Name {
    pub text: String,
    pub span: Span,
}

/// The element letters we know.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
pub enum ElementKind {
    /// `R`: a linear resistor, or an edge of a `.model` family.
    R,
    /// `C`: a node's capacitance to ground.
    C,
    /// `V`: an independent DC voltage source.
    V,
    /// `I`: an independent DC current source.
    I,
    /// `B`: a behavioural current source `I={expr}`.
    B,
}

/// A `key=value` pair.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    pub name: Name,
    pub value: Expr,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Element {
    pub kind: ElementKind,
    pub name: Name,
    pub nodes: Vec<Name>,
    /// The value (R ohms, C farads, V volts, I amps, B current expression).
    pub value: Option<Expr>,
    /// For `R`: a model name instead of a value.
    pub model: Option<Name>,
    pub params: Vec<Param>,
    /// For `V` and `I`: a PULSE, SIN, EXP or PWL waveform (`value` is then
    /// the DC value, if the card gives one).
    pub wave: Option<WaveSpec>,
    pub span: Span,
}

/// A source waveform's keyword.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaveKind {
    Pulse,
    Sin,
    Exp,
    Pwl,
}

impl WaveKind {
    pub fn keyword(self) -> &'static str {
        match self {
            WaveKind::Pulse => "pulse",
            WaveKind::Sin => "sin",
            WaveKind::Exp => "exp",
            WaveKind::Pwl => "pwl",
        }
    }
}

/// `PULSE(…)`, `SIN(…)`, `EXP(…)` or `PWL(…) [r=…] [td=…]` on a source.
#[derive(Debug, Clone, PartialEq)]
pub struct WaveSpec {
    pub kind: WaveKind,
    /// The positional arguments, in order.
    pub args: Vec<Expr>,
    /// `r=` and `td=` (PWL only).
    pub params: Vec<Param>,
    /// The keyword and its arguments.
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct FuncDef {
    pub name: Name,
    pub args: Vec<Name>,
    pub body: Expr,
    pub span: Span,
}

/// A point list or a file for `pwl` models.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelTable {
    None,
    Points(Vec<(Expr, Expr)>),
    File { path: String, span: Span },
}

#[derive(Debug, Clone, PartialEq)]
pub struct ModelDef {
    pub name: Name,
    pub family: Name,
    pub params: Vec<Param>,
    pub table: ModelTable,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct IcDef {
    pub node: Name,
    pub value: Expr,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct DcDef {
    pub source: Name,
    pub start: Expr,
    pub stop: Expr,
    pub step: Expr,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct TranDef {
    pub tstep: Expr,
    pub tstop: Expr,
    pub tstart: Option<Expr>,
    pub tmax: Option<Expr>,
    pub uic: bool,
    pub span: Span,
}

/// One option of `.options`; a bare flag has no value.
#[derive(Debug, Clone, PartialEq)]
pub struct OptionDef {
    pub name: Name,
    pub value: Option<Expr>,
    /// A word value (`method=gear`): `value` is then `None`.
    pub word: Option<Name>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Item {
    Element(Element),
    Param(Vec<Param>),
    Func(FuncDef),
    Model(ModelDef),
    Ic(Vec<IcDef>),
    Op(Span),
    Dc(DcDef),
    Tran(TranDef),
    Options(Vec<OptionDef>),
    /// `.save` / `.print` / `.probe`: the output variables named, node
    /// voltages `v(x)` and voltage-source currents `i(vx)`, in card order.
    Save(Vec<Probe>),
    /// `.meas tran …`.
    Meas(Box<MeasDef>),
    /// `.subckt` … `.ends` (removed by flattening before elaboration).
    Subckt(SubcktDef),
    /// `X` instance of a subcircuit (removed by flattening).
    Instance(Instance),
}

/// An output variable of `.meas`, `.save` or `.print`: a node voltage
/// `V(a)` or `V(a,b)`, or (`current`) the branch current `I(vname)` of a
/// voltage source, whose name is then `pos` (and `neg` is `None`).
#[derive(Debug, Clone, PartialEq)]
pub struct Probe {
    pub pos: Name,
    pub neg: Option<Name>,
    /// `I(vname)`: the current through voltage source `pos`.
    pub current: bool,
}

/// Which crossing of a `.meas` condition: `rise=n`, `fall=n`, `cross=n`
/// (n ≥ 1, or `last`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Crossing {
    Rise(Option<u32>),
    Fall(Option<u32>),
    Cross(Option<u32>),
}

/// `V(x)=value` or `V(x) val=value` with its crossing and delay.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasCond {
    pub probe: Probe,
    pub val: Expr,
    pub crossing: Crossing,
    pub td: Option<Expr>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeasStat {
    Avg,
    Min,
    Max,
    Pp,
    Rms,
    Integ,
}

#[derive(Debug, Clone, PartialEq)]
pub enum MeasKind {
    /// `find V(x) at=t`.
    FindAt { probe: Probe, at: Expr },
    /// `when V(x)=v …`: the time of the crossing.
    When(MeasCond),
    /// `avg|min|max|pp|rms|integ V(x) [from=t1] [to=t2]`.
    Stat {
        stat: MeasStat,
        probe: Probe,
        from: Option<Expr>,
        to: Option<Expr>,
    },
    /// `trig V(x) val=… rise=… targ V(y) val=… fall=…`: targ − trig.
    TrigTarg {
        trig: Box<MeasCond>,
        targ: Box<MeasCond>,
    },
}

/// `.meas tran NAME …`.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasDef {
    pub name: Name,
    pub kind: MeasKind,
    pub span: Span,
}

/// `.subckt NAME port… [params:] [p=default …]` … `.ends`.
#[derive(Debug, Clone, PartialEq)]
pub struct SubcktDef {
    pub name: Name,
    pub ports: Vec<Name>,
    pub params: Vec<Param>,
    /// The cards between `.subckt` and `.ends` (nested definitions included).
    pub items: Vec<Item>,
    /// The `.subckt` card.
    pub span: Span,
    /// From the `.subckt` card to the `.ends` card.
    pub body: Span,
}

/// `Xname node… SUBCKT [params:] [p=value …]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Instance {
    pub name: Name,
    pub nodes: Vec<Name>,
    pub subckt: Name,
    pub params: Vec<Param>,
    pub span: Span,
}

/// Where a flattened subcircuit instance came from: its card and its
/// definition, for diagnostics about the elements it produced.
#[derive(Debug, Clone, PartialEq)]
pub struct InstanceOrigin {
    /// The instance path (`x1`, `x1.x2`).
    pub path: String,
    pub subckt: String,
    pub instance: Span,
    pub definition: Span,
    /// The definition from `.subckt` to `.ends`.
    pub body: Span,
}

/// A parsed deck: the title and the items of the top file and all included
/// files, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Deck {
    pub title: String,
    pub title_span: Span,
    pub items: Vec<Item>,
    /// What cards with syntax errors tried to define, so that elaboration
    /// does not report every later use of them as unknown.
    pub broken: Broken,
    /// The subcircuit instances flattened into `items`.
    pub instances: Vec<InstanceOrigin>,
}

/// Names defined by cards that failed to parse (lower case).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Broken {
    /// `.param`, `.func` and `.model` names, and element names.
    pub names: Vec<String>,
    /// Nodes named by element cards that failed to parse.
    pub nodes: Vec<String>,
}
