//! Command-line interface (clap).

use crate::cmd;
use crate::out::{CmdResult, Failure};
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "sncircuit",
    version,
    about = "Solve signed nonlinear resistive/RC networks the way SPICE does",
    long_about = "sncircuit solves networks whose nodes are grounded capacitors and whose edges are \
voltage-controlled resistors i = ψ(v): passive, dead-zoned, non-Lipschitz (w·sgn(v)|v|^α) or \
active (ideal Chua diodes). It computes DC operating points, the paper's Algorithm 1 sweeps \
(equivalent edge functions) and transients.",
    after_help = "Examples:\n  sncircuit check netlists/paper/sec5.cir\n  sncircuit dc sweep v1 v4 -100 100\n  sncircuit tran netlists/paper/sec5.cir -o sec5.csv\n  sncircuit op netlists/paper/cocontent.cir\n\nExit codes: 0 ok, 1 usage, 2 input error, 3 did not converge, 4 diverged.\nDocumentation: docs/commands.md, docs/netlist.md."
)]
pub struct Cli {
    /// Do not print warnings about the netlist.
    #[arg(short, long, global = true)]
    pub quiet: bool,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Parse and elaborate a netlist and summarise it.
    #[command(
        after_help = "Example:\n  sncircuit check netlists/paper/sec5.cir\n  sncircuit check --json netlists/paper/example1.cir"
    )]
    Check {
        /// The netlist file.
        netlist: PathBuf,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Write a deterministic netlist: the paper's examples, random graphs, grids.
    #[command(
        after_help = "Examples:\n  sncircuit gen paper-sec5 > sec5.cir\n  sncircuit gen random --nodes 10000 --avg-degree 4 --seed 7 -o big.cir\n  sncircuit gen grid --rows 100 --cols 100 --families power,linear"
    )]
    Gen {
        #[command(subcommand)]
        what: GenWhat,
        /// Output file (default: standard output).
        #[arg(short, long, global = true)]
        output: Option<PathBuf>,
    },
    /// Write a netlist in another simulator's syntax.
    #[command(
        after_help = "Example:\n  sncircuit export --ngspice netlists/paper/sec5.cir -o sec5-ngspice.cir\n  ngspice -b sec5-ngspice.cir"
    )]
    Export {
        /// Write an ngspice 39 deck (explicit capacitors, models as B-sources).
        #[arg(long, required = true)]
        ngspice: bool,
        /// The netlist file.
        netlist: PathBuf,
        /// Output file (default: standard output).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Linearise power-law edges (α < 1) for |v| < EPS, the surgery ngspice needs at zero tension. Changes the circuit there.
        #[arg(long, value_name = "EPS", allow_hyphen_values = true, value_parser = spice_f64)]
        linearize: Option<f64>,
    },
    /// DC operating point: node potentials, edge tensions and flows, total cocontent.
    #[command(
        after_help = "Examples:\n  sncircuit op netlists/paper/cocontent.cir\n  sncircuit op --json net.cir\n  sncircuit op --certify netlists/paper/cocontent.cir"
    )]
    Op {
        netlist: PathBuf,
        #[arg(long)]
        json: bool,
        /// Also print a certificate: bounds on the minimum cocontent from duality (monotone networks; docs/theory.md).
        #[arg(long)]
        certify: bool,
        #[command(flatten)]
        tol: Tolerances,
    },
    /// DC sweeps: Algorithm 1 (`dc sweep P Q START STOP`) or a netlist's `.dc` card (`dc NETLIST`).
    #[command(
        args_conflicts_with_subcommands = true,
        after_help = "Examples:\n  sncircuit dc sweep v1 v4 -100 100\n  sncircuit dc sweep v1 v4 -100 100 netlists/paper/sec5.cir --points 401 -o fe.csv --emit-model fe\n  sncircuit dc net-with-dot-dc.cir -o sweep.csv --plot sweep.svg --json"
    )]
    Dc {
        #[command(subcommand)]
        sweep: Option<DcCommand>,
        /// A netlist with a `.dc` card to run.
        netlist: Option<PathBuf>,
        /// Output file: CSV, or an ngspice rawfile when it ends in `.raw` (default: CSV on standard output).
        #[arg(short, long)]
        output: Option<PathBuf>,
        #[command(flatten)]
        view: ViewArgs,
        /// Print the run's summary as JSON (docs/output.md): on standard output with -o FILE, else on standard error.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        tol: Tolerances,
    },
    /// Transient simulation of the RC network from `.ic` (or the operating point).
    #[command(
        after_help = "Examples:\n  sncircuit tran netlists/paper/sec5.cir\n  sncircuit tran net.cir --tstop 20 --tstep 0.01 --ic v1=20,v2=4 -o out.csv --nodes v1,v4"
    )]
    Tran(TranArgs),
    /// Predict agreement, clusters or divergence from the paper's theorems, with the evidence.
    #[command(
        after_help = "Examples:\n  sncircuit analyze netlists/paper/sec5-f3.cir\n  sncircuit analyze netlists/paper/sec5-f1.cir --simulate\n  sncircuit analyze netlists/paper/example1-deadzone.cir --pair v2,v1 --json -o report.json\n\nVerdicts: agreement, convergence (clusters possible), not-guaranteed (with a witness tension), no-verdict (a hypothesis fails). Schema: docs/commands.md."
    )]
    Analyze(AnalyzeArgs),
    /// Re-plot a saved result (a CSV or rawfile written by `tran` or `dc sweep`) as SVG or PNG.
    #[command(
        after_help = "Examples:\n  sncircuit tran netlists/paper/sec5.cir -o sec5.csv\n  sncircuit plot sec5.csv -o sec5.svg\n  sncircuit plot fe.raw -o fe.png"
    )]
    Plot {
        /// The saved result: CSV (`tran`, `dc sweep`, `dc NETLIST`) or an ngspice rawfile.
        input: PathBuf,
        /// The picture: `.svg` or `.png` (default: the input with `.svg`).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Cluster tolerance in V for colouring transient traces (default 1e-6, as .options cluster_tol).
        #[arg(long, allow_hyphen_values = true, value_parser = spice_f64)]
        cluster_tol: Option<f64>,
    },
}

#[derive(Args, Debug)]
pub struct AnalyzeArgs {
    /// The netlist file.
    pub netlist: PathBuf,
    /// Sample tensions on [-N, N] (Algorithm 1, sampled edge facts).
    #[arg(
        long,
        value_name = "N",
        default_value_t = 100.0,
        allow_hyphen_values = true
    )]
    pub range: f64,
    /// Number of Algorithm 1 samples on the range (made odd so that ζ = 0 is one).
    #[arg(long, default_value_t = 401)]
    pub points: usize,
    /// Corollary 3 bounds on lim y_a - y_b: --pair a,b.
    #[arg(long, value_name = "A,B")]
    pub pair: Option<String>,
    /// |ψ_k + ψ̄| at or below this counts as zero (default 1e-6 of the largest flow on the range).
    #[arg(long, value_name = "TOL")]
    pub zero_tol: Option<f64>,
    /// Also run the transient from .ic to steady state and compare.
    #[arg(long)]
    pub simulate: bool,
    /// Longest simulated time for --simulate.
    #[arg(long, default_value_t = 1e4)]
    pub tstop: f64,
    /// Steady state for --simulate: max |dy/dt| below this (V/s).
    #[arg(long, value_name = "TOL", default_value_t = 1e-9)]
    pub steady: f64,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write the report to this file (atomically) instead of standard output.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Draw Theorem 2's criterion for the first non-strictly-positive edge:
    /// ψ̄ against −ψ_k̂ with the sign regions shaded (FILE.svg or FILE.png).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    #[command(flatten)]
    pub tol: Tolerances,
}

/// Pictures and rawfile options shared by `tran`, `dc sweep` and `dc NETLIST`.
#[derive(Args, Debug, Clone, Default)]
pub struct ViewArgs {
    /// Also draw the result: FILE.svg or FILE.png.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Rawfile encoding for `-o FILE.raw`, as ngspice writes them (binary is ngspice's default).
    #[arg(long, value_enum, default_value_t = RawFormat::Binary)]
    pub raw_format: RawFormat,
}

#[derive(clap::ValueEnum, Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum RawFormat {
    Ascii,
    #[default]
    Binary,
}

/// A number as the netlist writes it: `10m`, `1k`, `-2.5u`, `1e-6`.
pub fn spice_f64(s: &str) -> Result<f64, String> {
    match sncircuit_netlist::lex::spice_number(s.trim()) {
        Some(v) if v.is_finite() => Ok(v),
        Some(_) => Err(format!("`{s}` is not a finite number")),
        None => Err(format!(
            "`{s}` is not a number (write 1e-3, 1m, 10k, -2.5u: SPICE suffixes f p n u m k meg g t)"
        )),
    }
}

#[derive(Subcommand, Debug)]
pub enum DcCommand {
    /// Algorithm 1: the equivalent edge function between nodes P and Q.
    #[command(
        allow_negative_numbers = true,
        after_help = "An ideal voltage source of value ζ is put between P and Q; for each ζ sampled on \
[START, STOP] the flow μ̄(ζ) into the two-terminal network is computed (paper, Algorithm 1).\n\n\
Examples:\n  sncircuit dc sweep v1 v4 -100 100\n  sncircuit dc sweep v1 v4 -100 100 net.cir --without e14 --points 401 -o fe.csv\n  sncircuit dc sweep v1 v4 -10 10 --step 0.05 --emit-model fe -o fe.csv"
    )]
    Sweep(SweepArgs),
}

#[derive(Args, Debug)]
pub struct SweepArgs {
    /// First terminal (the source's + side).
    pub p: String,
    /// Second terminal.
    pub q: String,
    /// First value of ζ (SPICE suffixes: -1k).
    #[arg(allow_hyphen_values = true, value_parser = spice_f64)]
    pub start: f64,
    /// Last value of ζ (SPICE suffixes: 1k).
    #[arg(allow_hyphen_values = true, value_parser = spice_f64)]
    pub stop: f64,
    /// The netlist (default: the bundled section V network).
    pub netlist_pos: Option<PathBuf>,
    /// The netlist, as an option.
    #[arg(long = "netlist", conflicts_with = "netlist_pos")]
    pub netlist: Option<PathBuf>,
    /// Number of sample points (default 201).
    #[arg(long, conflicts_with = "step")]
    pub points: Option<usize>,
    /// Spacing of the sample points.
    #[arg(long, allow_hyphen_values = true, value_parser = spice_f64)]
    pub step: Option<f64>,
    /// Remove this edge first (repeatable).
    #[arg(long, value_name = "EDGE")]
    pub without: Vec<String>,
    /// Output file: CSV, or an ngspice rawfile when it ends in `.raw` (default: CSV on standard output).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub view: ViewArgs,
    /// Also write the interpolated ψ̄ as a `.model NAME pwl ...` card, to NAME.model (or --model-file).
    #[arg(long, value_name = "NAME")]
    pub emit_model: Option<String>,
    /// File for the emitted model card (default: NAME.model; `-` for standard output when -o is a file).
    #[arg(long, value_name = "FILE", requires = "emit_model")]
    pub model_file: Option<PathBuf>,
    /// Extra node potentials to write as CSV columns.
    #[arg(long, value_delimiter = ',')]
    pub nodes: Vec<String>,
    /// Print the sweep summary as JSON (on stdout when -o is a file, else on stderr) instead of text.
    #[arg(long)]
    pub json: bool,
    /// Add columns mu_lo,mu_hi: certified bounds on μ̄ from cocontent duality (monotone networks; docs/theory.md).
    #[arg(long)]
    pub certify: bool,
    #[command(flatten)]
    pub tol: Tolerances,
}

#[derive(Args, Debug)]
pub struct TranArgs {
    pub netlist: PathBuf,
    /// Stop time (default: the `.tran` card's; SPICE suffixes: 10m).
    #[arg(long, allow_hyphen_values = true, value_parser = spice_f64)]
    pub tstop: Option<f64>,
    /// Output interval (default: the `.tran` card's; SPICE suffixes: 10u).
    #[arg(long, allow_hyphen_values = true, value_parser = spice_f64)]
    pub tstep: Option<f64>,
    /// Initial potentials, overriding `.ic`: v1=20,v2=4.
    #[arg(long, value_delimiter = ',')]
    pub ic: Vec<String>,
    /// Output file: CSV, or an ngspice rawfile when it ends in `.raw` (default: CSV on standard output). Rows are written as they are computed.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub view: ViewArgs,
    /// Nodes to write (default: all).
    #[arg(long, value_delimiter = ',')]
    pub nodes: Vec<String>,
    /// Write every accepted internal step instead of the output grid.
    #[arg(long)]
    pub steps: bool,
    /// Stop early once ‖ẏ‖∞ stays below this tolerance.
    #[arg(long, value_name = "TOL", allow_hyphen_values = true, value_parser = spice_f64)]
    pub steady: Option<f64>,
    /// Print the summary as JSON (on stdout when -o is given, else stderr).
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub tol: Tolerances,
}

/// Overrides for `.options`.
#[derive(Args, Debug, Clone, Default)]
pub struct Tolerances {
    /// Relative tolerance (overrides .options reltol).
    #[arg(long, allow_hyphen_values = true, value_parser = spice_f64)]
    pub reltol: Option<f64>,
    /// Absolute current tolerance in A (overrides .options abstol).
    #[arg(long, allow_hyphen_values = true, value_parser = spice_f64)]
    pub abstol: Option<f64>,
    /// Absolute voltage tolerance in V (overrides .options vntol).
    #[arg(long, allow_hyphen_values = true, value_parser = spice_f64)]
    pub vntol: Option<f64>,
    /// Minimum conductance (overrides .options gmin).
    #[arg(long, allow_hyphen_values = true, value_parser = spice_f64)]
    pub gmin: Option<f64>,
    /// Linear solver: auto (Cholesky, or CG when the factor would fill in badly), direct, iterative.
    #[arg(long, value_enum, default_value_t = SolverArg::Auto)]
    pub solver: SolverArg,
}

#[derive(clap::ValueEnum, Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum SolverArg {
    #[default]
    Auto,
    Direct,
    Iterative,
}

impl SolverArg {
    pub fn backend(self) -> sncircuit_solve::linsys::BackendChoice {
        use sncircuit_solve::linsys::BackendChoice;
        match self {
            SolverArg::Auto => BackendChoice::Auto,
            SolverArg::Direct => BackendChoice::Direct,
            SolverArg::Iterative => BackendChoice::Iterative,
        }
    }
}

#[derive(Subcommand, Debug)]
pub enum GenWhat {
    /// Paper Example 1 (six nodes, spanning tree plus dead zones).
    #[command(
        after_help = "Examples:\n  sncircuit gen paper-example1 -o example1.cir\n  sncircuit gen paper-example1 --e1-deadzone -o example1-deadzone.cir"
    )]
    PaperExample1 {
        /// The clustering variant: e1 a dead zone.
        #[arg(long)]
        e1_deadzone: bool,
    },
    /// The paper's cocontent example (three nodes, 3 V between v1 and v3).
    #[command(after_help = "Example:\n  sncircuit gen paper-cocontent -o cocontent.cir")]
    PaperCocontent,
    /// The paper's section V network (11 nodes, 13 power-law edges).
    #[command(after_help = "Example:\n  sncircuit gen paper-sec5 -o sec5.cir")]
    PaperSec5,
    /// A connected random graph: a random recursive tree plus random extra edges.
    #[command(
        after_help = "Examples:\n  sncircuit gen random --nodes 10000 --avg-degree 3 --seed 7 -o big.cir\n  sncircuit gen random --nodes 500 --families power,deadzone --sources 2 -o mixed.cir"
    )]
    Random {
        /// Number of nodes (≥ 2).
        #[arg(long)]
        nodes: usize,
        /// Average node degree (edges = nodes·degree/2, at least a spanning tree).
        #[arg(long, default_value_t = 4.0)]
        avg_degree: f64,
        #[command(flatten)]
        common: GenCommon,
    },
    /// A rows × cols grid graph.
    #[command(
        after_help = "Example:\n  sncircuit gen grid --rows 100 --cols 100 --families power,linear -o grid.cir"
    )]
    Grid {
        /// Number of rows.
        #[arg(long)]
        rows: usize,
        /// Number of columns.
        #[arg(long)]
        cols: usize,
        #[command(flatten)]
        common: GenCommon,
    },
}

#[derive(Args, Debug)]
pub struct GenCommon {
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Edge families to draw from: linear, power, deadzone, tanh, chua, tunnel, josephson.
    #[arg(long, value_delimiter = ',', default_value = "power")]
    pub families: Vec<String>,
    /// Fraction of edges whose gain is negated (negative edges).
    #[arg(long, default_value_t = 0.0)]
    pub negative_fraction: f64,
    /// Number of DC voltage sources from random nodes to ground.
    #[arg(long, default_value_t = 0)]
    pub sources: usize,
    /// Do not write `.ic` and `.tran`.
    #[arg(long)]
    pub no_ic: bool,
}

pub fn run() -> CmdResult {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            return match e.kind() {
                ErrorKind::DisplayHelp
                | ErrorKind::DisplayVersion
                | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
                    let _ = e.print();
                    if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                        Err(Failure::Usage(String::new()))
                    } else {
                        Ok(())
                    }
                }
                _ => Err(Failure::Usage(e.render().to_string())),
            };
        }
    };
    let quiet = cli.quiet;
    match cli.command {
        Command::Check { netlist, json } => cmd::check::run(&netlist, json, quiet),
        Command::Gen { what, output } => cmd::gen::run(what, output.as_deref()),
        Command::Export {
            ngspice: _,
            netlist,
            output,
            linearize,
        } => cmd::export::run(&netlist, output.as_deref(), linearize, quiet),
        Command::Op {
            netlist,
            json,
            certify,
            tol,
        } => cmd::op::run(&netlist, json, &tol, quiet, certify),
        Command::Dc {
            sweep,
            netlist,
            output,
            view,
            json,
            tol,
        } => match (sweep, netlist) {
            (Some(DcCommand::Sweep(a)), _) => cmd::sweep::run(a, quiet),
            (None, Some(n)) => cmd::sweep::run_dot_dc(
                &n,
                cmd::sweep::DotDcOut {
                    output: output.as_deref(),
                    view: &view,
                    json,
                },
                &tol,
                quiet,
            ),
            (None, None) => Err(Failure::Usage(
                "error: `sncircuit dc` needs `sweep P Q START STOP [NETLIST]` or a netlist with a .dc card\n\nExamples:\n  sncircuit dc sweep v1 v4 -100 100\n  sncircuit dc net.cir\n".into(),
            )),
        },
        Command::Tran(a) => cmd::tran::run(a, quiet),
        Command::Analyze(a) => cmd::analyze::run(a, quiet),
        Command::Plot {
            input,
            output,
            cluster_tol,
        } => cmd::plot::run(&input, output.as_deref(), cluster_tol, quiet),
    }
}
