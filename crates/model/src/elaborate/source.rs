//! `V` and `I` cards: a DC source, and its transient waveform with the
//! arguments evaluated and checked.

use super::element::shorted;
use super::{codes, Elab};
use crate::circuit::*;
use crate::waveform::Waveform;
use sncircuit_netlist::ast::*;
use sncircuit_netlist::Diagnostic;

impl Elab<'_> {
    /// `V` or `I` from `a` (+) to `b` (−): its DC value (for `.op` and
    /// `.dc`: the DC value, or the waveform at t = 0, as SPICE) and its
    /// waveform. A voltage source on one node is an error.
    pub(super) fn source(&mut self, el: &Element, a: Term, b: Term) -> Result<(), Diagnostic> {
        let wave = match &el.wave {
            Some(w) => Some(self.waveform(w)?),
            None => None,
        };
        let value = match (&el.value, &wave) {
            (Some(v), _) => self.constant(v, "the source value")?,
            (None, Some(w)) => w.initial(),
            (None, None) => unreachable!("parser guarantees a value or a waveform"),
        };
        if a == b && el.kind == ElementKind::V {
            return Err(shorted(el, "source", "terminals")
                .label("same node as the first terminal")
                .help("connect the source between two different nodes"));
        }
        let s = Source {
            name: el.name.text.clone(),
            pos: a,
            neg: b,
            value,
            span: el.span,
        };
        let (kind, list) = if el.kind == ElementKind::V {
            (SourceKind::Voltage, &mut self.circuit.vsources)
        } else {
            (SourceKind::Current, &mut self.circuit.isources)
        };
        list.push(s);
        let index = list.len() - 1;
        if let Some(wave) = wave {
            self.circuit.waves.push(SourceWave { kind, index, wave });
        }
        Ok(())
    }

    /// A source's waveform with its arguments evaluated and checked.
    fn waveform(&self, w: &WaveSpec) -> Result<Waveform, Diagnostic> {
        let mut a = Vec::with_capacity(w.args.len());
        for e in &w.args {
            a.push(self.constant(e, "a waveform value")?);
        }
        let get = |k: usize| a.get(k).copied();
        let wave = match w.kind {
            WaveKind::Pulse => Waveform::Pulse {
                v1: a[0],
                v2: a[1],
                td: get(2).unwrap_or(0.0),
                tr: get(3),
                tf: get(4),
                pw: get(5),
                per: get(6),
                np: get(7),
            },
            WaveKind::Sin => Waveform::Sin {
                vo: a[0],
                va: a[1],
                freq: get(2),
                td: get(3).unwrap_or(0.0),
                theta: get(4).unwrap_or(0.0),
                phase: get(5).unwrap_or(0.0),
            },
            WaveKind::Exp => Waveform::Exp {
                v1: a[0],
                v2: a[1],
                td1: get(2).unwrap_or(0.0),
                tau1: get(3),
                td2: get(4),
                tau2: get(5),
            },
            WaveKind::Pwl => {
                let mut repeat = None;
                let mut td = 0.0;
                for p in &w.params {
                    let v = self.constant(&p.value, &format!("`{}=`", p.name.text))?;
                    if p.name.text == "r" {
                        repeat = Some(v);
                    } else {
                        td = v;
                    }
                }
                Waveform::Pwl {
                    points: a.chunks(2).map(|c| (c[0], c[1])).collect(),
                    repeat,
                    td,
                }
            }
        };
        wave.check().map_err(|msg| {
            Diagnostic::error(
                codes::BAD_WAVEFORM,
                format!("{}: {msg}", w.kind.keyword().to_ascii_uppercase()),
            )
            .at(w.span)
            .label("out of range")
            .help(match w.kind {
                WaveKind::Pulse => "write PULSE(v1 v2 td tr tf pw per) with times ≥ 0",
                WaveKind::Sin => "write SIN(vo va freq td theta phase) with freq, td ≥ 0",
                WaveKind::Exp => "write EXP(v1 v2 td1 tau1 td2 tau2) with times ≥ 0",
                WaveKind::Pwl => {
                    "write PWL(t1 v1 t2 v2 …) with non-decreasing times; r= names one of them"
                }
            })
        })?;
        Ok(wave)
    }
}
