//! `.model` cards: what each resolves to on its own (`ModelBase`: a pwl
//! table, a resistor model or an edge family with its parameter values),
//! and the edge function of an element that names it (`instantiate`,
//! where the element's own parameters and the multiplier `m` apply). One
//! function per kind of model in each direction.

use super::element::{zero_resistance, M_ONLY};
use super::{codes, unknown_param, Elab};
use crate::family::{self, linear::Linear, pwl::Pwl, EdgeFn, ParamSpec};
use sncircuit_netlist::ast::*;
use sncircuit_netlist::{suggest, Diagnostic, Span};
use std::path::PathBuf;
use std::sync::Arc;

/// What a `.model` card resolves to before instance parameters apply.
#[derive(Debug, Clone)]
pub(super) enum ModelBase {
    Pwl(Arc<Pwl>),
    /// `.model NAME R(r=…)`: a linear resistor, its value on the card or
    /// the model's `r`.
    Resistor {
        r: Option<(f64, Span)>,
    },
    Family(FamilyModel),
}

/// A `.model` card of an edge family, before the element's parameters.
#[derive(Debug, Clone)]
pub(super) struct FamilyModel {
    def: &'static family::FamilyDef,
    /// Each parameter's value and where it was written (the family's
    /// default: at the family name).
    values: Vec<Option<(f64, Span)>>,
    /// The model's multiplier `m`.
    mult: Option<f64>,
    /// The model's name.
    name: String,
}

/// The parameters of a resistor model (listed in "unknown parameter"
/// messages).
const RESISTOR_MODEL: &[ParamSpec] = &[
    ParamSpec {
        name: "r",
        default: None,
        doc: "",
    },
    ParamSpec {
        name: "tc1",
        default: None,
        doc: "",
    },
    ParamSpec {
        name: "tc2",
        default: None,
        doc: "",
    },
    ParamSpec {
        name: "tnom",
        default: None,
        doc: "",
    },
];

impl Elab<'_> {
    /// A `.model` card with its values evaluated and checked.
    pub(super) fn model_base(&self, m: &ModelDef) -> Result<ModelBase, Diagnostic> {
        match m.family.text.as_str() {
            "pwl" => self.pwl_model(m),
            "r" | "res" => self.resistor_model(m),
            _ => self.family_model(m),
        }
    }

    /// `.model NAME pwl …`: the points on the card or in a CSV table.
    fn pwl_model(&self, m: &ModelDef) -> Result<ModelBase, Diagnostic> {
        let pts = match &m.table {
            ModelTable::Points(pts) => {
                let mut out = Vec::new();
                for (a, b) in pts {
                    out.push((
                        self.constant(a, "a pwl tension")?,
                        self.constant(b, "a pwl current")?,
                    ));
                }
                out
            }
            ModelTable::File { path, span } => self.read_table(path, *span)?,
            ModelTable::None => {
                return Err(Diagnostic::error(
                    codes::MISSING_PARAMETER,
                    format!("pwl model `{}` has no points", m.name.text),
                )
                .at(m.span)
                .help("write .model fe pwl (-1,-2) (0,0) (1,2)"))
            }
        };
        let table = Pwl::new(pts).map_err(|msg| {
            Diagnostic::error(
                codes::OUT_OF_RANGE,
                format!("pwl model `{}`: {msg}", m.name.text),
            )
            .at(m.span)
            .help("list (tension, current) points with increasing tensions")
        })?;
        Ok(ModelBase::Pwl(Arc::new(table)))
    }

    /// ngspice's resistor model: a default resistance; the temperature
    /// coefficients have no effect at TEMP = TNOM.
    fn resistor_model(&self, m: &ModelDef) -> Result<ModelBase, Diagnostic> {
        let mut r = None;
        for p in &m.params {
            match p.name.text.as_str() {
                "r" | "res" | "resistance" => {
                    r = Some((
                        self.constant(&p.value, "the model resistance")?,
                        p.value.span,
                    ))
                }
                "tc1" | "tc2" | "tce" | "tnom" => {
                    self.constant(&p.value, &format!("`{}`", p.name.text))?;
                }
                _ => {
                    return Err(unknown_param(
                        &p.name,
                        "resistor model",
                        RESISTOR_MODEL,
                        false,
                    ))
                }
            }
        }
        Ok(ModelBase::Resistor { r })
    }

    /// A model of an edge family (`family::lookup`): its parameters, with
    /// the family's defaults, and the multiplier `m`.
    fn family_model(&self, m: &ModelDef) -> Result<ModelBase, Diagnostic> {
        let Some(def) = family::lookup(&m.family.text) else {
            let mut names: Vec<&str> = family::REGISTRY.iter().map(|f| f.name).collect();
            names.push("pwl");
            let d = Diagnostic::error(
                codes::UNKNOWN_FAMILY,
                format!("unknown model family `{}`", m.family.text),
            )
            .at(m.family.span)
            .label("not an edge family");
            return Err(match suggest(&m.family.text, &names) {
                Some(s) => d.help(format!("did you mean `{s}`?")),
                None => d.help(format!("edge families: {}", names.join(", "))),
            });
        };
        let mut values: Vec<Option<(f64, Span)>> = def
            .params
            .iter()
            .map(|p| p.default.map(|v| (v, m.family.span)))
            .collect();
        let mut mult = None;
        for p in &m.params {
            if p.name.text == "m" {
                mult = Some(self.constant(&p.value, "the multiplier m")?);
                continue;
            }
            self.set_family_param(def, &mut values, p, "model parameter")?;
        }
        Ok(ModelBase::Family(FamilyModel {
            def,
            values,
            mult,
            name: m.name.text.clone(),
        }))
    }

    /// Sets the value of parameter `p` of family `def` in `values` (where
    /// it was written, too); `what` describes it in messages.
    fn set_family_param(
        &self,
        def: &family::FamilyDef,
        values: &mut [Option<(f64, Span)>],
        p: &Param,
        what: &str,
    ) -> Result<(), Diagnostic> {
        let Some(k) = def.params.iter().position(|s| s.name == p.name.text) else {
            return Err(unknown_param(&p.name, def.name, def.params, true));
        };
        values[k] = Some((
            self.constant(&p.value, &format!("{what} `{}`", p.name.text))?,
            p.value.span,
        ));
        Ok(())
    }

    /// The points of a pwl table file (CSV: tension, current; a header row
    /// and `#` comments allowed), relative to the netlist naming it.
    fn read_table(&self, path: &str, span: Span) -> Result<Vec<(f64, f64)>, Diagnostic> {
        let base = self
            .sources
            .file(span.file)
            .path
            .as_ref()
            .and_then(|p| p.parent().map(PathBuf::from));
        let p = PathBuf::from(path);
        let full = if p.is_absolute() {
            p
        } else {
            base.map(|b| b.join(&p)).unwrap_or(p)
        };
        let text = std::fs::read_to_string(&full).map_err(|e| {
            Diagnostic::error(
                codes::TABLE_FILE,
                format!("cannot read pwl table `{}`: {e}", full.display()),
            )
            .at(span)
            .label("cannot read this file")
            .help("the path is relative to the netlist that names it")
        })?;
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let mut pts = Vec::new();
        for (k, rec) in rdr.records().enumerate() {
            let rec = rec.map_err(|e| {
                Diagnostic::error(codes::TABLE_FILE, format!("`{}`: {e}", full.display())).at(span)
            })?;
            let line = rec.position().map(|p| p.line() as usize).unwrap_or(k + 1);
            let a = rec.get(0).and_then(|s| s.parse::<f64>().ok());
            let b = rec.get(1).and_then(|s| s.parse::<f64>().ok());
            match (a, b) {
                (Some(a), Some(b)) => pts.push((a, b)),
                _ if pts.is_empty() && k == 0 => continue, // header row
                _ => {
                    return Err(Diagnostic::error(
                        codes::TABLE_FILE,
                        format!(
                            "`{}` line {}: expected two numbers (tension, current)",
                            full.display(),
                            line
                        ),
                    )
                    .at(span)
                    .help("the table is a CSV file with a header row and columns zeta,mu"))
                }
            }
        }
        Ok(pts)
    }

    /// The edge function of element `el` of model `base`, with the
    /// element's parameters `inst` (all but `m`) and its multiplier `mult`.
    pub(super) fn instantiate(
        &self,
        base: &ModelBase,
        inst: &[&Param],
        mult: f64,
        el: &Element,
    ) -> Result<EdgeFn, Diagnostic> {
        if let (Some(v), false) = (&el.value, matches!(base, ModelBase::Resistor { .. })) {
            return Err(Diagnostic::error(
                codes::UNKNOWN_PARAMETER,
                format!(
                    "edge `{}` gives both a value and an edge-family model",
                    el.name.text
                ),
            )
            .at(v.span)
            .label("a resistance value")
            .help(
                "an edge of a .model family takes its parameters from the model: remove the value",
            ));
        }
        match base {
            ModelBase::Resistor { r } => self.resistor_edge(*r, inst, mult, el),
            ModelBase::Pwl(t) => pwl_edge(t, inst, mult, el),
            ModelBase::Family(fm) => self.family_edge(fm, inst, mult, el),
        }
    }

    /// An edge of a resistor model: the card's value, else the model's `r`.
    fn resistor_edge(
        &self,
        r: Option<(f64, Span)>,
        inst: &[&Param],
        mult: f64,
        el: &Element,
    ) -> Result<EdgeFn, Diagnostic> {
        if let Some(p) = inst.first() {
            return Err(unknown_param(&p.name, "resistor", &[], true));
        }
        let (r, span) = match (&el.value, r) {
            (Some(v), _) => (self.constant(v, "the resistance")?, v.span),
            (None, Some((r, s))) => (r, s),
            (None, None) => {
                return Err(Diagnostic::error(
                    codes::MISSING_PARAMETER,
                    format!("resistor `{}` has no resistance", el.name.text),
                )
                .at(el.span)
                .help("give a value (R1 a b 1k RMOD) or r= on the .model card"))
            }
        };
        if r == 0.0 {
            return Err(zero_resistance(el, span));
        }
        Ok(Arc::new(Linear::new(mult / r)))
    }

    /// An edge of a family model: the model's values, overridden by the
    /// element's, every parameter set, the gains scaled by the multipliers.
    fn family_edge(
        &self,
        fm: &FamilyModel,
        inst: &[&Param],
        mult: f64,
        el: &Element,
    ) -> Result<EdgeFn, Diagnostic> {
        let (def, name) = (fm.def, &fm.name);
        let mut vals = fm.values.clone();
        for p in inst {
            self.set_family_param(def, &mut vals, p, "parameter")?;
        }
        let mut nums = Vec::new();
        for (k, v) in vals.iter().enumerate() {
            match v {
                Some((x, _)) => nums.push(*x),
                None => {
                    return Err(Diagnostic::error(
                        codes::MISSING_PARAMETER,
                        format!(
                            "edge `{}`: model `{name}` ({}) needs parameter `{}`",
                            el.name.text, def.name, def.params[k].name
                        ),
                    )
                    .at(el.span)
                    .label(format!(
                        "`{}` is set neither here nor on `.model {name}`",
                        def.params[k].name
                    ))
                    .note(format!("`{}`: {}", def.params[k].name, def.params[k].doc))
                    .help(format!(
                        "set it on the .model card or the edge: {}={}",
                        def.params[k].name, "value"
                    )))
                }
            }
        }
        // The multiplier m scales the current (m edges in parallel):
        // every parameter the current is proportional to.
        let m = mult * fm.mult.unwrap_or(1.0);
        if m != 1.0 {
            for &g in def.gains {
                nums[g] *= m;
            }
        }
        (def.build)(&nums).map_err(|msg| {
            // The message names the offending parameter ("alpha must be
            // positive"): point at where that value was written.
            let k = msg
                .split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .find_map(|w| def.params.iter().position(|p| p.name == w));
            let span = k.and_then(|k| vals[k].map(|(_, s)| s)).unwrap_or(el.span);
            Diagnostic::error(
                codes::OUT_OF_RANGE,
                format!("edge `{}` ({}): {msg}", el.name.text, def.name),
            )
            .at(span)
            .label("out of range")
            .help(format!("{}: {}", def.name, def.doc))
        })
    }
}

/// An edge of a pwl model: the table, its currents scaled by `mult`.
fn pwl_edge(t: &Arc<Pwl>, inst: &[&Param], mult: f64, el: &Element) -> Result<EdgeFn, Diagnostic> {
    if let Some(p) = inst.first() {
        return Err(unknown_param(&p.name, "pwl edge", M_ONLY, false));
    }
    if mult == 1.0 {
        Ok(t.clone())
    } else {
        let pts = t.points.iter().map(|(x, y)| (*x, y * mult)).collect();
        Ok(Arc::new(Pwl::new(pts).map_err(|m| {
            Diagnostic::error(codes::OUT_OF_RANGE, m).at(el.span)
        })?))
    }
}
