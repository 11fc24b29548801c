//! End-to-end tests of the `sncircuit` command line: help and exit codes,
//! `check`, `op`, `gen` and atomic output files. The sweeps are in
//! `tests/dc_sweep.rs`, the transients in `tests/tran.rs` and the ngspice
//! acceptance of exported decks in `tests/ngspice_export.rs`.
//!
//! Exit codes (README): 0 ok, 1 usage, 2 input error, 3 did not converge,
//! 4 diverged.

mod common;

use common::*;
use std::collections::BTreeSet;
use std::path::Path;
use std::process::Stdio;

// ---------------------------------------------------------------------------
// Help

/// Every subcommand whose `--help` must have an `Example` section.
const SUBCOMMANDS: &[&[&str]] = &[
    &["check"],
    &["gen"],
    &["export"],
    &["op"],
    &["dc"],
    &["dc", "sweep"],
    &["tran"],
];

/// The nested subcommands of `gen`.
const GEN_SUBCOMMANDS: &[&[&str]] = &[
    &["gen", "paper-example1"],
    &["gen", "paper-cocontent"],
    &["gen", "paper-sec5"],
    &["gen", "random"],
    &["gen", "grid"],
];

/// The lines of the `Example:`/`Examples:` section of a help text, trimmed,
/// or `None` if there is no such section.
fn example_lines(help: &str) -> Option<Vec<String>> {
    let mut lines = help.lines();
    lines.find(|l| {
        let t = l.trim();
        t == "Example:" || t == "Examples:"
    })?;
    Some(
        lines
            .take_while(|l| !l.trim().is_empty())
            .map(|l| l.trim().to_string())
            .collect(),
    )
}

/// Checks one `--help` output: exit 0, an Example section, and in it only
/// command lines, at least one of which runs this very subcommand.
#[track_caller]
fn check_help(sub: &[&str]) -> Vec<String> {
    let mut args: Vec<&str> = sub.to_vec();
    args.push("--help");
    let r = run(&args);
    r.ok();
    let name = sub.join(" ");
    let ex = example_lines(&r.stdout).unwrap_or_else(|| {
        panic!(
            "`sncircuit {name} --help` has no Example section:\n{}",
            r.stdout
        )
    });
    assert!(
        !ex.is_empty(),
        "`sncircuit {name} --help`: empty Example section"
    );
    for l in &ex {
        assert!(
            l.starts_with("sncircuit ") || l.starts_with("ngspice "),
            "`sncircuit {name} --help`: Example line {l:?} is not a command line"
        );
    }
    let prefix = format!("sncircuit {name} ");
    assert!(
        ex.iter().any(|l| l.starts_with(&prefix)),
        "`sncircuit {name} --help`: no example runs `{}`: {ex:?}",
        prefix.trim_end()
    );
    ex
}

#[test]
fn help_of_every_subcommand_exits_0_with_examples() {
    let top = run(&["--help"]);
    top.ok();
    let ex = example_lines(&top.stdout).expect("top-level --help has an Examples section");
    assert!(ex.iter().all(|l| l.starts_with("sncircuit ")), "{ex:?}");
    assert!(
        top.stdout
            .contains("Exit codes: 0 ok, 1 usage, 2 input error"),
        "{}",
        top.stdout
    );
    for sub in SUBCOMMANDS {
        check_help(sub);
        // `-h` is the short form and also exits 0.
        let mut args = sub.to_vec();
        args.push("-h");
        run(&args).ok();
    }
}

#[test]
fn help_of_gen_subcommands_has_examples() {
    for sub in GEN_SUBCOMMANDS {
        check_help(sub);
    }
}

/// A scratch directory laid out like the repository for the help examples:
/// `netlists/paper/*.cir`, plus the `net.cir` (section V with the edge e14)
/// and `net-with-dot-dc.cir` they mention.
fn example_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let paper_dir = dir.path().join("netlists").join("paper");
    std::fs::create_dir_all(&paper_dir).unwrap();
    for p in paper_netlists() {
        std::fs::copy(&p, paper_dir.join(p.file_name().unwrap())).unwrap();
    }
    for f in ["net.cir", "net-with-dot-dc.cir"] {
        std::fs::copy(fixture(f), dir.path().join(f)).unwrap();
    }
    dir
}

/// Runs one help example like a shell would (`> FILE` is opened before the
/// program starts), in `dir`. Returns the exit code and stderr.
fn run_example(dir: &Path, line: &str) -> (i32, String) {
    let words = example_words(line);
    assert_eq!(words[0], "sncircuit");
    let (args, redirect) = match words.iter().position(|w| *w == ">") {
        Some(k) => (&words[1..k], Some(words[k + 1])),
        None => (&words[1..], None),
    };
    let mut cmd = command_in(dir, args);
    match redirect {
        Some(f) => cmd.stdout(std::fs::File::create(dir.join(f)).unwrap()),
        None => cmd.stdout(Stdio::null()),
    };
    let out = cmd.stderr(Stdio::piped()).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The words of an example command line, without a trailing `# comment`.
fn example_words(line: &str) -> Vec<&str> {
    line.split_whitespace()
        .take_while(|w| !w.starts_with('#'))
        .collect()
}

/// The help examples, deduplicated, in the order they appear.
fn all_examples() -> Vec<String> {
    let mut seen = BTreeSet::new();
    let mut v = Vec::new();
    let top = run(&["--help"]);
    let mut all = example_lines(&top.stdout).unwrap_or_default();
    for sub in SUBCOMMANDS {
        let mut args = sub.to_vec();
        args.push("--help");
        all.extend(example_lines(&run(&args).stdout).unwrap_or_default());
    }
    for l in all {
        if l.starts_with("sncircuit ") && seen.insert(l.clone()) {
            v.push(l);
        }
    }
    v
}

/// The help examples are real command lines: each one runs and exits 0 on
/// the files it names, and the files it writes with `-o`/`>` exist.
#[test]
fn help_examples_run() {
    let dir = example_dir();
    let examples = all_examples();
    assert!(examples.len() >= 10, "{examples:?}");
    for line in &examples {
        if line.contains("--without e14") {
            continue; // help_example_without_e14_runs
        }
        let (code, stderr) = run_example(dir.path(), line);
        assert_eq!(code, 0, "help example `{line}` exited {code}:\n{stderr}");
        let words = example_words(line);
        for w in words.windows(2) {
            if w[0] == "-o" || w[0] == ">" {
                let f = dir.path().join(w[1]);
                let len = std::fs::metadata(&f)
                    .unwrap_or_else(|_| panic!("`{line}` did not write {}", w[1]))
                    .len();
                assert!(len > 0, "`{line}` wrote an empty {}", w[1]);
            }
        }
        if let Some(k) = words.iter().position(|w| *w == "--emit-model") {
            let name = words[k + 1];
            let model = std::fs::read_to_string(dir.path().join(format!("{name}.model")))
                .unwrap_or_else(|_| panic!("`{line}` did not write {name}.model"));
            assert!(
                model.contains(&format!(".model {name} pwl")),
                "`{line}`: {name}.model is not a pwl model card:\n{model}"
            );
        }
    }
    assert!(temp_files(dir.path()).is_empty());
}

/// `sncircuit dc sweep --help` shows `--without e14`, but edge names always
/// start with their element letter (R or B; E is not an edge), so no netlist
/// has an edge `e14` and the example fails with "no edge named `e14` (did
/// you mean `re14`?)".
#[test]
fn help_example_without_e14_runs() {
    let dir = example_dir();
    let r = run(&["dc", "sweep", "--help"]);
    for line in example_lines(&r.stdout).unwrap() {
        if line.starts_with("sncircuit ") {
            let (code, stderr) = run_example(dir.path(), &line);
            assert_eq!(code, 0, "help example `{line}` exited {code}:\n{stderr}");
        }
    }
}

// ---------------------------------------------------------------------------
// Exit codes

#[test]
fn usage_errors_exit_1() {
    let sec5 = paper("sec5.cir");
    let sec5 = s(&sec5);
    let cases: &[&[&str]] = &[
        &["--bogus"],
        &["frobnicate"],
        &["check", "--bogus", sec5],
        &["op", "--frobnicate", sec5],
        &["tran", sec5, "--nope"],
        &["export", "--ngspice", "--bogus", sec5],
        &["dc", "sweep", "v1", "v4", "-1", "1", "--bogus"],
        &["gen", "random", "--nodes", "10", "--bogus"],
        &["gen", "paper-sec5", "--bogus"],
    ];
    for args in cases {
        let r = run(args);
        r.code(1);
        assert!(
            r.stderr.contains("unexpected argument") || r.stderr.contains("unrecognized"),
            "`sncircuit {}`: {}",
            args.join(" "),
            r.stderr
        );
        assert!(r.stdout.is_empty(), "{}", r.stdout);
    }
    // Missing arguments and subcommands are usage errors too.
    for args in [
        &[][..],
        &["check"][..],
        &["dc"][..],
        &["dc", "sweep", "v1", "v4"][..],
        &["export", "netlists/paper/sec5.cir"][..],
        &["op", "--reltol", "2", sec5][..],
        &["tran", sec5, "--steady", "-1"][..],
        &["tran", sec5, "--ic", "v1"][..],
        &["export", "--ngspice", "--linearize", "0", sec5][..],
    ] {
        run(args).code(1);
    }
}

#[test]
fn malformed_netlist_exits_2_with_location_and_help() {
    let f = fixture("malformed.cir");
    for cmd in [
        &["check"][..],
        &["op"][..],
        &["tran"][..],
        &["export", "--ngspice"][..],
        &["dc", "sweep", "a", "b", "-1", "1"][..],
    ] {
        let mut args = cmd.to_vec();
        args.push(s(&f));
        let r = run(&args);
        r.code(2);
        // `file:line:col: error[CODE]: …` for `R1 a b 1k5` on line 3.
        r.stderr_has(&format!("{}:3:8: error[E0103]", f.display()));
        r.stderr_has("1k5");
        assert!(
            r.stderr.lines().any(|l| l.to_lowercase().contains("help:")),
            "no help line:\n{}",
            r.stderr
        );
        r.stderr_has("nothing was run");
        assert!(r.stdout.is_empty(), "{}", r.stdout);
    }
}

#[test]
fn missing_netlist_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no-such-netlist.cir");
    let m = s(&missing);
    for args in [
        &["check", m][..],
        &["op", m][..],
        &["tran", m][..],
        &["dc", m][..],
        &["export", "--ngspice", m][..],
        &["dc", "sweep", "v1", "v4", "-1", "1", m][..],
        &["dc", "sweep", "v1", "v4", "-1", "1", "--netlist", m][..],
    ] {
        let r = run(args);
        r.code(2);
        r.stderr_has("no-such-netlist.cir");
        r.stderr_has("cannot read");
    }
}

#[test]
fn no_dc_solution_exits_3() {
    let f = fixture("floating-injection.cir");
    let r = run(&["op", s(&f)]);
    r.code(3);
    r.stderr_has("no DC path to ground");
    r.stderr_has("1e0 A");
    assert!(r.stdout.is_empty(), "{}", r.stdout);
    // The transient starts from the operating point when there is no .ic.
    run(&["tran", s(&f), "--tstop", "1"]).code(3);
    // Algorithm 1 on the same component has no solution either.
    run(&["dc", "sweep", "a", "b", "-1", "1", s(&f)]).code(3);
    // With an initial state there is nothing to solve at DC: the transient runs.
    run(&["-q", "tran", s(&f), "--tstop", "1", "--ic", "a=0"]).ok();
}

/// tests/fixtures/no-dc-solution-cancelling.cir: the conductances at node a
/// cancel (−1 S to ground, +1 S to the 1 V node b), so KCL at a reads
/// −1 A = 0 for every V(a) and there is no operating point: exit 3, not a
/// runaway iterate (at commit 5c59e27 `op` exited 0 with V(a) = 1.0007e15 V
/// and a 1 A KCL residual, or V(a) = 1e300 V and residual "0" with
/// `--gmin 0`, where 1e300 − 1 rounds to 1e300).
#[test]
fn cancelling_conductances_have_no_dc_solution() {
    let f = fixture("no-dc-solution-cancelling.cir");
    for extra in [&[][..], &["--gmin", "0"][..]] {
        let mut args = vec!["op", s(&f)];
        args.extend_from_slice(extra);
        let r = run(&args);
        r.code(3);
        assert!(r.stdout.is_empty(), "{}", r.stdout);
    }
}

#[test]
fn warnings_do_not_change_the_exit_code() {
    let f = fixture("warnings.cir");
    let r = run(&["check", s(&f)]);
    r.ok();
    r.stderr_has("warning[W0202]");
    r.stderr_has("node `b` has no edge");
    let q = run(&["-q", "check", s(&f)]);
    q.ok();
    assert!(!q.stderr.contains("W0202"), "{}", q.stderr);
    let j = run(&["check", "--json", s(&f)]);
    j.ok();
    let v = j.json();
    let w = v["warnings"].as_array().unwrap();
    assert_eq!(w.len(), 1, "{v:#}");
    assert_eq!(w[0]["code"], "W0202");
    assert!(w[0]["location"]
        .as_str()
        .unwrap()
        .ends_with("warnings.cir:3:4"));
}

// ---------------------------------------------------------------------------
// check

fn count(v: &serde_json::Value, key: &str, name: &str) -> u64 {
    v[key][name].as_u64().unwrap_or(0)
}

#[test]
fn check_every_paper_netlist() {
    for p in paper_netlists() {
        let r = run(&["check", s(&p)]);
        r.ok();
        assert!(r.stderr.is_empty(), "{}: {}", p.display(), r.stderr);
        assert!(r.stdout.starts_with(&format!("{}: ", p.display())));
        assert!(r.stdout.contains("warnings    0"), "{}", r.stdout);

        let v = run(&["check", "--json", s(&p)]).json();
        let nodes = v["nodes"].as_u64().unwrap();
        let edges = v["edges"].as_u64().unwrap();
        assert_eq!(v["node_names"].as_array().unwrap().len() as u64, nodes);
        assert_eq!(v["edge_list"].as_array().unwrap().len() as u64, edges);
        let fam: u64 = v["families"]
            .as_object()
            .unwrap()
            .values()
            .map(|x| x.as_u64().unwrap())
            .sum();
        let sig: u64 = v["signs"]
            .as_object()
            .unwrap()
            .values()
            .map(|x| x.as_u64().unwrap())
            .sum();
        assert_eq!(fam, edges, "{}", p.display());
        assert_eq!(sig, edges, "{}", p.display());
        assert!(v["warnings"].as_array().unwrap().is_empty());
        assert_eq!(v["capacitance_total"].as_f64().unwrap(), nodes as f64);

        let name = p.file_name().unwrap().to_str().unwrap();
        match name {
            "sec5.cir" => {
                assert_eq!((nodes, edges), (11, 13));
                assert_eq!(count(&v, "families", "power"), 13);
                assert_eq!(count(&v, "signs", "strictly positive"), 13);
                assert_eq!(v["initial_conditions"], 11);
                assert_eq!(v["analyses"][0], ".tran tstep=0.01 tstop=40");
                let comps = v["components"].as_array().unwrap();
                assert_eq!(comps.len(), 1);
                assert_eq!(comps[0]["grounded"], false);
                for e in v["edge_list"].as_array().unwrap() {
                    assert_eq!(e["family"], "power");
                    assert_eq!(e["monotone"], true);
                    assert_eq!(e["odd"], true);
                }
                assert_eq!(v["edge_list"][0]["function"], "power(w=3 alpha=0.4)");
            }
            "example1.cir" | "example1-deadzone.cir" => {
                assert_eq!((nodes, edges), (6, 9));
                let dz = if name == "example1.cir" { 4 } else { 5 };
                assert_eq!(count(&v, "families", "deadzone"), dz);
                assert_eq!(count(&v, "families", "linear"), 9 - dz);
                assert_eq!(count(&v, "signs", "positive"), dz);
                assert_eq!(count(&v, "signs", "strictly positive"), 9 - dz);
                assert_eq!(v["initial_conditions"], 6);
            }
            "cocontent.cir" => {
                assert_eq!((nodes, edges), (3, 2));
                let vs = &v["voltage_sources"][0];
                assert_eq!(vs["name"], "ve3");
                assert_eq!((&vs["pos"], &vs["neg"]), (&"v1".into(), &"v3".into()));
                assert_eq!(vs["value"].as_f64(), Some(3.0));
                assert_eq!(v["analyses"][0], ".op");
            }
            // A netlist added later only has to pass the generic checks.
            _ => {}
        }
    }
    let names: BTreeSet<String> = paper_netlists()
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    for f in [
        "sec5.cir",
        "example1.cir",
        "example1-deadzone.cir",
        "cocontent.cir",
    ] {
        assert!(names.contains(f), "netlists/paper/{f} is missing");
    }
}

// ---------------------------------------------------------------------------
// op

#[test]
fn op_cocontent_text() {
    let r = run(&["op", "netlists/paper/cocontent.cir"]);
    r.ok();
    // Edge rows: name, tension, flow, cocontent.
    let row = |name: &str| -> Vec<f64> {
        let l = r
            .stdout
            .lines()
            .find(|l| l.split_whitespace().next() == Some(name))
            .unwrap_or_else(|| panic!("no row for {name}:\n{}", r.stdout));
        l.split_whitespace()
            .skip(1)
            .map(|x| x.parse().unwrap())
            .collect()
    };
    let e1 = row("re1");
    let e2 = row("re2");
    assert_eq!(e1.len(), 3, "{e1:?}");
    approx::assert_relative_eq!(e1[0], 2.0, max_relative = 1e-9);
    approx::assert_relative_eq!(e1[1], 1.0, max_relative = 1e-9);
    approx::assert_relative_eq!(e1[2], 1.0, max_relative = 1e-9);
    approx::assert_relative_eq!(e2[0], 1.0, max_relative = 1e-9);
    approx::assert_relative_eq!(e2[1], 1.0, max_relative = 1e-9);
    approx::assert_relative_eq!(e2[2], 0.5, max_relative = 1e-9);
    let total: f64 = r
        .stdout
        .lines()
        .find_map(|l| l.strip_prefix("total cocontent "))
        .expect("a total cocontent line")
        .trim()
        .parse()
        .unwrap();
    approx::assert_relative_eq!(total, 1.5, max_relative = 1e-9);
    // The source delivers the 1 A that flows through both edges.
    let src = row("ve3");
    approx::assert_relative_eq!(src[0], 1.0, max_relative = 1e-9);
}

#[test]
fn op_cocontent_json() {
    let v = run(&["op", "--json", "netlists/paper/cocontent.cir"]).json();
    let edges = v["edges"].as_array().unwrap();
    assert_eq!(edges.len(), 2);
    let expect = [("re1", 2.0, 1.0, 1.0), ("re2", 1.0, 1.0, 0.5)];
    for (e, (name, t, f, g)) in edges.iter().zip(expect) {
        assert_eq!(e["name"], name);
        approx::assert_relative_eq!(e["tension"].as_f64().unwrap(), t, max_relative = 1e-9);
        approx::assert_relative_eq!(e["flow"].as_f64().unwrap(), f, max_relative = 1e-9);
        approx::assert_relative_eq!(e["cocontent"].as_f64().unwrap(), g, max_relative = 1e-9);
    }
    let sol = &v["solution"];
    approx::assert_relative_eq!(sol["cocontent"].as_f64().unwrap(), 1.5, max_relative = 1e-9);
    let pot: Vec<f64> = sol["potentials"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    approx::assert_relative_eq!(pot[0] - pot[2], 3.0, max_relative = 1e-12);
    approx::assert_relative_eq!(pot[0] - pot[1], 2.0, max_relative = 1e-12);
    // Named node list agrees with the solution vector.
    for (k, n) in v["nodes"].as_array().unwrap().iter().enumerate() {
        assert_eq!(n[0], format!("v{}", k + 1));
        assert_eq!(n[1].as_f64().unwrap(), pot[k]);
    }
    assert_eq!(v["voltage_sources"][0][0], "ve3");
    approx::assert_relative_eq!(
        v["voltage_sources"][0][1].as_f64().unwrap(),
        1.0,
        max_relative = 1e-9
    );
}

// ---------------------------------------------------------------------------
// gen

#[test]
fn gen_paper_decks_match_the_bundled_files() {
    let cases: &[(&[&str], &str)] = &[
        (&["gen", "paper-sec5"], "sec5.cir"),
        (&["gen", "paper-example1"], "example1.cir"),
        (
            &["gen", "paper-example1", "--e1-deadzone"],
            "example1-deadzone.cir",
        ),
        (&["gen", "paper-cocontent"], "cocontent.cir"),
    ];
    let dir = tempfile::tempdir().unwrap();
    for (args, file) in cases {
        let want = std::fs::read(paper(file)).unwrap();
        let out = command_in(&repo(), args).output().unwrap();
        assert!(out.status.success(), "{args:?}");
        assert!(
            out.stdout == want,
            "`sncircuit {}` differs from netlists/paper/{file}:\n{}",
            args.join(" "),
            String::from_utf8_lossy(&out.stdout)
        );
        // -o writes the same bytes.
        let f = dir.path().join(file);
        let mut a = args.to_vec();
        a.extend(["-o", s(&f)]);
        run(&a).ok();
        assert!(std::fs::read(&f).unwrap() == want, "-o {file}");
    }
}

fn gen_bytes(args: &[&str]) -> Vec<u8> {
    let out = command_in(&repo(), args).output().unwrap();
    assert!(
        out.status.success(),
        "`sncircuit {}`: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

#[test]
fn gen_random_is_deterministic_and_checks() {
    let args = [
        "gen",
        "random",
        "--nodes",
        "1000",
        "--avg-degree",
        "3",
        "--seed",
        "5",
    ];
    let a = gen_bytes(&args);
    let b = gen_bytes(&args);
    assert!(a == b, "same seed, different decks");
    let c = gen_bytes(&[
        "gen",
        "random",
        "--nodes",
        "1000",
        "--avg-degree",
        "3",
        "--seed",
        "6",
    ]);
    assert!(a != c, "seeds 5 and 6 give the same deck");

    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("r5.cir");
    let mut with_o = args.to_vec();
    with_o.extend(["-o", s(&f)]);
    run(&with_o).ok();
    assert!(std::fs::read(&f).unwrap() == a, "-o differs from stdout");

    let v = run(&["check", "--json", s(&f)]).json();
    assert_eq!(v["nodes"], 1000);
    assert_eq!(v["edges"], 1500);
    assert_eq!(count(&v, "families", "power"), 1500);
    // Connected: one component.
    assert_eq!(v["components"].as_array().unwrap().len(), 1);
    assert_eq!(v["initial_conditions"], 1000);
    assert!(v["warnings"].as_array().unwrap().is_empty());
}

#[test]
fn gen_random_options_are_honoured() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("mixed.cir");
    run(&[
        "gen",
        "random",
        "--nodes",
        "300",
        "--avg-degree",
        "4",
        "--seed",
        "2",
        "--families",
        "linear,deadzone",
        "--negative-fraction",
        "0.5",
        "--sources",
        "2",
        "--no-ic",
        "-o",
        s(&f),
    ])
    .ok();
    let v = run(&["check", "--json", s(&f)]).json();
    assert_eq!(v["nodes"], 300);
    assert_eq!(v["edges"], 600);
    let fams: BTreeSet<&str> = v["families"]
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    assert_eq!(fams, BTreeSet::from(["deadzone", "linear"]));
    let negative = count(&v, "signs", "strictly negative") + count(&v, "signs", "negative");
    assert!(
        (150..=450).contains(&negative),
        "{negative} negative edges of 600 with --negative-fraction 0.5"
    );
    assert_eq!(v["voltage_sources"].as_array().unwrap().len(), 2);
    assert_eq!(v["initial_conditions"], 0);
    assert!(v["analyses"].as_array().unwrap().is_empty(), "{v:#}");
}

#[test]
fn gen_grid_counts() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("grid.cir");
    run(&["gen", "grid", "--rows", "10", "--cols", "12", "-o", s(&f)]).ok();
    let v = run(&["check", "--json", s(&f)]).json();
    assert_eq!(v["nodes"], 120);
    assert_eq!(v["edges"], 10 * 11 + 9 * 12);
    assert_eq!(v["components"].as_array().unwrap().len(), 1);
    let a = gen_bytes(&["gen", "grid", "--rows", "10", "--cols", "12"]);
    assert!(std::fs::read(&f).unwrap() == a, "-o differs from stdout");
}

#[test]
fn gen_bad_arguments_exit_1() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("never.cir");
    let o = s(&out);
    for args in [
        &["gen"][..],
        &["gen", "nonsense"][..],
        &["gen", "random"][..],
        &["gen", "random", "--nodes", "0"][..],
        &["gen", "random", "--nodes", "abc"][..],
        &["gen", "random", "--nodes", "10", "--avg-degree", "-1"][..],
        &["gen", "random", "--nodes", "10", "--families", "bogus"][..],
        &[
            "gen",
            "random",
            "--nodes",
            "10",
            "--negative-fraction",
            "1.5",
        ][..],
        &["gen", "grid", "--rows", "3"][..],
        &["gen", "grid", "--rows", "0", "--cols", "3"][..],
        &[
            "gen",
            "grid",
            "--rows",
            "3",
            "--cols",
            "3",
            "--families",
            "",
        ][..],
    ] {
        let mut a = args.to_vec();
        a.extend(["-o", o]);
        let r = run(&a);
        r.code(1);
        assert!(!r.stderr.is_empty(), "`sncircuit {}`", a.join(" "));
        assert!(!out.exists(), "`sncircuit {}` wrote a file", a.join(" "));
    }
    assert!(listing(dir.path()).is_empty());
}

/// Whatever `gen` writes, `check` accepts (or `gen` refuses the request
/// with exit 1). A single node has no edge, so its `.ic` card names a node
/// nothing creates (E0216), and without `.ic` the deck has no node at all
/// (E0227): at commit 5c59e27 `gen` wrote such decks and exited 0.
#[test]
fn gen_tiny_graphs_write_valid_decks() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("tiny.cir");
    for args in [
        &["gen", "random", "--nodes", "1"][..],
        &["gen", "random", "--nodes", "1", "--no-ic"][..],
        &["gen", "grid", "--rows", "1", "--cols", "1"][..],
    ] {
        let mut a = args.to_vec();
        a.extend(["-o", s(&f)]);
        let g = run(&a);
        if g.code == 1 {
            assert!(!f.exists());
            continue;
        }
        g.ok();
        let c = run(&["check", s(&f)]);
        assert_eq!(
            c.code,
            0,
            "`sncircuit {}` wrote a deck that check rejects:\n{}",
            a.join(" "),
            c.stderr
        );
    }
}

/// `--sources N` puts N DC sources "from random nodes to ground"; two on
/// the same node form a loop of voltage sources and the deck has no
/// operating point (exit 2). At commit 5c59e27, seed 3 put two of the ten
/// on n67.
#[test]
fn gen_sources_go_to_distinct_nodes() {
    let dir = tempfile::tempdir().unwrap();
    for seed in 1..=8 {
        let f = dir.path().join(format!("src{seed}.cir"));
        let seed = seed.to_string();
        run(&[
            "gen",
            "random",
            "--nodes",
            "100",
            "--sources",
            "10",
            "--seed",
            &seed,
            "--no-ic",
            "-o",
            s(&f),
        ])
        .ok();
        let v = run(&["check", "--json", s(&f)]).json();
        let pos: Vec<&str> = v["voltage_sources"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x["pos"].as_str().unwrap())
            .collect();
        let distinct: BTreeSet<&str> = pos.iter().copied().collect();
        assert_eq!(distinct.len(), pos.len(), "seed {seed}: sources on {pos:?}");
        // Strictly positive edges, every component grounded: one solution.
        run(&["-q", "op", s(&f)]).ok();
    }
}

/// Run with `cargo test --test cli -- --ignored`: a 10⁶-node deck in < 10 s.
#[test]
#[ignore = "slow: writes a ~90 MB deck; run with --ignored"]
fn gen_random_million_nodes_is_fast() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("big.cir");
    let t = std::time::Instant::now();
    run(&[
        "gen",
        "random",
        "--nodes",
        "1000000",
        "--avg-degree",
        "3",
        "--seed",
        "1",
        "-o",
        s(&f),
    ])
    .ok();
    let took = t.elapsed();
    assert!(took.as_secs_f64() < 10.0, "took {took:?}");
    let text = std::fs::read_to_string(&f).unwrap();
    assert!(
        text.starts_with("random graph: 1000000 nodes"),
        "{}",
        &text[..80]
    );
    let edges = text.lines().filter(|l| l.starts_with('R')).count();
    assert_eq!(edges, 1_500_000);
    assert!(text.trim_end().ends_with(".end"));
    assert!(temp_files(dir.path()).is_empty());
}

// ---------------------------------------------------------------------------
// Output files are never half-written

#[test]
fn output_into_a_missing_directory_exits_2_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("missing-dir").join("out.csv");
    let o = s(&out);
    let sec5 = paper("sec5.cir");
    let neg = fixture("negative-edge.cir");
    for args in [
        &["tran", s(&sec5), "--tstop", "1", "-o", o][..],
        // The diverging transient, whose partial results would be written.
        &["tran", s(&neg), "-o", o][..],
        &["dc", "sweep", "v1", "v4", "-1", "1", "-o", o][..],
        &[
            "dc",
            "sweep",
            "v1",
            "v4",
            "-1",
            "1",
            "--emit-model",
            "fe",
            "--model-file",
            o,
        ][..],
        &["export", "--ngspice", s(&sec5), "-o", o][..],
        &["gen", "paper-sec5", "-o", o][..],
        &["gen", "random", "--nodes", "50", "-o", o][..],
        &["gen", "grid", "--rows", "5", "--cols", "5", "-o", o][..],
    ] {
        let r = run_in(dir.path(), args);
        r.code(2);
        r.stderr_has("cannot write");
        assert!(!out.exists());
        assert!(
            listing(dir.path()).is_empty(),
            "`sncircuit {}` left {:?}",
            args.join(" "),
            listing(dir.path())
        );
    }
}

#[test]
fn output_onto_a_directory_exits_2_without_temporary_files() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("a-directory");
    std::fs::create_dir(&target).unwrap();
    let sec5 = paper("sec5.cir");
    for args in [
        &["-q", "tran", s(&sec5), "--tstop", "1", "-o", s(&target)][..],
        &["gen", "random", "--nodes", "50", "-o", s(&target)][..],
    ] {
        run_in(dir.path(), args).code(2);
        assert_eq!(listing(dir.path()), vec!["a-directory".to_string()]);
        assert!(listing(&target).is_empty());
    }
}

#[test]
fn failed_runs_leave_no_output_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let inj = fixture("floating-injection.cir");
    let fold = fixture("tunnel-fold.cir");
    // Exit 3 from the operating point before the transient: no -o file.
    run_in(d, &["tran", s(&inj), "--tstop", "1", "-o", "out.csv"]).code(3);
    run_in(
        d,
        &["dc", "sweep", "a", "b", "-1", "1", s(&inj), "-o", "sw.csv"],
    )
    .code(3);
    // A folding sweep cannot be a pwl model: exit 3, neither CSV nor model.
    let r = run_in(
        d,
        &[
            "dc",
            "sweep",
            "p",
            "q",
            "0",
            "2",
            s(&fold),
            "--points",
            "101",
            "-o",
            "fold.csv",
            "--emit-model",
            "fm",
        ],
    );
    r.code(3);
    r.stderr_has("folds");
    assert!(listing(d).is_empty(), "left {:?}", listing(d));

    // An existing output file is kept as it was when a run fails.
    std::fs::write(d.join("out.csv"), "previous results\n").unwrap();
    run_in(d, &["tran", s(&inj), "--tstop", "1", "-o", "out.csv"]).code(3);
    run_in(d, &["-q", "tran", "missing.cir", "-o", "out.csv"]).code(2);
    run_in(
        d,
        &[
            "tran",
            s(&inj),
            "--tstop",
            "1",
            "--ic",
            "zz=1",
            "-o",
            "out.csv",
        ],
    )
    .code(2);
    assert_eq!(
        std::fs::read_to_string(d.join("out.csv")).unwrap(),
        "previous results\n"
    );
    assert_eq!(listing(d), vec!["out.csv".to_string()]);
    assert!(temp_files(d).is_empty());
}

/// Outputs to something that is not a regular file are written in place: a
/// rename over a FIFO (or, as root, over `/dev/null`) would replace the node
/// with a regular file. A FIFO stands in for the device here, so a regression
/// cannot break the machine's `/dev/null`. Symlinks survive too: their target
/// is replaced, including a dangling link's.
#[test]
#[cfg(unix)]
fn outputs_to_fifos_and_symlinks_keep_the_node() {
    use std::os::unix::fs::FileTypeExt;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let fifo = d.join("pipe");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status();
    if made.map(|s| s.success()).unwrap_or(false) {
        let f2 = fifo.clone();
        let reader = std::thread::spawn(move || std::fs::read_to_string(f2).unwrap());
        run_in(d, &["gen", "paper-sec5", "-o", "pipe"]).ok();
        let text = reader.join().unwrap();
        assert!(text.contains("finite-time"), "{text}");
        let ft = std::fs::symlink_metadata(&fifo).unwrap().file_type();
        assert!(ft.is_fifo(), "the FIFO was replaced by {ft:?}");
        // The streamed writer of `gen random` takes the same path.
        let f2 = fifo.clone();
        let reader = std::thread::spawn(move || std::fs::read_to_string(f2).unwrap());
        run_in(d, &["gen", "random", "--nodes", "50", "-o", "pipe"]).ok();
        assert!(reader.join().unwrap().contains(".end"));
        assert!(std::fs::symlink_metadata(&fifo)
            .unwrap()
            .file_type()
            .is_fifo());
    } else {
        eprintln!("skipping the FIFO half: mkfifo is not available");
    }

    std::fs::write(d.join("real.cir"), "old\n").unwrap();
    std::os::unix::fs::symlink("real.cir", d.join("link.cir")).unwrap();
    std::os::unix::fs::symlink("new.cir", d.join("dangling.cir")).unwrap();
    run_in(d, &["gen", "paper-sec5", "-o", "link.cir"]).ok();
    run_in(d, &["gen", "paper-cocontent", "-o", "dangling.cir"]).ok();
    for (link, target) in [("link.cir", "real.cir"), ("dangling.cir", "new.cir")] {
        let m = std::fs::symlink_metadata(d.join(link)).unwrap();
        assert!(m.file_type().is_symlink(), "{link} was replaced");
        assert_eq!(std::fs::read_link(d.join(link)).unwrap(), Path::new(target));
        let text = std::fs::read_to_string(d.join(target)).unwrap();
        assert!(text.contains(".end"), "{target}: {text}");
    }
    assert!(temp_files(d).is_empty());
    // A directory is refused with exit 2, not renamed over.
    run_in(d, &["gen", "paper-sec5", "-o", "."])
        .code(2)
        .stderr_has("directory");
}
