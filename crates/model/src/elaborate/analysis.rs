//! Initial conditions, analyses, outputs and options (`.ic`, `.dc`,
//! `.tran`, `.save`, `.meas`, `.options`), and the checks of the whole
//! circuit once every card is read.

use super::{codes, Elab};
use crate::circuit::*;
use crate::expr::follow_on;
use sncircuit_netlist::ast::*;
use sncircuit_netlist::{suggest, Diagnostic};

impl Elab<'_> {
    pub(super) fn ic(&mut self, ic: &IcDef) -> Result<(), Diagnostic> {
        let v = self.constant(&ic.value, "the initial condition")?;
        match self.circuit.node(&ic.node.text) {
            Some(i) => {
                self.circuit.nodes[i].ic = Some(v);
                Ok(())
            }
            None if self.failed_nodes.contains(&ic.node.text) => Err(follow_on(ic.node.span)),
            None => {
                let names: Vec<&str> = self.circuit.node_index.keys().map(String::as_str).collect();
                let d = if ic.node.text == "0" || ic.node.text == "gnd" {
                    return Err(Diagnostic::error(
                        codes::IC_NODE,
                        "ground has no initial condition",
                    )
                    .at(ic.node.span)
                    .help("ground is always at 0 V; remove this entry"));
                } else {
                    Diagnostic::error(
                        codes::IC_NODE,
                        format!("`.ic` names unknown node `{}`", ic.node.text),
                    )
                    .at(ic.node.span)
                    .label("no element connects to this node")
                };
                Err(match suggest(&ic.node.text, &names) {
                    Some(s) => d.help(format!("did you mean `{s}`?")),
                    None => d,
                })
            }
        }
    }

    pub(super) fn dc(&mut self, dc: &DcDef) -> Result<(), Diagnostic> {
        let start = self.constant(&dc.start, "the sweep start")?;
        let stop = self.constant(&dc.stop, "the sweep stop")?;
        let step = self.constant(&dc.step, "the sweep step")?;
        let name = &dc.source.text;
        let (kind, index) = if let Some(i) =
            self.circuit.vsources.iter().position(|s| &s.name == name)
        {
            (SourceKind::Voltage, i)
        } else if let Some(i) = self.circuit.isources.iter().position(|s| &s.name == name) {
            (SourceKind::Current, i)
        } else if self.failed.contains(name) {
            return Err(follow_on(dc.source.span));
        } else {
            let names: Vec<&str> = self
                .circuit
                .vsources
                .iter()
                .chain(&self.circuit.isources)
                .map(|s| s.name.as_str())
                .collect();
            let d = Diagnostic::error(
                codes::DC_SOURCE,
                format!("`.dc` sweeps `{name}`, which is not a V or I source"),
            )
            .at(dc.source.span)
            .label("unknown source");
            return Err(match suggest(name, &names) {
                Some(s) => d.help(format!("did you mean `{s}`?")),
                None => d.help("name an independent source; to sweep between two nodes use `sncircuit dc sweep P Q START STOP`"),
            });
        };
        if step == 0.0 || (stop - start) * step < 0.0 {
            return Err(Diagnostic::error(
                codes::DC_SOURCE,
                "the `.dc` step must be non-zero and point from start to stop",
            )
            .at(dc.step.span)
            .label(format!("step {step} from {start} to {stop}"))
            .help("write .dc V1 0 5 0.1"));
        }
        if ((stop - start) / step).abs() > 1e7 {
            return Err(Diagnostic::error(
                codes::DC_SOURCE,
                "the `.dc` sweep has more than 10 million points",
            )
            .at(dc.step.span)
            .help("use a larger step"));
        }
        self.circuit.analyses.push(Analysis::Dc {
            source: name.clone(),
            kind,
            index,
            start,
            stop,
            step,
        });
        Ok(())
    }

    /// `.save`/`.print` node voltages and source currents: the default
    /// output columns (ground is left out, repeats are dropped).
    pub(super) fn save(
        &mut self,
        names: &[sncircuit_netlist::ast::Probe],
    ) -> Result<(), Diagnostic> {
        use crate::measure::Probe;
        names.iter().try_for_each(|n| {
            let p = if n.current {
                Some(Probe::source_current(self.meas_source(&n.pos)?))
            } else {
                self.meas_node(&n.pos)?.map(Probe::node)
            };
            if let Some(p) = p {
                if !self.circuit.saves.contains(&p) {
                    self.circuit.saves.push(p);
                }
            }
            Ok(())
        })
    }

    /// The voltage source of an `i(vname)` output (index in
    /// `Circuit::vsources`).
    fn meas_source(&self, n: &Name) -> Result<usize, Diagnostic> {
        if let Some(k) = self
            .circuit
            .vsources
            .iter()
            .position(|s| s.name.eq_ignore_ascii_case(&n.text))
        {
            return Ok(k);
        }
        if self.failed.contains(&n.text) {
            return Err(follow_on(n.span));
        }
        let names: Vec<&str> = self
            .circuit
            .vsources
            .iter()
            .map(|s| s.name.as_str())
            .collect();
        let d = Diagnostic::error(
            codes::MEAS,
            format!("i({}): no voltage source named `{}`", n.text, n.text),
        )
        .at(n.span)
        .label("not a voltage source of the circuit");
        if self.circuit.edge(&n.text).is_some()
            || self
                .circuit
                .isources
                .iter()
                .any(|s| s.name.eq_ignore_ascii_case(&n.text))
        {
            return Err(d.help(format!(
                "`{}` is not a voltage source: i(…) reads voltage-source currents; put a 0 V source in series with it to read its current",
                n.text
            )));
        }
        Err(match suggest(&n.text, &names) {
            Some(s) => d.help(format!("did you mean `{s}`?")),
            None => d.help(
                "i(…) reads the current through a voltage source; to read a resistor's current put a 0 V source in series with it",
            ),
        })
    }

    /// A node of `.save`/`.meas` (None: ground).
    fn meas_node(&self, n: &Name) -> Result<Option<usize>, Diagnostic> {
        if n.text == "0" || n.text == "gnd" {
            return Ok(None);
        }
        if let Some(k) = self.circuit.node(&n.text) {
            return Ok(Some(k));
        }
        if self.failed_nodes.contains(&n.text) {
            return Err(follow_on(n.span));
        }
        let names: Vec<&str> = self.circuit.node_index.keys().map(String::as_str).collect();
        let d = Diagnostic::error(codes::MEAS, format!("no node named `{}`", n.text))
            .at(n.span)
            .label("not a node of the circuit");
        Err(match suggest(&n.text, &names) {
            Some(s) => d.help(format!("did you mean `{s}`?")),
            None => d.help("name a node that an element connects to"),
        })
    }

    pub(super) fn meas(&mut self, m: &MeasDef) -> Result<(), Diagnostic> {
        use crate::measure::{Cond, Kind, Measure, Probe};
        let probe = |e: &Self, p: &sncircuit_netlist::ast::Probe| -> Result<Probe, Diagnostic> {
            if p.current {
                return Ok(Probe::source_current(e.meas_source(&p.pos)?));
            }
            Ok(Probe {
                pos: e.meas_node(&p.pos)?,
                neg: match &p.neg {
                    Some(n) => e.meas_node(n)?,
                    None => None,
                },
                current: None,
            })
        };
        let cond = |e: &Self, c: &MeasCond| -> Result<Cond, Diagnostic> {
            Ok(Cond {
                probe: probe(e, &c.probe)?,
                val: e.constant(&c.val, "a .meas value")?,
                crossing: c.crossing,
                td: match &c.td {
                    Some(t) => e.constant(t, "td")?,
                    None => 0.0,
                },
            })
        };
        let opt = |e: &Self, x: &Option<SExpr>, what: &str| -> Result<Option<f64>, Diagnostic> {
            x.as_ref().map(|x| e.constant(x, what)).transpose()
        };
        let kind = match &m.kind {
            MeasKind::FindAt { probe: p, at } => Kind::FindAt {
                probe: probe(self, p)?,
                at: self.constant(at, "at")?,
            },
            MeasKind::When(c) => Kind::When(cond(self, c)?),
            MeasKind::Stat {
                stat,
                probe: p,
                from,
                to,
            } => Kind::Stat {
                stat: *stat,
                probe: probe(self, p)?,
                from: opt(self, from, "from")?,
                to: opt(self, to, "to")?,
            },
            MeasKind::TrigTarg { trig, targ } => Kind::TrigTarg {
                trig: cond(self, trig)?,
                targ: cond(self, targ)?,
            },
        };
        if self.circuit.measures.iter().any(|x| x.name == m.name.text) {
            return Err(Diagnostic::error(
                codes::DUPLICATE,
                format!("measurement `{}` is defined twice", m.name.text),
            )
            .at(m.name.span)
            .help("rename one of them"));
        }
        self.circuit.measures.push(Measure {
            name: m.name.text.clone(),
            kind,
        });
        Ok(())
    }

    pub(super) fn tran(&mut self, t: &TranDef) -> Result<(), Diagnostic> {
        let tstep = self.constant(&t.tstep, "tstep")?;
        let tstop = self.constant(&t.tstop, "tstop")?;
        let tstart = match &t.tstart {
            Some(e) => self.constant(e, "tstart")?,
            None => 0.0,
        };
        let tmax = match &t.tmax {
            Some(e) => Some(self.constant(e, "tmax")?),
            None => None,
        };
        if !(tstep > 0.0) {
            return Err(
                Diagnostic::error(codes::BAD_TRAN, "`.tran` tstep must be positive")
                    .at(t.tstep.span)
                    .label(format!("tstep = {}", crate::family::num(tstep)))
                    .help("write .tran 0.01 10"),
            );
        }
        if !(tstop > 0.0) || tstart >= tstop || tstart < 0.0 {
            // Point at tstart when it is the value out of place.
            let (span, label) = match &t.tstart {
                Some(e) if tstop > 0.0 => (
                    e.span,
                    format!(
                        "tstart = {}, tstop = {}",
                        crate::family::num(tstart),
                        crate::family::num(tstop)
                    ),
                ),
                _ => (
                    t.tstop.span,
                    format!("tstop = {}", crate::family::num(tstop)),
                ),
            };
            return Err(
                Diagnostic::error(codes::BAD_TRAN, "`.tran` needs 0 ≤ tstart < tstop")
                    .at(span)
                    .label(label)
                    .help("write .tran tstep tstop [tstart [tmax]]"),
            );
        }
        if tstop / tstep > 1e8 {
            return Err(Diagnostic::error(
                codes::BAD_TRAN,
                "`.tran` asks for more than 10⁸ output points",
            )
            .at(t.tstep.span)
            .help("use a larger tstep"));
        }
        if let Some(m) = tmax {
            if !(m > 0.0) {
                return Err(
                    Diagnostic::error(codes::BAD_TRAN, "`.tran` tmax must be positive").at(t
                        .tmax
                        .as_ref()
                        .unwrap()
                        .span),
                );
            }
        }
        self.circuit.analyses.push(Analysis::Tran {
            tstep,
            tstop,
            tstart,
            tmax,
            uic: t.uic,
        });
        Ok(())
    }

    /// An `.options` entry: a known option with its value checked, or a
    /// warning for one sncircuit does not use.
    pub(super) fn option(&mut self, o: &OptionDef) -> Result<(), Diagnostic> {
        let name = o.name.text.as_str();
        if name == "method" {
            return self.method_option(o);
        }
        let Some(vexpr) = &o.value else {
            if OPTIONS.contains(&name) {
                return Err(Diagnostic::error(
                    codes::BAD_OPTION,
                    format!("option `{name}` needs a numeric value"),
                )
                .at(o.name.span)
                .help(format!("write .options {name}=number")));
            }
            self.push(
                Diagnostic::warning(
                    codes::UNKNOWN_OPTION,
                    format!("option `{name}` is not used by sncircuit"),
                )
                .at(o.name.span),
            );
            return Ok(());
        };
        let v = self.constant(vexpr, &format!("option `{name}`"))?;
        match set_option(&mut self.circuit.options, name, v) {
            Ok(true) => {}
            Ok(false) => {
                let d = Diagnostic::warning(
                    codes::UNKNOWN_OPTION,
                    format!("option `{name}` is not used by sncircuit"),
                )
                .at(o.name.span)
                .label("unknown option");
                let d = match suggest(name, &OPTIONS) {
                    Some(s) => d.help(format!("did you mean `{s}`?")),
                    None => d.note(format!("sncircuit options: {}", OPTIONS.join(" "))),
                };
                self.push(d);
            }
            Err(what) => {
                return Err(Diagnostic::error(
                    codes::BAD_OPTION,
                    format!(
                        "option `{name}` must be {what} (got {})",
                        crate::family::num(v)
                    ),
                )
                .at(vexpr.span)
                .label("out of range")
                .help(format!(
                    "the value must be {what}; leave the option out for the default {}",
                    option_default(name)
                )))
            }
        }
        Ok(())
    }

    /// `.options method=trbdf2|gear` (ngspice's `trap` is not implemented:
    /// warned about, TR-BDF2 is used).
    fn method_option(&mut self, o: &OptionDef) -> Result<(), Diagnostic> {
        let help = "write .options method=trbdf2 (the default) or method=gear";
        let Some(w) = &o.word else {
            return Err(Diagnostic::error(
                codes::BAD_OPTION,
                "option `method` needs a word value: trbdf2 or gear",
            )
            .at(o.name.span)
            .help(help));
        };
        match w.text.as_str() {
            "trbdf2" | "tr-bdf2" => self.circuit.options.method = Method::TrBdf2,
            "gear" => self.circuit.options.method = Method::Gear,
            "trap" | "trapezoidal" => self.push(
                Diagnostic::warning(
                    codes::UNKNOWN_OPTION,
                    "method=trap is not implemented: sncircuit integrates with TR-BDF2",
                )
                .at(w.span)
                .label("not implemented")
                .note(
                    "TR-BDF2 starts every step with a trapezoidal stage and is L-stable \
                     (the trapezoidal rule alone rings on stiff networks); its error \
                     constant is 0.040, half the trapezoidal rule's 1/12",
                )
                .help(help),
            ),
            other => {
                return Err(Diagnostic::error(
                    codes::BAD_OPTION,
                    format!("unknown integration method `{other}`"),
                )
                .at(w.span)
                .label("not a method")
                .help(help))
            }
        }
        Ok(())
    }

    pub(super) fn structural_checks(&mut self) {
        let c = &self.circuit;
        let mut has_edge = vec![false; c.nodes.len()];
        for e in &c.edges {
            for t in [e.a, e.b] {
                if let Term::Node(i) = t {
                    has_edge[i] = true;
                }
            }
        }
        let mut warns = Vec::new();
        // After an error, elements are missing and these warnings would only mislead.
        let errors = self.diags.iter().any(|d| d.is_error());
        for (i, n) in c.nodes.iter().enumerate() {
            if !has_edge[i] && !errors {
                let mut d =
                    Diagnostic::warning(codes::NO_EDGE, format!("node `{}` has no edge", n.name))
                        .note("it is connected only to sources or its capacitor; no current flows through edges there");
                if let Some(s) = self.node_spans.get(i) {
                    d = d.at(*s).label("first mentioned here");
                }
                warns.push(d);
            }
        }
        if c.nodes.is_empty() && !self.diags.iter().any(|d| d.is_error()) {
            warns.push(
                Diagnostic::error(codes::NO_NODES, "the netlist has no nodes")
                    .help("add edges, e.g. R1 a b 1k, after the title line"),
            );
        }
        // A large deck repeats a warning at hundreds of nodes: show the
        // first few of each kind, then one summary.
        const SHOW: usize = 10;
        let total = warns.iter().filter(|d| d.code == codes::NO_EDGE).count();
        if total > SHOW {
            let mut seen = 0;
            warns.retain(|d| {
                if d.code != codes::NO_EDGE {
                    return true;
                }
                seen += 1;
                seen <= SHOW
            });
            warns.push(Diagnostic::warning(
                codes::NO_EDGE,
                format!("… and {} more nodes have no edge", total - SHOW),
            ));
        }
        self.diags.extend(warns);
    }
}

/// The `.options` sncircuit reads.
const OPTIONS: [&str; 12] = [
    "reltol",
    "abstol",
    "vntol",
    "gmin",
    "itl1",
    "itl4",
    "trtol",
    "chgtol",
    "divergence",
    "cluster_tol",
    "delmin",
    "maxsteps",
];

/// Sets the known option `name` to `v`: `Ok(false)` for an unknown name,
/// `Err` with the range the value must be in.
fn set_option(opts: &mut Options, name: &str, v: f64) -> Result<bool, &'static str> {
    let check = |ok: bool, what: &'static str| if ok { Ok(()) } else { Err(what) };
    match name {
        "reltol" => {
            check(v > 0.0 && v < 1.0, "in (0, 1)")?;
            opts.reltol = v
        }
        "abstol" | "vntol" | "chgtol" | "cluster_tol" => {
            check(v > 0.0, "positive")?;
            match name {
                "abstol" => opts.abstol = v,
                "vntol" => opts.vntol = v,
                "chgtol" => opts.chgtol = v,
                _ => opts.cluster_tol = v,
            }
        }
        "gmin" => {
            check(v >= 0.0, "≥ 0")?;
            opts.gmin = v
        }
        "itl1" | "itl4" => {
            check(
                (1.0..=1e6).contains(&v),
                "an iteration count between 1 and 10⁶",
            )?;
            if name == "itl1" {
                opts.itl1 = v as usize
            } else {
                opts.itl4 = v as usize
            }
        }
        "trtol" => {
            check(v >= 1.0, "≥ 1")?;
            opts.trtol = v
        }
        "divergence" => {
            check(v > 0.0, "positive")?;
            opts.divergence = v
        }
        "delmin" => {
            check(v > 0.0 && v.is_finite(), "a positive time in seconds")?;
            opts.delmin = v
        }
        "maxsteps" => {
            check((1.0..=1e15).contains(&v), "a step count between 1 and 10¹⁵")?;
            opts.maxsteps = v as u64
        }
        _ => return Ok(false),
    }
    Ok(true)
}

/// The default of option `name`, as the out-of-range help writes it.
fn option_default(name: &str) -> String {
    let d = Options::default();
    match name {
        "reltol" => crate::family::num(d.reltol),
        "abstol" => crate::family::num(d.abstol),
        "vntol" => crate::family::num(d.vntol),
        "chgtol" => crate::family::num(d.chgtol),
        "cluster_tol" => crate::family::num(d.cluster_tol),
        "gmin" => crate::family::num(d.gmin),
        "itl1" => d.itl1.to_string(),
        "itl4" => d.itl4.to_string(),
        "trtol" => crate::family::num(d.trtol),
        "delmin" => "1e-11·tmax".into(),
        "maxsteps" => "max(10⁶, 10·tstop/tmax)".into(),
        _ => crate::family::num(d.divergence),
    }
}
