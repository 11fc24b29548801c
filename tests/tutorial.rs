//! Every `sncircuit` command of docs/tutorial.md runs and exits 0, from a
//! scratch directory that sees the repository's `netlists/` and `docs/`
//! (as the tutorial's reader in a checkout does), and the numbers the
//! tutorial quotes are the ones the runs print.

mod common;

use common::*;

/// The `sncircuit …` lines of the tutorial's ```sh blocks.
fn tutorial_commands() -> Vec<String> {
    let text = std::fs::read_to_string(repo().join("docs").join("tutorial.md")).unwrap();
    let mut out = Vec::new();
    let mut in_sh = false;
    for l in text.lines() {
        if l.starts_with("```") {
            in_sh = l.trim() == "```sh";
            continue;
        }
        if in_sh {
            assert!(
                l.starts_with("sncircuit ") || l.trim().is_empty(),
                "a ```sh block of the tutorial holds something else than a sncircuit command: {l}"
            );
            if !l.trim().is_empty() {
                out.push(l.to_string());
            }
        }
    }
    out
}

#[test]
fn every_tutorial_command_runs() {
    let cmds = tutorial_commands();
    assert!(cmds.len() >= 8, "only {} commands found", cmds.len());
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::os::unix::fs::symlink(repo().join("netlists"), d.join("netlists")).unwrap();
    std::os::unix::fs::symlink(repo().join("docs"), d.join("docs")).unwrap();
    let mut stderr = String::new();
    for c in &cmds {
        let words: Vec<&str> = c.split_whitespace().skip(1).collect();
        let r = run_in(d, &words);
        r.ok();
        stderr.push_str(&r.stderr);
    }
    // The outputs the tutorial names exist, pictures included.
    for f in [
        "sec5.csv",
        "sec5-tran.png",
        "sec5.raw",
        "sec5-tran.svg",
        "fe.csv",
        "fe.png",
        "fe.model",
        "attack.csv",
        "attack.png",
        "sec5-ngspice.cir",
        "short.csv",
    ] {
        assert!(d.join(f).exists(), "{f} was not written");
    }
    // Quoted numbers: agreement at 2 V; ψ̄(9) = 4.39; four clusters at
    // 6.587, 3.984, −0.8537, −2.459 (to the 1e-3 V the text rounds to).
    assert!(stderr.contains("2.00000000 {v1, v2, v3, v4, v5, v6, v7, v8, v9, v10, v11}"));
    let fe = Csv::read(&d.join("fe.csv"));
    let (z, m) = (fe.column("zeta"), fe.column("mu"));
    let k = z.iter().position(|v| (*v - 9.0).abs() < 1e-12).unwrap();
    assert!((m[k] - 4.39).abs() < 5e-3, "psi-bar(9) = {}", m[k]);
    assert!(stderr.contains("clusters (|Δy| ≤ 1e-3 V): 4"), "{stderr}");
    let at = Csv::read(&d.join("attack.csv"));
    let last = at.rows.last().unwrap();
    let v = |n: &str| last[at.col(&format!("V({n})"))];
    for (n, want) in [
        ("v1", 6.587),
        ("v2", 3.984),
        ("v3", -0.8537),
        ("v4", -2.459),
    ] {
        assert!(
            (v(n) - want).abs() < 1e-3,
            "{n} = {} (tutorial: {want})",
            v(n)
        );
    }
    // The cluster distance approaches the criterion's crossing at 9.02.
    assert!((v("v1") - v("v4") - 9.05).abs() < 0.01);
}

/// The pictures the tutorial shows are committed.
#[test]
fn tutorial_pictures_exist() {
    let text = std::fs::read_to_string(repo().join("docs").join("tutorial.md")).unwrap();
    let mut n = 0;
    for l in text.lines() {
        if let Some(k) = l.find("](img/") {
            let rest = &l[k + 2..];
            let path = &rest[..rest.find(')').unwrap()];
            let bytes = std::fs::read(repo().join("docs").join(path))
                .unwrap_or_else(|e| panic!("docs/{path}: {e}"));
            assert_eq!(&bytes[1..4], b"PNG", "docs/{path}");
            n += 1;
        }
    }
    assert_eq!(n, 3);
}
