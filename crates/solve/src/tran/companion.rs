//! Floating capacitors as companion edges: over a step with BDF
//! coefficients (a1, a2, β) a capacitor's current C·v̇ is
//! C/(hβ)·(v − a1·vₙ − a2·vₙ₋₁), a conductance in parallel with a history
//! term.

use super::bdf::Bdf;
use super::sources::Sources;
use crate::system::System;
use sncircuit_model::Circuit;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// A capacitor between two nodes, discretised: ψ(v) = G·(v − v₀) with
/// G = C/(hβ). As an edge it stamps exactly the capacitance matrix's
/// C/(hβ) entries into the Newton matrix (the grounded capacitances stay on
/// its diagonal, the fast path).
///
/// G and v₀ change every step; they are held as bit patterns in atomics so
/// that the edge shared with the solver's [`crate::newton::Edges`] is
/// updated in place instead of replaced (no allocation per step). The
/// traits are those of a positive conductance, fixed at construction (the
/// solver reads them only when it builds its edge table).
#[derive(Debug)]
struct Companion {
    g: AtomicU64,
    v0: AtomicU64,
    traits: sncircuit_model::EdgeTraits,
}

impl Companion {
    fn new(g: f64, v0: f64) -> Companion {
        use sncircuit_model::EdgeFunction;
        let traits = sncircuit_model::family::linear::Linear::new(g)
            .traits()
            .clone();
        Companion {
            g: AtomicU64::new(g.to_bits()),
            v0: AtomicU64::new(v0.to_bits()),
            traits,
        }
    }

    fn g(&self) -> f64 {
        f64::from_bits(self.g.load(Ordering::Relaxed))
    }

    fn v0(&self) -> f64 {
        f64::from_bits(self.v0.load(Ordering::Relaxed))
    }

    fn set(&self, g: f64, v0: f64) {
        self.g.store(g.to_bits(), Ordering::Relaxed);
        self.v0.store(v0.to_bits(), Ordering::Relaxed);
    }
}

impl sncircuit_model::EdgeFunction for Companion {
    fn family(&self) -> sncircuit_model::Family {
        sncircuit_model::Family::Linear
    }
    fn eval(&self, v: f64) -> f64 {
        self.g() * (v - self.v0())
    }
    fn eval_slope(&self, v: f64) -> (f64, f64) {
        let g = self.g();
        (g * (v - self.v0()), g)
    }
    fn cocontent(&self, v: f64) -> f64 {
        let v0 = self.v0();
        self.g() * (0.5 * v * v - v0 * v)
    }
    fn traits(&self) -> &sncircuit_model::EdgeTraits {
        &self.traits
    }
    fn inverse(&self, i: f64) -> Option<f64> {
        let g = self.g();
        (g > 0.0).then(|| self.v0() + i / g)
    }
    fn ngspice(&self, v: &str) -> String {
        format!("{}*({v}-{})", self.g(), self.v0())
    }
    fn describe(&self) -> String {
        format!("capacitor companion(g={}, v0={})", self.g(), self.v0())
    }
    fn params(&self) -> Vec<(&'static str, f64)> {
        vec![("g", self.g()), ("v0", self.v0())]
    }
}

/// The floating capacitors of a circuit, each with its companion edge, the
/// current of each at the last accepted point (the history term of
/// TR-BDF2's trapezoidal stage), and the node potentials at the two history
/// points (scratch).
pub(super) struct FloatingCaps {
    /// (node a, node b, capacitance, companion) per capacitor.
    caps: Vec<(usize, usize, f64, Arc<Companion>)>,
    /// C·v̇ of each capacitor at the last accepted point.
    current: Vec<f64>,
    yhist: Vec<f64>,
    yhist2: Vec<f64>,
}

impl FloatingCaps {
    /// The circuit with one edge per floating capacitor appended
    /// (placeholders until the first step sets their companions), and the
    /// handles that update those edges; `None` without floating capacitors.
    pub(super) fn attach(c: &Circuit, tstep: f64) -> Option<(Circuit, FloatingCaps)> {
        if c.floating_caps.is_empty() {
            return None;
        }
        let mut t = c.clone();
        let mut caps = Vec::with_capacity(c.floating_caps.len());
        for k in &c.floating_caps {
            let comp = Arc::new(Companion::new(k.capacitance / tstep, 0.0));
            caps.push((k.a, k.b, k.capacitance, comp.clone()));
            t.edges.push(sncircuit_model::Edge {
                name: k.name.clone(),
                a: sncircuit_model::Term::Node(k.a),
                b: sncircuit_model::Term::Node(k.b),
                func: comp,
                origin: sncircuit_model::EdgeOrigin::Resistor,
                span: k.span,
            });
        }
        let nn = c.nodes.len();
        Some((
            t,
            FloatingCaps {
                current: vec![0.0; caps.len()],
                caps,
                yhist: vec![0.0; nn],
                yhist2: vec![0.0; nn],
            },
        ))
    }

    /// Sets the companions for the step of size `h` to `t_new` with formula
    /// `bdf` from the potentials at the history points `(tn, xn)` and
    /// `(tprev, xprev)` that the formula weighs (sources at those times),
    /// leaving the sources at `t_new`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn update(
        &mut self,
        sys: &mut System,
        sources: &Sources,
        (tn, xn): (f64, &[f64]),
        (tprev, xprev): (f64, &[f64]),
        bdf: &Bdf,
        h: f64,
        t_new: f64,
    ) {
        sources.set(sys, tn);
        sys.potentials(xn, &mut self.yhist);
        sources.set(sys, tprev);
        sys.potentials(xprev, &mut self.yhist2);
        sources.set(sys, t_new);
        let (yh, yh2) = (&self.yhist, &self.yhist2);
        for &(a, b, cap_f, ref comp) in &self.caps {
            let v0 = bdf.a1 * (yh[a] - yh[b]) + bdf.a2 * (yh2[a] - yh2[b]);
            comp.set(cap_f / (h * bdf.beta), v0);
        }
    }

    /// Sets the companions for TR-BDF2's trapezoidal stage of size `hg`
    /// from the accepted point `(tn, xn)` to `tg`: i = 2C/hg·(v − vₙ) − iₙ,
    /// a conductance 2C/hg around v₀ = vₙ + iₙ·hg/(2C) (iₙ recorded by
    /// [`FloatingCaps::record`]). Leaves the sources at `tg`.
    pub(super) fn update_trap(
        &mut self,
        sys: &mut System,
        sources: &Sources,
        (tn, xn): (f64, &[f64]),
        hg: f64,
        tg: f64,
    ) {
        sources.set(sys, tn);
        sys.potentials(xn, &mut self.yhist);
        sources.set(sys, tg);
        let yh = &self.yhist;
        for (&(a, b, cap_f, ref comp), &i) in self.caps.iter().zip(&self.current) {
            let g = 2.0 * cap_f / hg;
            comp.set(g, yh[a] - yh[b] + i / g);
        }
    }

    /// Records each capacitor's current at the accepted state `x` (sources
    /// at its time): its companion's current g·(v − v₀) in the last stage,
    /// the discretised C·v̇.
    pub(super) fn record(&mut self, sys: &System, x: &[f64]) {
        sys.potentials(x, &mut self.yhist);
        let yh = &self.yhist;
        for (&(a, b, _, ref comp), i) in self.caps.iter().zip(self.current.iter_mut()) {
            *i = comp.g() * (yh[a] - yh[b] - comp.v0());
        }
    }
}
