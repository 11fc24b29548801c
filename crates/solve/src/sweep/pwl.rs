//! The equivalent edge function of an Algorithm 1 sweep as a netlist card:
//! `.model NAME pwl (ζ,μ) …`, which a netlist can use as the edge function
//! of a single edge in place of the two-terminal network.

use super::SweepResult;
use sncircuit_model::family::num;
use std::fmt::Write as _;

/// A `.model NAME pwl` card ([`SweepResult::pwl_model`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PwlModel {
    /// The card's text: a comment line, the `.model` line, and the points
    /// four to a continuation line; ends in a newline.
    pub card: String,
    /// The number of (ζ, μ) points on the card.
    pub points: usize,
}

/// Why a sweep gives no pwl model.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PwlError {
    /// The terminal relation folds: several flows for one ζ, so ψ̄ is not a
    /// function.
    #[error("the sweep folds ({folds} turning point(s)), so ψ̄ is not a function")]
    Folds {
        /// The number of turning points.
        folds: usize,
    },
}

impl SweepResult {
    /// The sweep's (value, response) points as a `.model NAME pwl` card
    /// with the comment line `* {comment}`: sorted by value, one point per
    /// value (the first computed), numbers as [`num`] prints them.
    pub fn pwl_model(&self, name: &str, comment: &str) -> Result<PwlModel, PwlError> {
        if !self.folds.is_empty() {
            return Err(PwlError::Folds {
                folds: self.folds.len(),
            });
        }
        let mut card = format!("* {comment}\n.model {name} pwl");
        let mut pts: Vec<(f64, f64)> = self.points.iter().map(|p| (p.value, p.response)).collect();
        pts.sort_by(|x, y| x.0.total_cmp(&y.0));
        pts.dedup_by(|x, y| x.0 == y.0);
        for (k, (z, m)) in pts.iter().enumerate() {
            if k % 4 == 0 {
                card.push_str("\n+");
            }
            let _ = write!(card, " ({},{})", num(*z), num(*m));
        }
        card.push('\n');
        Ok(PwlModel {
            card,
            points: pts.len(),
        })
    }
}

#[cfg(test)]
mod tests {
    use crate::sweep::{sweep, two_terminal, Fold, PwlError, SweepSpec};
    use crate::system::SweepParam;

    /// ψ̄ of a 2 Ω resistor: the points sorted by ζ, a repeated ζ once,
    /// four to a continuation line; a fold refuses the card.
    #[test]
    fn a_resistor_gives_its_line_sorted_four_to_a_row() {
        let p = sncircuit_netlist::parse_str("t.cir", "t\nR1 a 0 2\n", None);
        let c = sncircuit_model::elaborate(&p).circuit.unwrap();
        let (c2, s) = two_terminal(&c, "a", "0", &[]).unwrap();
        let spec = SweepSpec {
            param: SweepParam::VSource(s),
            values: vec![2.0, -1.0, 1.0, 3.0, 2.0, 4.0],
            record: vec![],
        };
        let mut r = sweep(&c2, &spec, Default::default()).unwrap();
        let m = r.pwl_model("g", "a comment").unwrap();
        assert_eq!(m.points, 5);
        assert_eq!(
            m.card,
            "* a comment\n.model g pwl\n+ (-1,-0.5) (1,0.5) (2,1) (3,1.5)\n+ (4,2)\n"
        );
        r.folds.push(Fold {
            value: 1.0,
            response: 0.5,
        });
        assert_eq!(r.pwl_model("g", ""), Err(PwlError::Folds { folds: 1 }));
    }
}
