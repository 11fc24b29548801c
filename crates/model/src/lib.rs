//! The elaborated circuit model of sncircuit.
//!
//! [`elaborate()`] turns a parsed [`sncircuit_netlist::Deck`] into a
//! [`Circuit`]: a node index (every non-ground node is a grounded capacitor,
//! 1 F unless a `C` card says otherwise), edges carrying compiled
//! [`EdgeFunction`]s, DC sources, initial conditions, analyses and options.
//! Edge families live in [`family`], one file each; expressions are compiled
//! with exact (dual-number) slopes in [`expr`]. [`export`] writes a circuit
//! back as an ngspice deck, [`gen`] writes the bundled and random netlists.
//! [`graph`] holds the graph algorithms every crate above uses (union-find,
//! biconnected blocks).
//!
//! ```
//! let parsed = sncircuit_netlist::parse_str("t.cir", "t\n.model f power(w=3 alpha=0.4)\nR1 a b f\nR2 b 0 1k\n", None);
//! let e = sncircuit_model::elaborate(&parsed);
//! let c = e.circuit.unwrap();
//! assert_eq!(c.nodes.len(), 2);
//! assert_eq!(c.edges[0].func.eval(1.0), 3.0);
//! ```

pub mod circuit;
pub mod elaborate;
pub mod export;
pub mod expr;
pub mod family;
pub mod gen;
pub mod graph;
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
