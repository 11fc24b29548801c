//! `sncircuit check`: parse, elaborate, summarise.

use crate::load::load;
use crate::out::CmdResult;
use serde::Serialize;
use sncircuit_model::{Analysis, Circuit, Options};
use std::collections::BTreeMap;
use std::path::Path;

#[derive(Serialize)]
struct EdgeInfo {
    name: String,
    a: String,
    b: String,
    family: &'static str,
    function: String,
    sign: &'static str,
    monotone: bool,
    odd: bool,
    origin: String,
}

#[derive(Serialize)]
struct SourceInfo {
    name: String,
    pos: String,
    neg: String,
    value: f64,
}

#[derive(Serialize)]
struct ComponentInfo {
    nodes: Vec<String>,
    grounded: bool,
}

#[derive(Serialize)]
struct Summary<'a> {
    /// docs/output.md
    schema_version: u32,
    command: &'static str,
    file: String,
    title: &'a str,
    nodes: usize,
    node_names: Vec<&'a str>,
    capacitance_default_nodes: usize,
    capacitance_total: f64,
    edges: usize,
    families: BTreeMap<&'static str, usize>,
    signs: BTreeMap<&'static str, usize>,
    edge_list: Vec<EdgeInfo>,
    voltage_sources: Vec<SourceInfo>,
    current_sources: Vec<SourceInfo>,
    components: Vec<ComponentInfo>,
    analyses: Vec<String>,
    initial_conditions: usize,
    options: &'a Options,
    warnings: Vec<sncircuit_netlist::Diagnostic>,
}

pub fn describe_analysis(a: &Analysis) -> String {
    match a {
        Analysis::Op => ".op".into(),
        Analysis::Dc {
            source,
            start,
            stop,
            step,
            ..
        } => format!(".dc {source} {start} {stop} {step}"),
        Analysis::Tran {
            tstep,
            tstop,
            tstart,
            tmax,
            uic,
        } => {
            let mut s = format!(".tran tstep={tstep} tstop={tstop}");
            if *tstart != 0.0 {
                s.push_str(&format!(" tstart={tstart}"));
            }
            if let Some(m) = tmax {
                s.push_str(&format!(" tmax={m}"));
            }
            if *uic {
                s.push_str(" uic");
            }
            s
        }
    }
}

fn origin(c: &Circuit, k: usize) -> String {
    match &c.edges[k].origin {
        sncircuit_model::EdgeOrigin::Resistor => "resistor".into(),
        sncircuit_model::EdgeOrigin::Model(m) => format!("model {m}"),
        sncircuit_model::EdgeOrigin::Behavioural { recognised: true } => {
            "B-source (recognised closed form)".into()
        }
        sncircuit_model::EdgeOrigin::Behavioural { recognised: false } => {
            "B-source expression".into()
        }
    }
}

fn name_list(c: &Circuit, nodes: &[usize]) -> String {
    const MAX: usize = 12;
    let mut s: Vec<&str> = nodes
        .iter()
        .take(MAX)
        .map(|&i| c.nodes[i].name.as_str())
        .collect();
    if nodes.len() > MAX {
        s.push("…");
    }
    format!("{{{}}}", s.join(", "))
}

pub fn run(path: &Path, json: bool, quiet: bool) -> CmdResult {
    let l = load(path, quiet || json)?;
    let c = &l.circuit;
    let mut families: BTreeMap<&'static str, usize> = BTreeMap::new();
    let mut signs: BTreeMap<&'static str, usize> = BTreeMap::new();
    for e in &c.edges {
        *families.entry(e.func.family().name()).or_default() += 1;
        *signs.entry(e.func.traits().sign.name()).or_default() += 1;
    }
    let comps = c.components();
    let src = |s: &sncircuit_model::Source| SourceInfo {
        name: s.name.clone(),
        pos: c.term_name(s.pos).to_string(),
        neg: c.term_name(s.neg).to_string(),
        value: s.value,
    };
    let ics = c.nodes.iter().filter(|n| n.ic.is_some()).count();
    if json {
        let mut warnings = l.warnings.clone();
        for w in &mut warnings {
            w.locate(&l.parsed.sources);
        }
        let s = Summary {
            schema_version: crate::out::SCHEMA_VERSION,
            command: "check",
            file: path.display().to_string(),
            title: &c.title,
            nodes: c.nodes.len(),
            node_names: c.nodes.iter().map(|n| n.name.as_str()).collect(),
            capacitance_default_nodes: c.nodes.iter().filter(|n| !n.cap_explicit).count(),
            capacitance_total: c.nodes.iter().map(|n| n.capacitance).sum(),
            edges: c.edges.len(),
            families,
            signs,
            edge_list: c
                .edges
                .iter()
                .enumerate()
                .map(|(k, e)| EdgeInfo {
                    name: e.name.clone(),
                    a: c.term_name(e.a).into(),
                    b: c.term_name(e.b).into(),
                    family: e.func.family().name(),
                    function: e.func.describe(),
                    sign: e.func.traits().sign.name(),
                    monotone: e.func.traits().monotone,
                    odd: e.func.traits().odd,
                    origin: origin(c, k),
                })
                .collect(),
            voltage_sources: c.vsources.iter().map(src).collect(),
            current_sources: c.isources.iter().map(src).collect(),
            components: comps
                .iter()
                .map(|k| ComponentInfo {
                    nodes: k.nodes.iter().map(|&i| c.nodes[i].name.clone()).collect(),
                    grounded: k.grounded,
                })
                .collect(),
            analyses: c.analyses.iter().map(describe_analysis).collect(),
            initial_conditions: ics,
            options: &c.options,
            warnings,
        };
        let mut text = serde_json::to_string_pretty(&s).expect("serialisable");
        text.push('\n');
        return crate::out::emit(None, text.as_bytes());
    }
    let mut o = String::new();
    o.push_str(&format!(
        "{}: {}\n",
        path.display(),
        if c.title.is_empty() {
            "(no title)"
        } else {
            &c.title
        }
    ));
    let default_c = c.nodes.iter().filter(|n| !n.cap_explicit).count();
    o.push_str(&format!(
        "  nodes       {} ({} at the default 1 F, {} set by C cards; total {} F)\n",
        c.nodes.len(),
        default_c,
        c.nodes.len() - default_c,
        sncircuit_model::family::num(c.nodes.iter().map(|n| n.capacitance).sum())
    ));
    let fam: Vec<String> = families.iter().map(|(k, v)| format!("{k} {v}")).collect();
    o.push_str(&format!(
        "  edges       {}{}{}\n",
        c.edges.len(),
        if fam.is_empty() { "" } else { ": " },
        fam.join(", ")
    ));
    if !signs.is_empty() {
        let sg: Vec<String> = signs.iter().map(|(k, v)| format!("{v} {k}")).collect();
        o.push_str(&format!("  signs       {}\n", sg.join(", ")));
    }
    let recognised = c
        .edges
        .iter()
        .filter(|e| e.origin == sncircuit_model::EdgeOrigin::Behavioural { recognised: true })
        .count();
    if recognised > 0 {
        o.push_str(&format!("              ({recognised} B-source expression(s) recognised as closed-form families)\n"));
    }
    let srcs: Vec<String> = c
        .vsources
        .iter()
        .map(|s| {
            format!(
                "{} {}-{} {} V",
                s.name,
                c.term_name(s.pos),
                c.term_name(s.neg),
                s.value
            )
        })
        .chain(c.isources.iter().map(|s| {
            format!(
                "{} {}->{} {} A",
                s.name,
                c.term_name(s.pos),
                c.term_name(s.neg),
                s.value
            )
        }))
        .collect();
    // A power grid has thousands of sources: name the first few.
    const SHOW_SOURCES: usize = 8;
    let nsrc = srcs.len();
    let mut srcs = srcs;
    if nsrc > SHOW_SOURCES {
        srcs.truncate(SHOW_SOURCES);
        srcs.push(format!(
            "… and {} more ({} V, {} I in all)",
            nsrc - SHOW_SOURCES,
            c.vsources.len(),
            c.isources.len()
        ));
    }
    o.push_str(&format!(
        "  sources     {}\n",
        if srcs.is_empty() {
            "none".to_string()
        } else {
            srcs.join(", ")
        }
    ));
    if !c.waves.is_empty() {
        o.push_str(&format!(
            "              ({} time-dependent: PULSE/SIN/EXP/PWL; op uses their DC values)\n",
            c.waves.len()
        ));
    }
    o.push_str(&format!(
        "  paper model {}\n",
        match c.in_paper_model() {
            Ok(()) => "yes (grounded capacitors, ψ(0) = 0, constant sources)".to_string(),
            Err(why) => format!("no: {why}; the theory's verdicts do not apply"),
        }
    ));
    o.push_str(&format!("  components  {}\n", comps.len()));
    for k in comps.iter().take(20) {
        o.push_str(&format!(
            "    {} node{} {}{}\n",
            k.nodes.len(),
            if k.nodes.len() == 1 { "" } else { "s" },
            name_list(c, &k.nodes),
            if k.grounded {
                ""
            } else {
                " (no DC path to ground: floating at DC)"
            }
        ));
    }
    if comps.len() > 20 {
        o.push_str(&format!("    … and {} more\n", comps.len() - 20));
    }
    let an: Vec<String> = c.analyses.iter().map(describe_analysis).collect();
    o.push_str(&format!(
        "  analyses    {}\n",
        if an.is_empty() {
            "none requested".into()
        } else {
            an.join(", ")
        }
    ));
    o.push_str(&format!(
        "  initial     .ic on {ics} of {} nodes\n",
        c.nodes.len()
    ));
    o.push_str(&format!("  warnings    {}\n", l.warnings.len()));
    crate::out::emit(None, o.as_bytes())
}
