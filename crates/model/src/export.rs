//! Writes a [`Circuit`] as an ngspice deck that means the same circuit:
//! explicit grounded capacitors for every node, linear edges as resistors,
//! every other edge as a B-source `I=ψ(V(a,b))` built from the family's
//! closed form (`pwr`, `pwl`, `tanh`, …), DC sources, `.ic`, `.options` and
//! the analyses.

use crate::circuit::*;
use crate::family::{num, Family};
use std::collections::HashSet;
use std::fmt::Write;

/// Export settings.
#[derive(Debug, Clone, Default)]
pub struct ExportOptions {
    /// Replace `w·pwr(v, α)` (α < 1) by its linearisation for |v| < ε — the
    /// hand surgery ngspice needs to evaluate these edges at zero tension.
    /// This changes the circuit inside |v| < ε and is off by default.
    pub linearize: Option<f64>,
    /// Extra comment lines for the header.
    pub note: Option<String>,
}

fn spice_name(prefix: char, name: &str, used: &mut HashSet<String>) -> String {
    let mut base = if name.starts_with(prefix) {
        name.to_string()
    } else {
        format!("{prefix}_{name}")
    };
    if used.contains(&base) {
        let mut k = 2;
        while used.contains(&format!("{base}_{k}")) {
            k += 1;
        }
        base = format!("{base}_{k}");
    }
    used.insert(base.clone());
    base
}

/// The ngspice deck text.
pub fn to_ngspice(c: &Circuit, opts: &ExportOptions) -> String {
    let mut out = String::with_capacity(64 * (c.edges.len() + c.nodes.len()) + 256);
    let title = if c.title.is_empty() {
        "sncircuit export"
    } else {
        c.title.as_str()
    };
    let _ = writeln!(out, "{title}");
    let _ = writeln!(
        out,
        "* exported by sncircuit {}: same circuit, ngspice syntax",
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(
        out,
        "* every node gets its grounded capacitor; edges are R or B elements"
    );
    let _ = writeln!(
        out,
        "* added for ngspice -b: .print cards for the analyses (ngspice prints nothing without them)"
    );
    if let Some(n) = &opts.note {
        for l in n.lines() {
            let _ = writeln!(out, "* {l}");
        }
    }
    if let Some(eps) = opts.linearize {
        let _ = writeln!(
            out,
            "* power-law edges with alpha < 1 are linearised for |v| < {}",
            num(eps)
        );
    }
    let mut used: HashSet<String> = HashSet::new();
    for n in &c.nodes {
        let name = spice_name('c', &format!("c_{}", n.name), &mut used);
        let _ = writeln!(out, "{name} {} 0 {}", n.name, num(n.capacitance));
    }
    for k in &c.floating_caps {
        let name = spice_name('c', &k.name, &mut used);
        let (a, b) = (&c.nodes[k.a].name, &c.nodes[k.b].name);
        let _ = writeln!(out, "{name} {a} {b} {}", num(k.capacitance));
    }
    for e in &c.edges {
        let (a, b) = (c.term_name(e.a), c.term_name(e.b));
        let f = &e.func;
        let params = f.params();
        if f.family() == Family::Linear && params[0].1 != 0.0 {
            let name = spice_name('r', &e.name, &mut used);
            let _ = writeln!(out, "{name} {a} {b} {}", num(1.0 / params[0].1));
            continue;
        }
        let v = format!("V({a},{b})");
        let expr = match (f.family(), opts.linearize) {
            (Family::Power, Some(eps)) if params[1].1 < 1.0 => {
                let (w, al) = (params[0].1, params[1].1);
                let g = w * eps.powf(al - 1.0);
                format!(
                    "(abs({v})<{} ? {}*{v} : {})",
                    num(eps),
                    crate::family::pnum(g),
                    f.ngspice(&v)
                )
            }
            _ => f.ngspice(&v),
        };
        let name = spice_name('b', &e.name, &mut used);
        let _ = writeln!(out, "{name} {a} {b} I={{{expr}}}");
    }
    // A time-dependent source keeps its waveform after the DC value.
    let wave = |kind: crate::SourceKind, k: usize| {
        c.waves
            .iter()
            .find(|w| w.kind == kind && w.index == k)
            .map_or(String::new(), |w| format!(" {}", w.wave.spice()))
    };
    for (k, s) in c.vsources.iter().enumerate() {
        let name = spice_name('v', &s.name, &mut used);
        let _ = writeln!(
            out,
            "{name} {} {} DC {}{}",
            c.term_name(s.pos),
            c.term_name(s.neg),
            num(s.value),
            wave(crate::SourceKind::Voltage, k)
        );
    }
    for (k, s) in c.isources.iter().enumerate() {
        let name = spice_name('i', &s.name, &mut used);
        let _ = writeln!(
            out,
            "{name} {} {} DC {}{}",
            c.term_name(s.pos),
            c.term_name(s.neg),
            num(s.value),
            wave(crate::SourceKind::Current, k)
        );
    }
    let ics: Vec<String> = c
        .nodes
        .iter()
        .filter_map(|n| n.ic.map(|v| format!("V({})={}", n.name, num(v))))
        .collect();
    for chunk in ics.chunks(8) {
        let _ = writeln!(out, ".ic {}", chunk.join(" "));
    }
    let o = &c.options;
    if c.components().iter().any(|k| !k.grounded) {
        // ngspice's DC matrix is singular without a path to ground; a 1e12 Ω
        // shunt per node pins the floating potentials and changes the rest
        // negligibly (with 1 F nodes its time constant is 1e12 s).
        let _ = writeln!(
            out,
            "* some nodes have no DC path to ground: ngspice needs rshunt to solve them at DC"
        );
        let _ = writeln!(out, ".options rshunt=1e12");
    }
    let _ = writeln!(
        out,
        ".options reltol={} abstol={} vntol={} gmin={} itl1={} itl4={} trtol={} chgtol={}",
        num(o.reltol),
        num(o.abstol),
        num(o.vntol),
        num(o.gmin),
        o.itl1,
        o.itl4,
        num(o.trtol),
        num(o.chgtol)
    );
    for a in &c.analyses {
        match a {
            Analysis::Op => {
                let _ = writeln!(out, ".op");
            }
            Analysis::Dc {
                source,
                kind,
                start,
                stop,
                step,
                ..
            } => {
                let prefix = if *kind == SourceKind::Voltage {
                    'v'
                } else {
                    'i'
                };
                let mut tmp = HashSet::new();
                let _ = writeln!(
                    out,
                    ".dc {} {} {} {}",
                    spice_name(prefix, source, &mut tmp),
                    num(*start),
                    num(*stop),
                    num(*step)
                );
            }
            Analysis::Tran {
                tstep,
                tstop,
                tstart,
                tmax,
                uic,
            } => {
                let _ = write!(out, ".tran {} {}", num(*tstep), num(*tstop));
                if *tstart != 0.0 || tmax.is_some() {
                    let _ = write!(out, " {}", num(*tstart));
                }
                if let Some(m) = tmax {
                    let _ = write!(out, " {}", num(*m));
                }
                if *uic || !ics.is_empty() {
                    out.push_str(" uic");
                }
                out.push('\n');
            }
        }
    }
    if c.analyses.is_empty() {
        let _ = writeln!(
            out,
            "* the source deck has no analysis card: .op added so that ngspice -b prints a result"
        );
        let _ = writeln!(out, ".op");
    }
    // `ngspice -b` prints only what `.print` asks for (`.op` prints itself).
    let shown: Vec<String> = c
        .nodes
        .iter()
        .take(PRINT_NODES)
        .map(|n| format!("v({})", n.name))
        .collect();
    let mut printed = HashSet::new();
    for a in &c.analyses {
        let kind = match a {
            Analysis::Op => continue,
            Analysis::Dc { .. } => "dc",
            Analysis::Tran { .. } => "tran",
        };
        if !printed.insert(kind) || shown.is_empty() {
            continue;
        }
        if c.nodes.len() > PRINT_NODES {
            let _ = writeln!(
                out,
                "* .print lists the first {PRINT_NODES} of {} nodes",
                c.nodes.len()
            );
        }
        for chunk in shown.chunks(8) {
            let _ = writeln!(out, ".print {kind} {}", chunk.join(" "));
        }
    }
    out.push_str(".end\n");
    out
}

/// Nodes listed on `.print` cards at most (ngspice prints one table column
/// per vector; thousands would make the batch output unreadable).
pub const PRINT_NODES: usize = 64;
