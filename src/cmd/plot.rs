//! `sncircuit plot`: re-plots a saved result (CSV or rawfile).

use crate::out::{CmdResult, Failure, Output};
use crate::plot::{CriterionFig, Figure, SweepFig, TranFig};
use crate::raw::{read, VarType};
use std::path::{Path, PathBuf};

pub fn run(
    input: &Path,
    output: Option<&Path>,
    cluster_tol: Option<f64>,
    quiet: bool,
) -> CmdResult {
    let out_path: PathBuf = match output {
        Some(p) => p.to_path_buf(),
        None => input.with_extension("svg"),
    };
    crate::plot::check_extension(&out_path)?;
    if let Some(t) = cluster_tol {
        if !(t > 0.0) {
            return Err(Failure::Usage(format!(
                "error: --cluster-tol {t} must be positive\n"
            )));
        }
    }
    let out = Output::open(Some(&out_path), &[input])?;
    let d = read(input)?;
    let n = d.columns.first().map_or(0, |c| c.len());
    if d.names.len() < 2 || n == 0 {
        return Err(Failure::Input(format!(
            "error: {}: nothing to plot ({} columns, {n} rows)\n",
            input.display(),
            d.names.len()
        )));
    }
    let col = |name: &str| d.names.iter().position(|x| x.eq_ignore_ascii_case(name));
    let mut title = format!("{}", input.display());
    if let Some(p) = &d.partial {
        title.push_str(&format!(" — partial: {p}"));
    }
    let fig = if d.kinds[0] == VarType::Time || d.names[0] == "time" {
        Figure::Tran(TranFig {
            title,
            times: d.columns[0].clone(),
            names: d.names[1..].iter().map(|s| strip_v(s)).collect(),
            traces: d.columns[1..].to_vec(),
            cluster_tol: cluster_tol.unwrap_or(1e-6),
            ..TranFig::default()
        })
    } else if let (Some(z), Some(b), Some(k)) = (col("zeta"), col("psibar"), col("psik")) {
        Figure::Criterion(CriterionFig {
            title,
            zeta: d.columns[z].clone(),
            psibar: d.columns[b].clone(),
            psik: d.columns[k].clone(),
            psibar_label: "ψ_eq(ζ), the equivalent edge function of the rest".into(),
            edge_label: String::new(),
        })
    } else if let (Some(z), Some(m)) = (col("zeta"), col("mu")) {
        let branch: Vec<usize> = match col("branch") {
            Some(b) => d.columns[b].iter().map(|v| *v as usize).collect(),
            None => vec![0; n],
        };
        // Turning points are where the branch number changes (the saved
        // samples on either side bracket them; the last one is marked).
        let folds = (1..n)
            .filter(|&k| branch[k] != branch[k - 1])
            .map(|k| (d.columns[z][k - 1], d.columns[m][k - 1]))
            .collect();
        Figure::Sweep(SweepFig {
            title,
            zeta: d.columns[z].clone(),
            mu: d.columns[m].clone(),
            branch,
            folds,
            x_label: "ζ (V)".into(),
            y_label: "flow μ into the network at the + terminal (A)".into(),
        })
    } else {
        // A `.dc` table: every column against the swept source.
        let ys: Vec<usize> = (1..d.names.len())
            .filter(|&k| d.names[k] != "branch")
            .collect();
        Figure::Tran(TranFig {
            title,
            times: d.columns[0].clone(),
            names: ys.iter().map(|&k| d.names[k].clone()).collect(),
            traces: ys.iter().map(|&k| d.columns[k].clone()).collect(),
            cluster_tol: cluster_tol.unwrap_or(1e-6),
            x_label: Some(format!("{} (swept source)", d.names[0])),
            y_label: Some("value (V or A)".into()),
            sweep_end: true,
        })
    };
    crate::plot::write(out, &fig)?;
    if !quiet {
        eprintln!("wrote {}", out_path.display());
    }
    Ok(())
}

fn strip_v(s: &str) -> String {
    let t = s
        .strip_prefix("V(")
        .or_else(|| s.strip_prefix("v("))
        .and_then(|x| x.strip_suffix(')'));
    t.unwrap_or(s).to_string()
}
