//! The elaborated circuit model of sncircuit.
//!
//! [`elaborate`] turns a parsed [`sncircuit_netlist::Deck`] into a
//! [`Circuit`]: a node index (every non-ground node is a grounded capacitor,
//! 1 F unless a `C` card says otherwise), edges carrying compiled
//! [`EdgeFunction`]s, DC sources, initial conditions, analyses and options.
//! Edge families live in [`family`], one file each; expressions are compiled
//! with exact (dual-number) slopes in [`expr`]. [`export`] writes a circuit
//! back as an ngspice deck, [`gen`] writes the bundled and random netlists.
//!
//! ```
//! let parsed = sncircuit_netlist::parse_str("t.cir", "t\n.model f power(w=3 alpha=0.4)\nR1 a b f\nR2 b 0 1k\n", None);
//! let e = sncircuit_model::elaborate(&parsed);
//! let c = e.circuit.unwrap();
//! assert_eq!(c.nodes.len(), 2);
//! assert_eq!(c.edges[0].func.eval(1.0), 3.0);
//! ```

// `Diagnostic` (about 160 bytes) is the error type of every check by design;
// errors are rare and reported once, so boxing it would buy nothing.
#![allow(clippy::result_large_err)]
// `!(x > 0.0)` is deliberate throughout: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// `usize::is_multiple_of` is newer than the workspace's rust-version (1.85).
#![allow(clippy::manual_is_multiple_of)]

pub mod circuit;
pub mod elaborate;
pub mod export;
pub mod expr;
pub mod family;
pub mod gen;
pub mod measure;
pub mod waveform;

pub use circuit::*;
pub use elaborate::{elaborate, Elaborated};
pub use family::{EdgeFn, EdgeFunction, EdgeTraits, Family, Sign, ZeroSet};
pub use sncircuit_netlist as netlist;

/// Parses and elaborates a netlist file.
pub fn load(path: &std::path::Path) -> (sncircuit_netlist::Parsed, Elaborated) {
    let parsed = sncircuit_netlist::parse_file(path);
    let e = elaborate(&parsed);
    (parsed, e)
}
