//! Subcircuits, instance parameters and `.lib` sections: scoping as
//! ngspice's numparam does it, the diagnostics, and a hierarchical deck run
//! through sncircuit and ngspice (`tests/fixtures/subckt/top.cir`, which uses
//! `parts.lib`).
//!
//! The ngspice comparison prints "SKIPPED: ngspice not found" and passes
//! when ngspice is not on PATH.

mod common;

use common::*;
use sncircuit_model::{elaborate, Circuit};
use std::process::{Command, Stdio};

fn circuit(text: &str) -> Circuit {
    let parsed = sncircuit_netlist::parse_str("t.cir", text, None);
    let e = elaborate(&parsed);
    let msgs: Vec<String> = e.diagnostics.iter().map(|d| d.to_string()).collect();
    e.circuit
        .unwrap_or_else(|| panic!("deck rejected: {msgs:?}"))
}

/// ψ'(1) of the named edge: its conductance for a linear edge.
fn conductance(c: &Circuit, edge: &str) -> f64 {
    let k = c.edge(edge).unwrap_or_else(|| {
        let names: Vec<&str> = c.edges.iter().map(|e| e.name.as_str()).collect();
        panic!("no edge {edge} in {names:?}")
    });
    c.edges[k].func.eval(1.0)
}

#[test]
fn a_parameter_is_shadowed_inside_an_instance() {
    // Global w = 10; the subcircuit's w defaults to 2; x2 overrides it with
    // an expression of a global (evaluated in the caller's scope).
    let c = circuit(
        "t\n.param w=10 k=4\n.subckt s a b params: w=2\nR1 a b {w}\n.param u={w*3}\nR2 a b {u}\n.ends\n\
         X1 n1 0 s\nX2 n2 0 s w={k+1}\nR3 n1 n2 {w}\n",
    );
    // Exact: conductances are 1/R with R the values above.
    assert_eq!(conductance(&c, "r.x1.r1"), 1.0 / 2.0);
    assert_eq!(conductance(&c, "r.x1.r2"), 1.0 / 6.0);
    assert_eq!(conductance(&c, "r.x2.r1"), 1.0 / 5.0);
    assert_eq!(conductance(&c, "r.x2.r2"), 1.0 / 15.0);
    assert_eq!(
        conductance(&c, "r3"),
        1.0 / 10.0,
        "the global w is untouched"
    );
    assert!(
        c.node("x1.a").is_none(),
        "ports map onto the instance's nodes"
    );
    assert!(c.node("n1").is_some() && c.node("n2").is_some());
}

#[test]
fn a_model_defined_inside_a_subcircuit_is_local_and_per_instance() {
    let c = circuit(
        "t\n.model m power(w=7 alpha=0.5)\n.subckt s a b params: w=2\n.model m power(w={w} alpha=0.5)\n\
         R1 a b m\n.ends\nX1 n1 0 s\nX2 n2 0 s w=3\nR3 n1 n2 m\n",
    );
    // power: ψ(1) = w.
    assert_eq!(conductance(&c, "r.x1.r1"), 2.0);
    assert_eq!(conductance(&c, "r.x2.r1"), 3.0);
    assert_eq!(
        conductance(&c, "r3"),
        7.0,
        "the deck's own model m is used outside"
    );
}

#[test]
fn nested_definitions_see_their_parents_parameters() {
    let c = circuit(
        "t\n.subckt outer a b params: g=2\n.subckt inner p q\nR1 p q {1/g}\n.ends\n\
         X1 a m inner\nR2 m b 1\n.ends\nX1 n1 0 outer g=5\nX2 n2 0 outer\n",
    );
    assert_eq!(conductance(&c, "r.x1.x1.r1"), 5.0);
    assert_eq!(conductance(&c, "r.x2.x1.r1"), 2.0);
    assert!(c.node("x1.m").is_some() && c.node("x2.m").is_some());
}

#[test]
fn diagnostics_point_into_the_definition_and_the_instance() {
    let dir = tempfile::tempdir().unwrap();
    let w = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    // An error inside the definition names the instance.
    let p = w(
        "a.cir",
        "t\n.subckt s a b\nR1 a b 0\n.ends\nX1 n 0 s\nR2 n 0 1\n",
    );
    run(&["check", s(&p)])
        .code(2)
        .stderr_has("a.cir:3:8")
        .stderr_has("resistor `r.x1.r1` has zero resistance")
        .stderr_has("in instance `x1` of subcircuit `s`, at")
        .stderr_has("a.cir:5:1");
    // Wrong node count: at the instance, with the definition's location.
    let p = w(
        "b.cir",
        "t\n.subckt s a b\nR1 a b 1\n.ends\nX1 n s\nR2 n 0 1\n",
    );
    run(&["check", s(&p)])
        .code(2)
        .stderr_has("b.cir:5:1")
        .stderr_has("instance `x1` connects 1 node, but subcircuit `s` has 2 ports")
        .stderr_has("is defined at")
        .stderr_has("b.cir:2:1");
    // Unknown subcircuit, with a suggestion; unknown instance parameter.
    let p = w(
        "c.cir",
        "t\n.subckt stage a b params: r=1\nR1 a b {r}\n.ends\nX1 n 0 stag\nX2 n 0 stage q=2\nR2 n 0 1\n",
    );
    run(&["check", s(&p)])
        .code(2)
        .stderr_has("unknown subcircuit `stag`")
        .stderr_has("did you mean `stage`?")
        .stderr_has("`q` is not a parameter of subcircuit `stage`");
    // No .ends; a .lib section that does not exist.
    let p = w("d.cir", "t\n.subckt s a b\nR1 a b 1\n");
    run(&["check", s(&p)])
        .code(2)
        .stderr_has("`.subckt s` has no `.ends`");
    w("l.lib", ".lib tt\nR1 a 0 1\n.endl\n");
    let p = w("e.cir", "t\n.lib l.lib fast\nR2 a 0 1\n");
    run(&["check", s(&p)])
        .code(2)
        .stderr_has("has no section `fast`")
        .stderr_has("its sections: tt");
}

#[test]
fn a_lib_section_is_read_alone() {
    // parts.lib defines `stage` twice, in sections slow and fast; only the
    // named one is read.
    let deck = fixture("subckt/top.cir");
    let r = run(&["-q", "check", "--json", s(&deck)]);
    r.ok();
    let text = std::fs::read_to_string(&deck)
        .unwrap()
        .replace("parts.lib\" slow", "parts.lib\" fast");
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(fixture("subckt/parts.lib"), dir.path().join("parts.lib")).unwrap();
    let fast = dir.path().join("top.cir");
    std::fs::write(&fast, text).unwrap();
    let f = run(&["-q", "check", "--json", s(&fast)]);
    f.ok();
    // slow: vin n1 n2 n3 n4, x3.m x4.m, and a node `mid` in each of the four
    // stages (x1, x2, x3.x2, x4.x2); fast stages have no `mid`.
    assert_eq!(r.json()["nodes"].as_u64(), Some(11));
    assert_eq!(f.json()["nodes"].as_u64(), Some(7));
    let op = run(&["-q", "op", "--json", s(&fast)]);
    op.ok();
    assert!(
        !op.stdout.contains("x1.mid"),
        "the fast stage has no node mid"
    );
}

#[test]
fn a_lib_section_may_read_another_section_of_its_file() {
    // PDK style: section tt pulls in section common of the same file.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("pdk.lib"),
        ".lib common\n.param rbase=1k\n.endl common\n.lib tt\n.lib 'pdk.lib' common\n.param rtt={2*rbase}\n.endl tt\n",
    )
    .unwrap();
    let deck = dir.path().join("d.cir");
    std::fs::write(
        &deck,
        "d\n.lib 'pdk.lib' tt\nR1 a 0 {rtt}\nI1 0 a 1m\n.op\n",
    )
    .unwrap();
    let r = run(&["-q", "op", "--json", s(&deck)]);
    r.ok();
    // 1 mA into 2 kΩ.
    assert_eq!(r.json()["nodes"][0][1].as_f64(), Some(2.0));
    // A section that reads itself is a cycle.
    std::fs::write(
        dir.path().join("loop.lib"),
        ".lib a\n.lib 'loop.lib' a\n.endl\n",
    )
    .unwrap();
    let deck = dir.path().join("e.cir");
    std::fs::write(&deck, "e\n.lib 'loop.lib' a\nR1 a 0 1\n").unwrap();
    run(&["check", s(&deck)]).code(2).stderr_has("cycle");
}

#[test]
fn hierarchical_deck_agrees_with_ngspice() {
    if !ngspice_available() {
        println!("SKIPPED: ngspice not found on PATH");
        return;
    }
    let deck = fixture("subckt/top.cir");
    let o = Command::new("ngspice")
        .args(["-b", "top.cir"])
        .current_dir(deck.parent().unwrap())
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    let r = run(&["-q", "op", "--json", s(&deck)]);
    r.ok();
    let j = r.json();
    let ours = |name: &str| -> f64 {
        j["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p[0] == name)
            .unwrap_or_else(|| panic!("no node {name}"))[1]
            .as_f64()
            .unwrap()
    };
    let mut checked = 0;
    for line in text.lines() {
        let Some((lhs, rhs)) = line.split_once(" = ") else {
            continue;
        };
        let Some(node) = lhs
            .trim()
            .strip_prefix("v(")
            .and_then(|x| x.strip_suffix(')'))
        else {
            continue;
        };
        let ng: f64 = rhs.trim().parse().unwrap();
        let us = ours(node);
        // ngspice prints 7 significant digits: agreement to 1e-6 relative
        // is the print's rounding; both solve the linear network exactly.
        assert!(
            (ng - us).abs() <= 1e-6 * ng.abs(),
            "V({node}): ngspice {ng}, sncircuit {us}"
        );
        checked += 1;
    }
    assert_eq!(
        checked, 7,
        "ngspice printed the seven node voltages:\n{text}"
    );
}
