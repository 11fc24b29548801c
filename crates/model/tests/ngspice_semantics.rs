//! Differential tests of expression semantics against ngspice: B-source
//! expressions of V(a) (`expressions_match_ngspice`) and constant `.param`
//! expressions (`param_expressions_match_ngspice_numparam`), which ngspice
//! evaluates with a different parser.
//!
//! For each expression `expr` of V(a) and each tension x, ngspice runs
//!
//! ```text
//! V1 a 0 DC x
//! B1 b 0 I={expr}
//! R1 b 0 1
//! ```
//!
//! and prints V(b) = −I(x) with 15 significant digits (`set numdgt=15`). The
//! same expression as an sncircuit edge `B1 a 0 I={expr}` compiles to an edge
//! function ψ, and ψ(x) must equal −V(b).
//!
//! The circuit is linear in V(b) and V(a) is fixed by the source, so from its
//! second Newton iteration on ngspice evaluates the expression at exactly x:
//! the printed value is the expression's value rounded to 15 digits. The
//! tolerance is therefore 1e-9 relative (plus 1e-12 absolute for results
//! that are 0): far above printing (5e-15) and libm (1 ulp) differences,
//! far below any semantic difference (|x|^y vs x^y, sgn(0), u(0), rounding
//! of nint, pwl extrapolation, precedence).
//!
//! ngspice's operating point fails when the expression or its slope is not
//! finite where Newton evaluates it (sqrt of a negative number, the infinite
//! slope of pwr(x, 0.4) at 0); `.nodeset V(a)=x` starts Newton at x so that
//! only x itself matters. Such a case is counted as skipped; at least 90% of
//! the cases must run. Without `ngspice` on PATH the test prints why and
//! passes.
//!
//! Comparison thresholds are integers on purpose: ngspice parses decimal
//! constants only to within an ulp, and differently in expressions and in
//! source values (`0.5` in a B expression is 0.49999999999999994, `DC 0.3`
//! is 0.30000000000000004), so `V(a) <= 0.3` at `DC 0.3` would compare
//! ngspice's parser, not the semantics of `<=`.

use sncircuit_model::elaborate;
use sncircuit_netlist::parse_str;
use std::io::Write;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

const REL_TOL: f64 = 1e-9;
const ABS_TOL: f64 = 1e-12;

/// Whether our value matches ngspice's (false for a NaN).
fn agrees(ours: f64, theirs: f64) -> bool {
    (ours - theirs).abs() <= REL_TOL * theirs.abs() + ABS_TOL
}

/// Tensions at which every expression is compared (0 included: ngspice's
/// sgn(0) = 0, u(0) = 0.5; -2.5 is a tie for nint).
const XS: &[f64] = &[-2.5, -0.7, 0.0, 0.3, 1.0, 2.2];

const PREAMBLE: &str = ".param p=2.5 q={p*2}\n\
                        .func f(x) {x*x+1}\n\
                        .func g(x,y) {x*y-y}\n";

/// Expressions of V(a). All are defined at V(a) = 0 for sncircuit (an edge
/// must have a finite ψ(0)).
const EXPRS: &[&str] = &[
    // precedence and power
    "-2^2",
    "2^3^2",
    "2**3**2",
    "1+2*3-4/8",
    "-V(a)^2",
    "V(a)^2",
    "V(a)^3",
    "V(a)**3",
    "pow(V(a),3)",
    "V(a)^0.5",
    "V(a)**1.5",
    "pow(V(a),2.5)",
    "(V(a)+3)^-1",
    "2^-V(a)",
    "pwr(V(a),0.4)",
    "pwr(V(a),3)",
    "3*pwr(V(a),0.4)",
    "pwr(V(a),1.5)",
    "-V(a)",
    "2*-V(a)",
    "V(a)*V(a)*V(a)-V(a)",
    "2*V(a)-3*V(a)/4+1e-3",
    "1k*V(a)+1m",
    "V(a,0)",
    // piecewise
    "abs(V(a))",
    "sgn(V(a))",
    "u(V(a))",
    "uramp(V(a))",
    "min(V(a),0.5)",
    "max(V(a),-0.5)",
    "max(min(V(a),1),-1)",
    "floor(V(a))",
    "ceil(V(a))",
    "nint(V(a))",
    "sgn(V(a))*abs(V(a))^0.5",
    // logic
    "V(a) > 0 ? 1 : -1",
    "V(a) >= 1 ? V(a) : 2*V(a)",
    "V(a) ? 1 : 2",
    "V(a) < 0.5",
    "V(a) <= 1",
    "V(a) <= 0",
    "V(a) == 1",
    "V(a) != 1",
    "V(a) > -1 && V(a) < 1",
    "V(a) < -1 || V(a) > 2",
    "!(V(a) > 0)",
    "(V(a) > 0)*V(a)",
    "!V(a) == 0",
    "1 - -V(a)",
    "V(a) > 0 == 1",
    "2*V(a) > 1 ? 3 : 4 + 1",
    "V(a) < 1 && V(a) > -1 || V(a) > 2",
    "V(a) > 0 ? V(a) < 1 ? 1 : 2 : 3",
    "-V(a)^2 + 2^-2",
    // transcendental
    "exp(V(a))",
    "exp(-V(a)*V(a))",
    "ln(V(a)+3)",
    "log(V(a)+3)",
    "log10(V(a)+3)",
    "sqrt(V(a)+3)",
    "sqrt(V(a))",
    "sin(V(a))",
    "cos(V(a))",
    "tan(V(a)*0.5)",
    "atan(V(a))",
    "asin(V(a)/3)",
    "acos(V(a)/3)",
    "sinh(V(a))",
    "cosh(V(a))",
    "tanh(V(a))",
    "asinh(V(a))",
    "acosh(V(a)+4)",
    "atanh(V(a)/3)",
    "pi*V(a)",
    // pwl, with linear extrapolation beyond the end points
    "pwl(V(a), -1,-2, 0,0, 1,3)",
    "pwl(V(a), 0,1, 2,5)",
    "pwl(V(a), -2,1, -1,0, 1,0, 2,1)",
    // .param and .func
    "p*V(a)",
    "q*V(a)+p",
    "f(V(a))",
    "g(V(a), 2)",
    "f(V(a))*g(V(a), 0.5)",
    "g(f(V(a)), p)",
];

/// Constant expressions as `.param` values, which ngspice evaluates with its
/// numparam parser: there `pwr` is |x|^y and `pow` is C's pow, the other way
/// round from B-sources.
const PARAM_EXPRS: &[&str] = &[
    "pwr(-2,3)",
    "pwr(-2,0.5)",
    "pwr(2,0.5)",
    "pow(-2,3)",
    "pow(-2,2)",
    "pow(2,0.5)",
    "(-2)^3",
    "(-2)**3",
    "(-2)^0.5",
    "-2^2",
    "2^3^2",
    "2**0.5",
    "3*-2",
    "sgn(0)",
    "sgn(-3)",
    "abs(-3)",
    "ln(2)",
    "log(2)",
    "log10(2)",
    "exp(1)",
    "sqrt(2)",
    "nint(2.5)",
    "nint(-2.5)",
    "floor(-1.5)",
    "ceil(-1.5)",
    "2 > 1 ? 5 : 6",
    "1 < 0 ? 5 : 6",
    "!0",
    "1 && 0 || 1",
    "min(1,2)",
    "max(1,2)",
    "tanh(1)",
    "atan(1)",
    "sinh(1)",
    "cosh(1)",
    "asinh(1)",
    "acosh(2)",
    "atanh(0.5)",
    "asin(0.5)",
    "acos(0.5)",
    "pi",
    "1k*2",
    "2.5meg/1e6",
    "p*q",
    "f(-2)",
    "g(3, -2)",
    "fp(-2)",
    "fq(-2)",
];

const PARAM_PREAMBLE: &str = ".func fp(x) {pwr(x,3)}\n.func fq(x) {pow(x,3)}\n";

fn ngspice_available() -> bool {
    Command::new("ngspice")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// −V(b) from ngspice, or `None` if its operating point failed.
fn ngspice_value(expr: &str, x: f64) -> Option<f64> {
    let deck = format!(
        "differential\n{PREAMBLE}V1 a 0 DC {x:e}\nB1 b 0 I={{{expr}}}\nR1 b 0 1\n\
         .nodeset V(a)={x:e}\n\
         .control\nset numdgt=15\nop\nprint v(b)\n.endc\n.end\n"
    );
    ngspice_print(&deck, "v(b)").map(|v| -v)
}

/// The value of `.param x={expr}` in ngspice (as the voltage of `V1 a 0 {x}`).
fn ngspice_param(expr: &str) -> Option<f64> {
    let deck = format!(
        "param\n{PREAMBLE}{PARAM_PREAMBLE}.param x={{{expr}}}\nV1 a 0 {{x}}\nR1 a 0 1\n\
         .control\nset numdgt=15\nop\nprint v(a)\n.endc\n.end\n"
    );
    ngspice_print(&deck, "v(a)")
}

/// Runs a deck in `ngspice -b` and reads `print VAR` from its output.
fn ngspice_print(deck: &str, var: &str) -> Option<f64> {
    let mut child = Command::new("ngspice")
        .arg("-b")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("ngspice runs");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(deck.as_bytes())
        .unwrap();
    let out = child.wait_with_output().expect("ngspice finishes");
    let text = String::from_utf8_lossy(&out.stdout);
    let prefix = format!("{var} = ");
    text.lines()
        .find_map(|l| l.trim().strip_prefix(prefix.as_str()))
        .and_then(|v| v.trim().parse::<f64>().ok())
}

/// The sncircuit value of `.param x={expr}`.
fn our_param(expr: &str) -> f64 {
    let deck =
        format!("param\n{PREAMBLE}{PARAM_PREAMBLE}.param x={{{expr}}}\nV1 a 0 {{x}}\nR1 a 0 1\n");
    let parsed = parse_str("param.cir", &deck, None);
    let e = elaborate(&parsed);
    match e.circuit {
        Some(c) => c.vsources[0].value,
        None => f64::NAN,
    }
}

#[test]
fn param_expressions_match_ngspice_numparam() {
    if !ngspice_available() {
        println!("SKIPPED: `ngspice` is not on PATH; the differential test needs ngspice 39 (apt install ngspice)");
        return;
    }
    let next = AtomicUsize::new(0);
    let results = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..4 {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(&expr) = PARAM_EXPRS.get(i) else {
                    break;
                };
                let theirs = ngspice_param(expr);
                results.lock().unwrap().push((i, expr, theirs));
            });
        }
    });
    let mut results = results.into_inner().unwrap();
    results.sort_by_key(|r| r.0);
    let mut ran = 0;
    let mut skipped = Vec::new();
    let mut mismatches = Vec::new();
    for (_, expr, theirs) in results {
        let ours = our_param(expr);
        match theirs {
            None => skipped.push(expr),
            Some(t) => {
                ran += 1;
                if !agrees(ours, t) {
                    mismatches.push(format!(
                        ".param x={{{expr}}}: sncircuit {ours:e}, ngspice {t:e}"
                    ));
                }
            }
        }
    }
    println!(
        "{} .param cases: {ran} compared, skipped (ngspice failed): {skipped:?}",
        PARAM_EXPRS.len()
    );
    assert!(mismatches.is_empty(), "{}", mismatches.join("\n"));
    assert!(
        ran * 10 >= PARAM_EXPRS.len() * 9,
        "only {ran} ran; skipped {skipped:?}"
    );
}

/// ψ(x) of the sncircuit edge `B1 a 0 I={expr}`.
fn our_value(expr: &str, x: f64) -> f64 {
    let deck = format!("differential\n{PREAMBLE}B1 a 0 I={{{expr}}}\n");
    let parsed = parse_str("diff.cir", &deck, None);
    let e = elaborate(&parsed);
    let c = e.circuit.unwrap_or_else(|| {
        panic!(
            "`{expr}` does not elaborate:\n{}",
            e.diagnostics
                .iter()
                .map(|d| d.render(&parsed.sources, false))
                .collect::<String>()
        )
    });
    c.edges[0].func.eval(x)
}

#[test]
fn expressions_match_ngspice() {
    if !ngspice_available() {
        println!("SKIPPED: `ngspice` is not on PATH; the differential test needs ngspice 39 (apt install ngspice)");
        return;
    }
    let cases: Vec<(&str, f64)> = EXPRS
        .iter()
        .flat_map(|e| XS.iter().map(move |&x| (*e, x)))
        .collect();
    let next = AtomicUsize::new(0);
    let results = Mutex::new(Vec::new());
    let workers = std::thread::available_parallelism().map_or(2, |n| n.get()) * 2;
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(&(expr, x)) = cases.get(i) else {
                    break;
                };
                let theirs = ngspice_value(expr, x);
                results.lock().unwrap().push((i, expr, x, theirs));
            });
        }
    });
    let mut results = results.into_inner().unwrap();
    results.sort_by_key(|r| r.0);
    let mut ran = 0;
    let mut skipped = Vec::new();
    let mut mismatches = Vec::new();
    for (_, expr, x, theirs) in results {
        let ours = our_value(expr, x);
        match theirs {
            None => skipped.push(format!("{expr} at {x}")),
            Some(t) => {
                ran += 1;
                if !agrees(ours, t) {
                    mismatches.push(format!(
                        "{expr} at V(a)={x}: sncircuit {ours:e}, ngspice {t:e}"
                    ));
                }
            }
        }
    }
    println!(
        "{} cases: {ran} compared, {} skipped (ngspice failed: {})",
        cases.len(),
        skipped.len(),
        skipped.join("; ")
    );
    assert!(
        mismatches.is_empty(),
        "{} mismatches:\n{}",
        mismatches.len(),
        mismatches.join("\n")
    );
    assert!(
        ran * 10 >= cases.len() * 9,
        "only {ran} of {} cases ran in ngspice; skipped: {}",
        cases.len(),
        skipped.join("; ")
    );
}
