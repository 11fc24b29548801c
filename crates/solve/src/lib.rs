//! Numerical engines of sncircuit: sparse nodal assembly on faer, Newton
//! iterations for operating points, continuation for sweeps (the paper's
//! Algorithm 1), and transient integration. Knows nothing about text.
//!
//! ```
//! let p = sncircuit_netlist::parse_str("t.cir", "t\nR1 a b 2\nR2 b c 1\nV1 a c 3\n", None);
//! let c = sncircuit_model::elaborate(&p).circuit.unwrap();
//! let op = sncircuit_solve::op::operating_point(&c, Default::default()).unwrap();
//! assert!((op.tensions[0] - 2.0).abs() < 1e-9 && (op.cocontent - 1.5).abs() < 1e-9);
//! ```

pub mod branch;
pub mod feasible;
pub mod graph;
mod interp;
pub mod linsys;
pub mod newton;
pub mod op;
pub mod prune;
pub mod sweep;
pub mod system;
pub mod tran;
pub mod verify;
