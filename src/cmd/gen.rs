//! `sncircuit gen`.

use crate::cli::{GenCommon, GenWhat};
use crate::out::{CmdResult, Failure};
use sncircuit_model::gen::{self, GenFamily, GenSpec};
use std::io::Write;
use std::path::Path;

fn spec(c: &GenCommon) -> Result<GenSpec, Failure> {
    let mut families = Vec::new();
    for f in &c.families {
        match GenFamily::parse(f) {
            Some(g) => families.push(g),
            None => {
                return Err(Failure::Usage(format!(
                    "error: unknown edge family `{f}` for --families\n  = help: choose from {}",
                    GenFamily::ALL
                )))
            }
        }
    }
    if families.is_empty() {
        return Err(Failure::Usage(
            "error: --families needs at least one family".into(),
        ));
    }
    if !(0.0..=1.0).contains(&c.negative_fraction) {
        return Err(Failure::Usage(format!(
            "error: --negative-fraction {} is not in [0, 1]",
            sncircuit_model::family::num(c.negative_fraction)
        )));
    }
    Ok(GenSpec {
        seed: c.seed,
        families,
        negative_fraction: c.negative_fraction,
        sources: c.sources,
        ic: !c.no_ic,
    })
}

pub fn run(what: GenWhat, output: Option<&Path>) -> CmdResult {
    let text: Vec<u8> = match what {
        GenWhat::PaperExample1 { e1_deadzone } => gen::paper_example1(e1_deadzone).into_bytes(),
        GenWhat::PaperCocontent => gen::paper_cocontent().into_bytes(),
        GenWhat::PaperSec5 => gen::paper_sec5().into_bytes(),
        GenWhat::Random {
            nodes,
            avg_degree,
            common,
        } => {
            if nodes < 2 {
                return Err(Failure::Usage(
                    "error: --nodes must be at least 2 (a network needs an edge)\n".into(),
                ));
            }
            if nodes > 100_000_000 {
                return Err(Failure::Usage("error: --nodes is limited to 10^8".into()));
            }
            if !(0.0..=1000.0).contains(&avg_degree) {
                return Err(Failure::Usage(format!(
                    "error: --avg-degree {} must be in [0, 1000]",
                    sncircuit_model::family::num(avg_degree)
                )));
            }
            let s = spec(&common)?;
            let mem = gen::random_memory(nodes, avg_degree);
            if mem > gen::RANDOM_MEMORY_LIMIT {
                return Err(Failure::Usage(format!(
                    "error: --nodes {nodes} --avg-degree {avg_degree} asks for {} edges, which need about {:.1} GiB of memory to draw (limit {} GiB)\n  = help: lower --avg-degree or --nodes\n",
                    gen::random_edge_count(nodes, avg_degree),
                    mem as f64 / (1u64 << 30) as f64,
                    gen::RANDOM_MEMORY_LIMIT >> 30
                )));
            }
            return write_streamed(output, |w| gen::random(nodes, avg_degree, &s, w));
        }
        GenWhat::Grid { rows, cols, common } => {
            if rows == 0
                || cols == 0
                || rows.saturating_mul(cols) < 2
                || rows.saturating_mul(cols) > 100_000_000
            {
                return Err(Failure::Usage(
                    "error: --rows and --cols must be ≥ 1 with 2 ≤ rows·cols ≤ 10^8\n".into(),
                ));
            }
            let s = spec(&common)?;
            return write_streamed(output, |w| gen::grid(rows, cols, &s, w));
        }
    };
    crate::out::emit(output, &text)
}

/// Streams a large netlist to a file (see [`crate::out::write_with`]) or stdout.
fn write_streamed(
    output: Option<&Path>,
    f: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> CmdResult {
    match output {
        Some(p) if p.as_os_str() != "-" => crate::out::write_with(p, f),
        _ => {
            let so = std::io::stdout();
            let mut w = std::io::BufWriter::with_capacity(1 << 20, so.lock());
            match f(&mut w).and_then(|_| w.flush()) {
                Ok(()) => Ok(()),
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
                Err(e) => Err(Failure::Input(format!(
                    "error: cannot write to standard output: {e}"
                ))),
            }
        }
    }
}
