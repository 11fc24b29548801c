//! An edge given by an expression of its branch voltage (a B-source
//! `I={...}` that is not recognised as a closed-form family). Slopes are exact
//! (dual numbers); the cocontent is computed by adaptive Gauss–Kronrod
//! quadrature; traits come from sampling and are marked inexact.

use super::*;
use crate::expr::CExpr;

#[derive(Debug, Clone)]
pub struct ExprEdge {
    pub expr: CExpr,
    /// The source text, for summaries.
    pub text: String,
    traits: EdgeTraits,
}

impl ExprEdge {
    pub fn new(expr: CExpr, text: String) -> ExprEdge {
        let traits = sample_traits(&|v| {
            let d = expr.eval(v);
            (d.v, d.d)
        });
        ExprEdge { expr, text, traits }
    }
}

impl EdgeFunction for ExprEdge {
    fn family(&self) -> Family {
        Family::Expr
    }
    fn eval(&self, v: f64) -> f64 {
        self.expr.eval(v).v
    }
    fn eval_slope(&self, v: f64) -> (f64, f64) {
        let d = self.expr.eval(v);
        (d.v, d.d)
    }
    fn cocontent(&self, v: f64) -> f64 {
        integrate(&|t| self.expr.eval(t).v, 0.0, v, 1e-12)
    }
    fn traits(&self) -> &EdgeTraits {
        &self.traits
    }
    fn inverse(&self, i: f64) -> Option<f64> {
        if self.traits.strictly_monotone
            && self.traits.unbounded
            && !self.traits.singular_slope.is_empty()
        {
            invert_monotone(self, i)
        } else {
            None
        }
    }
    fn ngspice(&self, v: &str) -> String {
        self.expr.to_ngspice(v)
    }
    fn describe(&self) -> String {
        format!("expr({})", self.text)
    }
    fn params(&self) -> Vec<(&'static str, f64)> {
        vec![]
    }
}
