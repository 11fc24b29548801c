//! `.param` values: evaluated in dependency order (through `.func`
//! bodies), with cycles reported once.

use super::{codes, Elab};
use sncircuit_netlist::ast::*;
use sncircuit_netlist::Diagnostic;
use std::collections::{HashMap, HashSet};

impl Elab<'_> {
    /// Evaluates every `.param` (a later definition replaces an earlier
    /// one, with a warning); a failed one is remembered in `failed`.
    pub(super) fn eval_params(&mut self, deck: &Deck) {
        let mut defs: Vec<&Param> = Vec::new();
        let mut index: HashMap<String, usize> = HashMap::new();
        for item in &deck.items {
            if let Item::Param(ps) = item {
                for p in ps {
                    if let Some(&i) = index.get(&p.name.text) {
                        self.diags.push(
                            Diagnostic::warning(
                                codes::REDEFINED,
                                format!(
                                    "parameter `{}` is defined again; the later value is used",
                                    p.name.text
                                ),
                            )
                            .at(p.name.span)
                            .label("defined again here")
                            .note(format!(
                                "first defined at {}",
                                self.sources.location(defs[i].name.span)
                            )),
                        );
                        defs[i] = p;
                    } else {
                        index.insert(p.name.text.clone(), defs.len());
                        defs.push(p);
                    }
                }
            }
        }
        // Dependencies: identifiers that name parameters, through function bodies too.
        let deps: Vec<Vec<usize>> = defs
            .iter()
            .map(|p| {
                let mut names = HashSet::new();
                self.idents(&p.value, &mut names, &mut HashSet::new());
                let mut v: Vec<usize> =
                    names.iter().filter_map(|n| index.get(n).copied()).collect();
                v.sort();
                v
            })
            .collect();
        // 0 = unvisited, 1 = in progress, 2 = done, 3 = failed
        let mut state = vec![0u8; defs.len()];
        for start in 0..defs.len() {
            self.eval_param(start, &defs, &deps, &mut state, &mut Vec::new());
        }
        for (p, st) in defs.iter().zip(&state) {
            if *st == 3 {
                self.failed.insert(p.name.text.clone());
            }
        }
    }

    fn idents(&self, e: &SExpr, out: &mut HashSet<String>, funcs_seen: &mut HashSet<String>) {
        e.walk(&mut |n| match &n.kind {
            SExprKind::Ident(s) => {
                out.insert(s.clone());
            }
            SExprKind::Call(f, _) => {
                if let Some((args, body)) = self.funcs.get(f) {
                    if funcs_seen.insert(f.clone()) {
                        let mut inner = HashSet::new();
                        self.idents(body, &mut inner, funcs_seen);
                        for a in args {
                            inner.remove(a);
                        }
                        out.extend(inner);
                    }
                }
            }
            _ => {}
        });
    }

    fn eval_param(
        &mut self,
        i: usize,
        defs: &[&Param],
        deps: &[Vec<usize>],
        state: &mut [u8],
        path: &mut Vec<usize>,
    ) -> bool {
        match state[i] {
            2 => return true,
            3 => return false,
            1 => {
                let chain: Vec<&str> = path
                    .iter()
                    .skip_while(|&&k| k != i)
                    .map(|&k| defs[k].name.text.as_str())
                    .chain(std::iter::once(defs[i].name.text.as_str()))
                    .collect();
                self.diags.push(
                    Diagnostic::error(
                        codes::PARAM_CYCLE,
                        format!("parameter `{}` depends on itself", defs[i].name.text),
                    )
                    .at(defs[i].name.span)
                    .label("its value refers back to it")
                    .note(format!("cycle: {}", chain.join(" -> ")))
                    .help("give one parameter of the cycle a value that does not refer back"),
                );
                for &k in path.iter().skip_while(|&&k| k != i) {
                    state[k] = 3;
                }
                return false;
            }
            _ => {}
        }
        state[i] = 1;
        path.push(i);
        let mut ok = true;
        for &d in &deps[i] {
            if !self.eval_param(d, defs, deps, state, path) {
                ok = false;
            }
        }
        path.pop();
        if state[i] == 3 {
            return false;
        }
        if !ok {
            state[i] = 3;
            return false;
        }
        match self.constant(
            &defs[i].value,
            &format!("parameter `{}`", defs[i].name.text),
        ) {
            Ok(v) => {
                self.params.insert(defs[i].name.text.clone(), v);
                state[i] = 2;
                true
            }
            Err(d) => {
                self.diags.push(d);
                state[i] = 3;
                false
            }
        }
    }
}
