//! Mutation testing (issue 15): decks derived from the bundled netlists, the
//! test fixtures and `gen random` decks of every family, each mutated by a
//! few seeded operators (card deletion and duplication, number
//! perturbations, node swaps and shorts, family and parameter changes), are
//! run through `op --json`, `dc sweep` and `tran --tstop 1` with a per-case
//! time limit. Asserted for every case:
//!
//! * no panic (no "panicked" on stderr, no death by a signal) and no hang
//!   (killed at the time limit);
//! * an exit code from the documented set 0–4;
//! * no NaN or infinity in what an exit 0 (or 4) wrote;
//! * for every exit 0 of `op --json`, an independent check of the returned
//!   state against the deck, elaborated here by the library: the tensions
//!   are the potential differences (within reltol·max|y| + vntol), every
//!   reported flow is ψ(tension) within the tolerances of a converged
//!   Newton iteration (in current, reltol·|i| + abstol, or in tension,
//!   ψ over [v − δ, v + δ] with δ = reltol·|v| + vntol), and Kirchhoff's
//!   current law holds at every node: |Σ flows + sources| ≤
//!   reltol·max|i at the node| + abstol.
//!
//! 10³ cases run in the default suite; 10⁵ with `cargo test --test mutation
//! -- --ignored`. `SNCIRCUIT_MUTATION_CASES=N` and
//! `SNCIRCUIT_MUTATION_SEED=S` change the count and the seed. Failing decks
//! are saved under the cargo target's temporary directory, and every
//! failure names the case, its seed deck and its mutations, so that it can
//! be rerun by hand (see docs/reliability.md).

mod common;

use common::*;
use sncircuit_model::{Circuit, Term};
use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::Mutex;
use std::time::{Duration, Instant};

// ---------------------------------------------------------------------------
// Deterministic randomness (SplitMix64: small, and the same on every host).

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn pick<'a, T>(&mut self, v: &'a [T]) -> &'a T {
        &v[self.below(v.len())]
    }
}

// ---------------------------------------------------------------------------
// Seed decks

/// The bundled paper netlists, the test fixtures, and small `gen random`
/// decks of every family (with and without sources and negative edges).
fn seed_decks() -> Vec<(String, String)> {
    let mut out = Vec::new();
    for p in paper_netlists() {
        let name = format!(
            "netlists/paper/{}",
            p.file_name().unwrap().to_string_lossy()
        );
        out.push((name, std::fs::read_to_string(&p).unwrap()));
    }
    let mut fx: Vec<PathBuf> = std::fs::read_dir(repo().join("tests").join("fixtures"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "cir"))
        .collect();
    fx.sort();
    for p in fx {
        let name = format!(
            "tests/fixtures/{}",
            p.file_name().unwrap().to_string_lossy()
        );
        out.push((name, std::fs::read_to_string(&p).unwrap()));
    }
    let families = [
        "linear",
        "power",
        "deadzone",
        "tanh",
        "chua",
        "tunnel",
        "josephson",
    ];
    for (k, fam) in families.iter().enumerate() {
        for (variant, (nodes, sources, neg, ic)) in
            [(6, 0, 0.0, true), (9, 2, 0.3, false), (8, 1, 0.5, true)]
                .into_iter()
                .enumerate()
        {
            let seed = 100 + 10 * k as u64 + variant as u64;
            let spec = sncircuit_model::gen::GenSpec {
                seed,
                families: vec![sncircuit_model::gen::GenFamily::parse(fam).unwrap()],
                negative_fraction: neg,
                sources,
                ic,
            };
            let mut buf = Vec::new();
            sncircuit_model::gen::random(nodes, 3.0, &spec, &mut buf).unwrap();
            let args = format!(
                "gen random --nodes {nodes} --avg-degree 3 --families {fam} --sources {sources} --negative-fraction {neg} --seed {seed}{}",
                if ic { "" } else { " --no-ic" }
            );
            out.push((args, String::from_utf8(buf).unwrap()));
        }
    }
    // All families in one deck.
    let spec = sncircuit_model::gen::GenSpec {
        seed: 7,
        families: families
            .iter()
            .map(|f| sncircuit_model::gen::GenFamily::parse(f).unwrap())
            .collect(),
        negative_fraction: 0.2,
        sources: 1,
        ic: true,
    };
    let mut buf = Vec::new();
    sncircuit_model::gen::random(12, 4.0, &spec, &mut buf).unwrap();
    out.push((
        "gen random --nodes 12 --families linear,power,deadzone,tanh,chua,tunnel,josephson --sources 1 --negative-fraction 0.2 --seed 7".into(),
        String::from_utf8(buf).unwrap(),
    ));
    out
}

// ---------------------------------------------------------------------------
// Mutations

/// Byte ranges of the numbers in a line: a digit (or `.digit`) not preceded
/// by a letter, digit or `_`, with an optional sign, exponent and suffix.
fn numbers(line: &str) -> Vec<(usize, usize)> {
    let b = line.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts =
            b[i].is_ascii_digit() || (b[i] == b'.' && i + 1 < b.len() && b[i + 1].is_ascii_digit());
        let prev_ok =
            i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_' || b[i - 1] == b'.');
        if starts && prev_ok {
            let mut s = i;
            if s > 0 && b[s - 1] == b'-' {
                s -= 1;
            }
            let mut j = i;
            while j < b.len() && (b[j].is_ascii_digit() || b[j] == b'.') {
                j += 1;
            }
            if j < b.len() && (b[j] == b'e' || b[j] == b'E') {
                let mut k = j + 1;
                if k < b.len() && (b[k] == b'+' || b[k] == b'-') {
                    k += 1;
                }
                if k < b.len() && b[k].is_ascii_digit() {
                    while k < b.len() && b[k].is_ascii_digit() {
                        k += 1;
                    }
                    j = k;
                }
            }
            while j < b.len() && b[j].is_ascii_alphabetic() {
                j += 1;
            }
            out.push((s, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

const NUMBER_OPS: &[&str] = &[
    "number:zero",
    "number:negate",
    "number:huge",
    "number:tiny",
    "number:nan-text",
    "number:malformed",
    "number:scale",
];
const OPS: &[&str] = &[
    "delete-card",
    "duplicate-card",
    "number:zero",
    "number:negate",
    "number:huge",
    "number:tiny",
    "number:nan-text",
    "number:malformed",
    "number:scale",
    "swap-nodes",
    "short-nodes",
    "ground-node",
    "family-swap",
    "param-delete",
];

fn is_element(l: &str) -> bool {
    l.trim_start()
        .chars()
        .next()
        .is_some_and(|c| "RrBbVvIiCc".contains(c))
}

/// Applies operator `op` to a random applicable line; false if none is.
fn apply(op: &str, lines: &mut Vec<String>, rng: &mut Rng) -> bool {
    // Line 0 is the title: never mutated.
    let body: Vec<usize> = (1..lines.len())
        .filter(|&k| {
            let t = lines[k].trim();
            !t.is_empty() && !t.starts_with('*') && !t.eq_ignore_ascii_case(".end")
        })
        .collect();
    if body.is_empty() {
        return false;
    }
    match op {
        "delete-card" => {
            let k = *rng.pick(&body);
            lines.remove(k);
            true
        }
        "duplicate-card" => {
            let k = *rng.pick(&body);
            let l = lines[k].clone();
            lines.insert(k + 1, l);
            true
        }
        _ if NUMBER_OPS.contains(&op) => {
            let cands: Vec<(usize, (usize, usize))> = body
                .iter()
                .flat_map(|&k| numbers(&lines[k]).into_iter().map(move |r| (k, r)))
                .collect();
            if cands.is_empty() {
                return false;
            }
            let (k, (a, b)) = *rng.pick(&cands);
            let old = lines[k][a..b].to_string();
            let x: f64 = old
                .trim_end_matches(|c: char| c.is_ascii_alphabetic())
                .parse()
                .unwrap_or(1.0);
            let new = match op {
                "number:zero" => rng.pick(&["0", "-0", "0.0", "0e0"]).to_string(),
                "number:negate" => {
                    if let Some(s) = old.strip_prefix('-') {
                        s.to_string()
                    } else {
                        format!("-{old}")
                    }
                }
                "number:huge" => rng
                    .pick(&["1e308", "-1e308", "1.7976931348623157e308", "1e30", "1e15"])
                    .to_string(),
                "number:tiny" => rng
                    .pick(&["1e-308", "5e-324", "1e-300", "2.2e-308", "1e-15"])
                    .to_string(),
                "number:nan-text" => rng
                    .pick(&["nan", "NaN", "inf", "-inf", "1e999", "-1e999", "infinity"])
                    .to_string(),
                "number:malformed" => rng
                    .pick(&["1k5", "1..2", "--1", "1e", "+", "", "1e+", "0x10", "1,5"])
                    .to_string(),
                _ => format!("{:e}", x * if rng.below(2) == 0 { 1e6 } else { 1e-6 }),
            };
            lines[k].replace_range(a..b, &new);
            true
        }
        "swap-nodes" | "short-nodes" | "ground-node" => {
            let els: Vec<usize> = body
                .iter()
                .copied()
                .filter(|&k| is_element(&lines[k]))
                .collect();
            if els.is_empty() {
                return false;
            }
            let k = *rng.pick(&els);
            let mut t: Vec<String> = lines[k].split_whitespace().map(str::to_string).collect();
            if t.len() < 3 {
                return false;
            }
            match op {
                "swap-nodes" => t.swap(1, 2),
                "short-nodes" => t[2] = t[1].clone(),
                _ => {
                    let i = 1 + rng.below(2);
                    t[i] = "0".into();
                }
            }
            lines[k] = t.join(" ");
            true
        }
        "family-swap" => {
            let fams = [
                "linear",
                "power",
                "deadzone",
                "tanh",
                "chua",
                "tunnel",
                "josephson",
                "pwl",
                "bogus",
            ];
            let models: Vec<usize> = body
                .iter()
                .copied()
                .filter(|&k| {
                    lines[k]
                        .trim_start()
                        .to_ascii_lowercase()
                        .starts_with(".model")
                })
                .collect();
            if models.is_empty() {
                return false;
            }
            let k = *rng.pick(&models);
            let mut t: Vec<String> = lines[k].split_whitespace().map(str::to_string).collect();
            if t.len() < 3 {
                return false;
            }
            let f = rng.pick(&fams).to_string();
            // `.model name family(params)` or `.model name family (params)`.
            t[2] = match t[2].find('(') {
                Some(p) => format!("{f}{}", &t[2][p..]),
                None => f,
            };
            lines[k] = t.join(" ");
            true
        }
        "param-delete" => {
            let cands: Vec<usize> = body
                .iter()
                .copied()
                .filter(|&k| lines[k].contains('='))
                .collect();
            if cands.is_empty() {
                return false;
            }
            let k = *rng.pick(&cands);
            let t: Vec<&str> = lines[k].split_whitespace().collect();
            let eq: Vec<usize> = (0..t.len()).filter(|&i| t[i].contains('=')).collect();
            let drop = *rng.pick(&eq);
            let kept: Vec<&str> = t
                .iter()
                .enumerate()
                .filter(|&(i, _)| i != drop)
                .map(|(_, s)| *s)
                .collect();
            lines[k] = kept.join(" ");
            true
        }
        _ => unreachable!("operator {op}"),
    }
}

/// One case: its seed deck, the mutations applied and the command.
struct Case {
    index: usize,
    seed_name: String,
    ops: Vec<&'static str>,
    deck: String,
    command: &'static str,
}

fn make_case(index: usize, master: u64, seeds: &[(String, String)]) -> Case {
    let mut rng = Rng(master ^ (index as u64).wrapping_mul(0xA076_1D64_78BD_642F));
    let (seed_name, text) = rng.pick(seeds);
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let n_ops = 1 + rng.below(3);
    let mut ops = Vec::new();
    for _ in 0..n_ops {
        // A few tries to find an operator that applies.
        for _ in 0..8 {
            let op = *rng.pick(OPS);
            if apply(op, &mut lines, &mut rng) {
                ops.push(op);
                break;
            }
        }
    }
    let command = *rng.pick(&["op", "dc sweep", "tran"]);
    Case {
        index,
        seed_name: seed_name.clone(),
        ops,
        deck: lines.join("\n") + "\n",
        command,
    }
}

// ---------------------------------------------------------------------------
// Running

struct Outcome {
    code: Option<i32>,
    timed_out: bool,
    stdout: String,
    stderr: String,
}

fn run_limited(dir: &Path, args: &[String], limit: Duration) -> Outcome {
    let mut child = std::process::Command::new(BIN)
        .args(args)
        .current_dir(dir)
        .env("NO_COLOR", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run {BIN}: {e}"));
    let reader = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut keep = Vec::new();
            let mut buf = [0u8; 1 << 16];
            while let Ok(k) = r.read(&mut buf) {
                if k == 0 {
                    break;
                }
                if keep.len() < 4 << 20 {
                    keep.extend_from_slice(&buf[..k]);
                }
            }
            String::from_utf8_lossy(&keep).into_owned()
        })
    };
    let to = reader(Box::new(child.stdout.take().unwrap()));
    let te = reader(Box::new(child.stderr.take().unwrap()));
    let start = Instant::now();
    let (code, timed_out) = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break (s.code(), false);
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            break (None, true);
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    Outcome {
        code,
        timed_out,
        stdout: to.join().unwrap(),
        stderr: te.join().unwrap(),
    }
}

/// Two node names of the deck for `dc sweep` (the first element's nodes,
/// else `n1 n2`).
fn sweep_nodes(c: Option<&Circuit>) -> (String, String) {
    match c {
        Some(c) if c.nodes.len() >= 2 => (c.nodes[0].name.clone(), c.nodes[1].name.clone()),
        Some(c) if c.nodes.len() == 1 => (c.nodes[0].name.clone(), "0".into()),
        _ => ("n1".into(), "n2".into()),
    }
}

fn elaborate(text: &str, dir: &Path) -> Option<Circuit> {
    let p = sncircuit_netlist::parse_str("case.cir", text, Some(dir));
    let e = sncircuit_model::elaborate(&p);
    e.circuit
}

/// Checks the `op --json` state against the deck; returns what is wrong.
fn check_op(c: &Circuit, json: &serde_json::Value) -> Result<(), String> {
    let o = &c.options;
    let (reltol, abstol, vntol) = (o.reltol, o.abstol, o.vntol);
    let num = |v: &serde_json::Value, what: &str| -> Result<f64, String> {
        v.as_f64()
            .filter(|x| x.is_finite())
            .ok_or_else(|| format!("{what} is not a finite number: {v}"))
    };
    let mut y: BTreeMap<String, f64> = BTreeMap::new();
    for n in json["nodes"].as_array().ok_or("no nodes array")? {
        let name = n[0].as_str().ok_or("node without a name")?.to_string();
        let v = num(&n[1], &format!("V({name})"))?;
        y.insert(name, v);
    }
    let pot = |t: Term| -> Result<f64, String> {
        match t {
            Term::Ground => Ok(0.0),
            Term::Node(i) => y
                .get(&c.nodes[i].name)
                .copied()
                .ok_or_else(|| format!("node `{}` missing from the JSON", c.nodes[i].name)),
        }
    };
    let edges = json["edges"].as_array().ok_or("no edges array")?;
    if edges.len() != c.edges.len() {
        return Err(format!(
            "{} edges in the JSON, {} in the deck",
            edges.len(),
            c.edges.len()
        ));
    }
    let nn = c.nodes.len();
    let mut sum = vec![0.0f64; nn];
    let mut big = vec![0.0f64; nn];
    let mut add = |t: Term, i: f64| {
        if let Term::Node(k) = t {
            sum[k] += i;
            big[k] = big[k].max(i.abs());
        }
    };
    for (e, j) in c.edges.iter().zip(edges) {
        if j["name"].as_str() != Some(e.name.as_str()) {
            return Err(format!("edge order: {} vs {}", j["name"], e.name));
        }
        let (ya, yb) = (pot(e.a)?, pot(e.b)?);
        let v = ya - yb;
        let tension = num(&j["tension"], &format!("tension of {}", e.name))?;
        let flow = num(&j["flow"], &format!("flow of {}", e.name))?;
        if (tension - v).abs() > reltol * ya.abs().max(yb.abs()) + vntol {
            return Err(format!(
                "edge `{}`: reported tension {tension:e} V, potentials give {v:e} V",
                e.name
            ));
        }
        // The flow is ψ(v) in current, or ψ somewhere in [v − δ, v + δ].
        let tol_i = reltol * flow.abs() + abstol;
        let d = reltol * v.abs() + vntol;
        let f: Vec<f64> = [v - d, v - d / 2.0, v, v + d / 2.0, v + d]
            .iter()
            .map(|&x| e.func.eval(x))
            .collect();
        let lo = f.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = f.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        if !(flow >= lo - tol_i && flow <= hi + tol_i) {
            return Err(format!(
                "edge `{}`: reported flow {flow:e} A, but ψ({v:e} V) = {:e} A (ψ over ±{d:e} V spans [{lo:e}, {hi:e}])",
                e.name, f[2]
            ));
        }
        add(e.a, -flow);
        add(e.b, flow);
    }
    for s in &c.isources {
        // SPICE direction: leaves n+, enters n−.
        add(s.pos, -s.value);
        add(s.neg, s.value);
    }
    let vs = json["voltage_sources"]
        .as_array()
        .ok_or("no voltage_sources")?;
    if vs.len() != c.vsources.len() {
        return Err(format!(
            "{} voltage sources in the JSON, {} in the deck",
            vs.len(),
            c.vsources.len()
        ));
    }
    for (s, j) in c.vsources.iter().zip(vs) {
        let i = num(&j[1], &format!("current of {}", s.name))?;
        // Delivered out of the + terminal into the circuit.
        add(s.pos, i);
        add(s.neg, -i);
        // And the source's own equation.
        let (p, q) = (pot(s.pos)?, pot(s.neg)?);
        if ((p - q) - s.value).abs() > reltol * s.value.abs() + vntol {
            return Err(format!(
                "source `{}`: V(+) − V(−) = {:e} V, its value is {:e} V",
                s.name,
                p - q,
                s.value
            ));
        }
    }
    for k in 0..nn {
        if sum[k].abs() > reltol * big[k] + abstol {
            return Err(format!(
                "KCL at node `{}`: Σ = {:e} A, allowed reltol·max|i| + abstol = {:e} A",
                c.nodes[k].name,
                sum[k],
                reltol * big[k] + abstol
            ));
        }
    }
    Ok(())
}

/// A field of a CSV body (the header, with node names, is skipped) that is
/// not a finite number.
fn non_finite_csv(text: &str) -> Option<String> {
    // `# partial: …` marks a result cut short (docs/output.md), not a value.
    text.lines()
        .skip(1)
        .filter(|l| !l.starts_with('#'))
        .flat_map(|l| l.split(','))
        .find(|w| !w.trim().parse::<f64>().is_ok_and(f64::is_finite))
        .map(str::to_string)
}

/// A `null` in a JSON document (serde_json writes NaN and ±inf as null).
fn non_finite_json(v: &serde_json::Value) -> Option<String> {
    match v {
        serde_json::Value::Null => Some("null".into()),
        serde_json::Value::Array(a) => a.iter().find_map(non_finite_json),
        serde_json::Value::Object(o) => o
            .iter()
            .find_map(|(k, x)| non_finite_json(x).map(|w| format!("{k}: {w}"))),
        _ => None,
    }
}

#[derive(Default)]
struct Tally {
    /// (command, exit code or "killed") → count.
    codes: BTreeMap<(String, String), usize>,
    /// (command, exit code) → the first case that gave it.
    first: BTreeMap<(String, String), usize>,
    /// operator → (cases, exit codes seen).
    ops: BTreeMap<String, BTreeMap<String, usize>>,
    failures: Vec<String>,
    kcl_failures: Vec<String>,
    op_checked: usize,
}

fn run_case(
    case: &Case,
    dir: &Path,
    limit: Duration,
    saved: &Path,
) -> (String, Option<String>, bool) {
    let deck = dir.join("case.cir");
    std::fs::write(&deck, &case.deck).unwrap();
    let circuit = elaborate(&case.deck, dir);
    let out_csv = dir.join("out.csv");
    let _ = std::fs::remove_file(&out_csv);
    let d = s(&deck).to_string();
    let args: Vec<String> = match case.command {
        "op" => vec!["op".into(), d, "--json".into()],
        "dc sweep" => {
            let (p, q) = sweep_nodes(circuit.as_ref());
            [
                "dc",
                "sweep",
                &p,
                &q,
                "-1",
                "1",
                "--points",
                "11",
                "--netlist",
                &d,
            ]
            .iter()
            .map(|x| x.to_string())
            .collect()
        }
        _ => [
            "tran",
            &d,
            "--tstop",
            "1",
            "--tstep",
            "0.05",
            "-o",
            s(&out_csv),
        ]
        .iter()
        .map(|x| x.to_string())
        .collect(),
    };
    let o = run_limited(dir, &args, limit);
    let code = match (o.timed_out, o.code) {
        (true, _) => "killed".to_string(),
        (false, Some(c)) => c.to_string(),
        (false, None) => "signal".to_string(),
    };
    let what = format!(
        "case {} ({}; seed deck `{}`, mutations {:?})",
        case.index, case.command, case.seed_name, case.ops
    );
    let save = || {
        let p = saved.join(format!("case-{}.cir", case.index));
        let _ = std::fs::write(&p, &case.deck);
        p.display().to_string()
    };
    let tail = |t: &str| t.lines().take(6).collect::<Vec<_>>().join("\n    ");
    let mut problem = None;
    let mut kcl = false;
    if o.timed_out {
        problem = Some(format!(
            "{what}: no answer within {limit:?} (hang); deck {}",
            save()
        ));
    } else if o.code.is_none() || o.stderr.contains("panicked") {
        problem = Some(format!(
            "{what}: crashed (exit {code})\n    {}\n    deck {}",
            tail(&o.stderr),
            save()
        ));
    } else if !matches!(o.code, Some(0..=4)) {
        problem = Some(format!(
            "{what}: exit {code} is not a documented code\n    {}\n    deck {}",
            tail(&o.stderr),
            save()
        ));
    } else if matches!(o.code, Some(0) | Some(4)) {
        let bad = match case.command {
            "tran" => non_finite_csv(&std::fs::read_to_string(&out_csv).unwrap_or_default()),
            "dc sweep" => non_finite_csv(&o.stdout),
            _ => serde_json::from_str::<serde_json::Value>(&o.stdout)
                .ok()
                .and_then(|j| non_finite_json(&j)),
        };
        if let Some(w) = bad {
            problem = Some(format!(
                "{what}: exit {code} but the output contains `{w}`; deck {}",
                save()
            ));
        } else if case.command == "op" && o.code == Some(0) {
            match (
                &circuit,
                serde_json::from_str::<serde_json::Value>(&o.stdout),
            ) {
                (Some(c), Ok(j)) => {
                    if let Err(e) = check_op(c, &j) {
                        kcl = true;
                        problem = Some(format!(
                            "{what}: exit 0 but the state is wrong: {e}; deck {}",
                            save()
                        ));
                    }
                }
                (None, _) => {
                    problem = Some(format!(
                        "{what}: exit 0 on a deck the library does not elaborate; deck {}",
                        save()
                    ))
                }
                (_, Err(e)) => {
                    problem = Some(format!("{what}: stdout is not JSON ({e}); deck {}", save()))
                }
            }
        }
    }
    (code, problem, kcl)
}

fn mutation_suite(default_cases: usize, limit: Duration) {
    let cases: usize = std::env::var("SNCIRCUIT_MUTATION_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default_cases);
    let master: u64 = std::env::var("SNCIRCUIT_MUTATION_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(15);
    let seeds = seed_decks();
    let saved = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("mutation-failures");
    std::fs::create_dir_all(&saved).unwrap();
    let tally = Mutex::new(Tally::default());
    let next = std::sync::atomic::AtomicUsize::new(0);
    let start = Instant::now();
    // Two workers: the test machines have two cores.
    std::thread::scope(|sc| {
        for w in 0..2 {
            let (tally, next, seeds, saved) = (&tally, &next, &seeds, &saved);
            sc.spawn(move || {
                let dir = tempfile::tempdir().unwrap();
                let _ = w;
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if i >= cases {
                        break;
                    }
                    let case = make_case(i, master, seeds);
                    let (code, problem, kcl) = run_case(&case, dir.path(), limit, saved);
                    let mut t = tally.lock().unwrap();
                    *t.codes
                        .entry((case.command.to_string(), code.clone()))
                        .or_default() += 1;
                    let f = t
                        .first
                        .entry((case.command.to_string(), code.clone()))
                        .or_insert(i);
                    *f = (*f).min(i);
                    for op in &case.ops {
                        *t.ops
                            .entry(op.to_string())
                            .or_default()
                            .entry(code.clone())
                            .or_default() += 1;
                    }
                    if case.command == "op" && code == "0" {
                        t.op_checked += 1;
                    }
                    if let Some(p) = problem {
                        if kcl {
                            t.kcl_failures.push(p);
                        } else {
                            t.failures.push(p);
                        }
                    }
                }
            });
        }
    });
    let t = tally.into_inner().unwrap();
    eprintln!(
        "mutation: {cases} cases (seed {master}, {} seed decks) in {:.1} s",
        seeds.len(),
        start.elapsed().as_secs_f64()
    );
    for ((cmd, code), n) in &t.codes {
        let first = t.first[&(cmd.clone(), code.clone())];
        eprintln!("  {cmd:>8}  exit {code:>6}: {n} (first: case {first})");
    }
    for (op, codes) in &t.ops {
        let total: usize = codes.values().sum();
        let detail: Vec<String> = codes.iter().map(|(c, n)| format!("{c}:{n}")).collect();
        eprintln!("  {op:<18} {total:>6} cases  exits {}", detail.join(" "));
    }
    eprintln!(
        "  op exit 0 states checked: {}, wrong: {}",
        t.op_checked,
        t.kcl_failures.len()
    );
    let mut all = t.failures;
    all.extend(t.kcl_failures);
    assert!(
        all.is_empty(),
        "{} of {cases} mutation cases failed:\n{}",
        all.len(),
        all.join("\n")
    );
}

/// 10³ cases: about a minute on two cores in the test profile.
#[test]
fn mutated_decks_never_panic_hang_or_lie() {
    mutation_suite(1_000, Duration::from_secs(30));
}

/// 10⁵ cases (hours): `cargo test --test mutation -- --ignored`.
#[test]
#[ignore = "10^5 cases take hours; run with --ignored"]
fn mutated_decks_never_panic_hang_or_lie_1e5() {
    mutation_suite(100_000, Duration::from_secs(60));
}

/// The mutation operators themselves: every one applies to the bundled
/// section V deck and changes it, deterministically.
#[test]
fn mutation_operators_change_the_deck() {
    let text = std::fs::read_to_string(paper("sec5.cir")).unwrap();
    for op in OPS {
        let mut changed = false;
        for seed in 0..20 {
            let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
            let mut rng = Rng(seed);
            if apply(op, &mut lines, &mut rng) {
                let out = lines.join("\n") + "\n";
                let mut again: Vec<String> = text.lines().map(str::to_string).collect();
                apply(op, &mut again, &mut Rng(seed));
                assert_eq!(out, again.join("\n") + "\n", "{op} is not deterministic");
                changed |= out != text;
            }
        }
        // family-swap needs a .model card (sec5 has one).
        assert!(changed, "operator {op} never changed the deck");
    }
    assert_eq!(
        numbers("R1 n1 n2 fte w=3 alpha=0.4 1k -2e-3"),
        vec![(15, 16), (23, 26), (27, 29), (30, 35)]
    );
}
