//! Helpers shared by the solver's integration tests.
#![allow(dead_code)]

pub mod oracle;

use sncircuit_model::Circuit;
use sncircuit_solve::sweep::{sweep, two_terminal, SweepSpec};
use sncircuit_solve::system::SweepParam;

/// Parses and elaborates a netlist, failing the test on any error.
pub fn circuit(text: &str) -> Circuit {
    let p = sncircuit_netlist::parse_str("test.cir", text, None);
    let e = sncircuit_model::elaborate(&p);
    let errs: Vec<String> = e
        .diagnostics
        .iter()
        .filter(|d| d.is_error())
        .map(|d| d.render(&p.sources, false))
        .collect();
    assert!(errs.is_empty(), "{}", errs.join("\n"));
    e.circuit.unwrap()
}

/// Algorithm 1 between `p` and `q` at `values`: (ζ, μ̄) pairs. Every point
/// must have passed the acceptance test, and the relation must not fold.
pub fn alg1(c: &Circuit, p: &str, q: &str, values: Vec<f64>) -> Vec<(f64, f64)> {
    let (c2, s) = two_terminal(c, p, q, &[]).unwrap();
    let spec = SweepSpec {
        param: SweepParam::VSource(s),
        values,
        record: vec![],
    };
    let r = sweep(&c2, &spec, Default::default()).unwrap();
    assert!(r.folds.is_empty());
    for pt in &r.points {
        assert!(
            pt.kcl <= 1.0,
            "point {} accepted at {} of the tolerance",
            pt.value,
            pt.kcl
        );
    }
    r.points.iter().map(|p| (p.value, p.response)).collect()
}
