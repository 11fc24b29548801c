//! The sncircuit netlist language: a SPICE deck dialect.
//!
//! This crate turns text into a [`Deck`]: it splits the deck into cards
//! (comments, `+` continuation lines), tokenises them, parses expressions and
//! directives, follows `.include`, and reports every problem as a located
//! [`Diagnostic`]. It knows nothing about what the names mean; resolving
//! nodes, parameters and models is the job of `sncircuit-model`.
//!
//! ```
//! let parsed = sncircuit_netlist::parse_str("demo.cir", "demo\nR1 a 0 1k\nV1 a 0 5\n.op\n", None);
//! assert!(!parsed.has_errors());
//! assert_eq!(parsed.deck.items.len(), 3);
//! ```

pub mod ast;
pub mod diag;
pub mod expr;
pub mod lex;
pub mod parse;
pub mod source;
pub mod subckt;

pub use ast::*;
pub use diag::{Diagnostic, Diagnostics, Severity};
pub use parse::{parse_file, parse_str, suggest, Parsed};
pub use source::{FileId, SourceMap, Span};
