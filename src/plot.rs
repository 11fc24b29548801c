//! Pictures of results (plotters): SVG or PNG by the file's extension.
//!
//! Text is drawn with DejaVu Sans embedded in the binary (assets/fonts,
//! Bitstream Vera licence), registered for plotters' `ab_glyph` backend, so
//! a machine without system fonts still gets labelled PNGs.
//!
//! - [`SweepFig`]: μ̄(ζ) of `dc sweep`, coloured by branch, folds marked.
//!
//! Labels write ψ̄, μ̄ and ψ_k̂ as ψ_eq, μ_eq and ψ_k: the font draws
//! combining accents (U+0304, U+0302) beside the letter, not over it.
//! - [`TranFig`]: potentials against time, every trace coloured by the
//!   cluster its final value falls in (the legend and the right-hand labels
//!   name clusters, not nodes, so 100+ traces stay readable), the agreement
//!   value drawn when there is one cluster.
//! - [`DcFig`]: a `.dc` sweep, the node potentials against the swept value
//!   (labelled by clusters like a transient) over the source's response.
//! - [`CriterionFig`]: ψ̄(ζ) against −ψ_k̂(ζ) with the region where the
//!   paper's criterion (ψ_k̂(ζ) + ψ̄(ζ))·ζ ≥ 0 holds shaded green and where it
//!   fails shaded red (for the `analyze` command).

use crate::out::Failure;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use sncircuit_analysis::clusters;
use std::path::Path;

static FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";
const W: u32 = 1000;
const H: u32 = 640;
/// Samples drawn per trace at most (evenly decimated beyond).
const MAX_SAMPLES: usize = 4000;
/// Traces drawn at most (evenly chosen nodes beyond; the caption says so).
const MAX_TRACES: usize = 1000;

fn register() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT);
    });
}

/// The μ̄(ζ) curve of an Algorithm 1 sweep.
#[derive(Debug, Clone, Default)]
pub struct SweepFig {
    pub title: String,
    pub zeta: Vec<f64>,
    pub mu: Vec<f64>,
    /// Branch of each point (0 when the relation does not fold).
    pub branch: Vec<usize>,
    /// (ζ, μ̄) of the turning points.
    pub folds: Vec<(f64, f64)>,
    pub x_label: String,
    pub y_label: String,
}

/// Potentials against time.
#[derive(Debug, Clone, Default)]
pub struct TranFig {
    pub title: String,
    pub times: Vec<f64>,
    pub names: Vec<String>,
    /// One trace per node, aligned with `times`.
    pub traces: Vec<Vec<f64>>,
    /// Cluster tolerance (V) for the final values.
    pub cluster_tol: f64,
    /// Axis labels (default: time in s, potential in V).
    pub x_label: Option<String>,
    pub y_label: Option<String>,
    /// The traces are a DC sweep's, not a transient's: one cluster of end
    /// values is not called agreement.
    pub sweep_end: bool,
}

/// A `.dc` sweep (`dc NETLIST`): the node potentials against the swept
/// source's value (clusters of their values at the sweep's end labelled,
/// as for a transient), and below them the source's current (voltage
/// source) or voltage (current source) — the columns of the table.
#[derive(Debug, Clone, Default)]
pub struct DcFig {
    pub title: String,
    /// The swept value's axis label, with its unit.
    pub x_label: String,
    pub values: Vec<f64>,
    pub names: Vec<String>,
    /// One trace per node, aligned with `values`.
    pub traces: Vec<Vec<f64>>,
    /// Cluster tolerance (V) for the values at the sweep's end.
    pub cluster_tol: f64,
    /// The response's axis label, with its unit (`I(V1) (A)`, `V(I1) (V)`).
    pub response_label: String,
    /// What the response is, for the legend.
    pub response_desc: String,
    pub response: Vec<f64>,
}

/// ψ̄ against −ψ_k̂: the criterion of the paper's Theorem 2 / Corollary for
/// one non-strictly-positive edge k̂.
#[derive(Debug, Clone, Default)]
pub struct CriterionFig {
    pub title: String,
    pub zeta: Vec<f64>,
    pub psibar: Vec<f64>,
    pub psik: Vec<f64>,
    /// Names for the legend, e.g. ("ψ̄ between v1 and v4", "e14").
    pub psibar_label: String,
    pub edge_label: String,
}

pub enum Figure {
    Sweep(SweepFig),
    Tran(TranFig),
    Criterion(CriterionFig),
    Dc(DcFig),
}

type Res = Result<(), String>;

fn e<T: std::fmt::Debug>(x: T) -> String {
    format!("{x:?}")
}

/// [lo, hi] of the finite values, padded by 5 % (a flat range by ±1).
fn range<'a>(vals: impl Iterator<Item = &'a f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(*v);
        hi = hi.max(*v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    if span <= 1e-12 * lo.abs().max(hi.abs()) || span == 0.0 {
        let d = (lo.abs() * 0.05).max(1e-9);
        return (lo - d, hi + d);
    }
    (lo - 0.05 * span, hi + 0.05 * span)
}

/// A palette that stays distinct for the first ten clusters.
fn color(k: usize) -> RGBColor {
    const P: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(23, 190, 207),
        RGBColor(188, 189, 34),
        RGBColor(127, 127, 127),
    ];
    P[k % P.len()]
}

fn stride(n: usize, max: usize) -> usize {
    n.div_ceil(max).max(1)
}

/// The frame of a chart: caption, ranges, axis labels and the space for
/// the y axis's tick labels and right of the plot (the transient's cluster
/// labels live there).
struct Frame<'a> {
    /// None: no caption (a lower panel).
    title: Option<&'a str>,
    x: (f64, f64),
    y: (f64, f64),
    x_desc: &'a str,
    y_desc: &'a str,
    y_area: u32,
    right: u32,
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The chart and its mesh, the same for every figure: an 18-pixel margin,
/// 50 pixels for the x tick labels, the fonts of [`FAMILY`].
fn chart<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    f: &Frame<'_>,
) -> Result<Chart<'a, DB>, String> {
    let mut b = ChartBuilder::on(root);
    if let Some(t) = f.title {
        b.caption(t, (FAMILY, 22));
    }
    let mut ch = b
        .margin(18)
        .x_label_area_size(50)
        .y_label_area_size(f.y_area)
        .margin_right(f.right)
        .build_cartesian_2d(f.x.0..f.x.1, f.y.0..f.y.1)
        .map_err(e)?;
    ch.configure_mesh()
        .x_desc(f.x_desc)
        .y_desc(f.y_desc)
        .label_style((FAMILY, 15))
        .axis_desc_style((FAMILY, 17))
        .draw()
        .map_err(e)?;
    Ok(ch)
}

fn draw_sweep<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, f: &SweepFig) -> Res {
    root.fill(&WHITE).map_err(e)?;
    let (x0, x1) = range(f.zeta.iter());
    let (y0, y1) = range(f.mu.iter().chain(f.folds.iter().map(|p| &p.1)));
    let mut ch = chart(
        root,
        &Frame {
            title: Some(&f.title),
            x: (x0, x1),
            y: (y0, y1),
            x_desc: &f.x_label,
            y_desc: &f.y_label,
            y_area: 90,
            right: 18,
        },
    )?;
    let nb = f.branch.iter().copied().max().unwrap_or(0) + 1;
    for b in 0..nb {
        // A branch runs from the fold before it to the fold after it.
        let before = b.checked_sub(1).and_then(|i| f.folds.get(i).copied());
        let pts: Vec<(f64, f64)> = before
            .into_iter()
            .chain(
                f.zeta
                    .iter()
                    .zip(&f.mu)
                    .zip(f.branch.iter().chain(std::iter::repeat(&0)))
                    .filter(|(_, br)| **br == b)
                    .map(|((z, m), _)| (*z, *m)),
            )
            .chain(f.folds.get(b).copied().filter(|_| b + 1 < nb))
            .filter(|(z, m)| z.is_finite() && m.is_finite())
            .collect();
        let c = color(b);
        let label = if nb == 1 {
            "μ_eq(ζ): flow into the two-terminal network".to_string()
        } else {
            format!("μ_eq(ζ), branch {b}")
        };
        ch.draw_series(LineSeries::new(pts, c.stroke_width(2)))
            .map_err(e)?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(2)));
    }
    if !f.folds.is_empty() {
        ch.draw_series(f.folds.iter().map(|&(z, m)| {
            EmptyElement::at((z, m))
                + Circle::new((0, 0), 6, RED.filled())
                + Text::new(
                    format!("fold ζ = {}", short(z)),
                    (9, -16),
                    (FAMILY, 14).into_font().color(&RED),
                )
        }))
        .map_err(e)?
        .label(format!("fold points ({})", f.folds.len()))
        .legend(|(x, y)| Circle::new((x + 12, y), 5, RED.filled()));
    }
    ch.configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font((FAMILY, 15))
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()
        .map_err(e)?;
    root.present().map_err(e)
}

/// A number for a label: 4 significant digits.
fn short(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if (1e-3..1e5).contains(&a) {
        let d = (3 - a.log10().floor() as i32).max(0) as usize;
        let s = format!("{x:.d$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        format!("{x:.3e}")
    }
}

fn draw_tran<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, f: &TranFig) -> Res {
    root.fill(&WHITE).map_err(e)?;
    tran_panel(root, f)?;
    root.present().map_err(e)
}

/// The traces of `f` on `root` (an area whose top left corner is the
/// picture's: the cluster labels are placed in picture coordinates).
fn tran_panel<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, f: &TranFig) -> Res {
    let n = f.traces.len();
    let finals: Vec<f64> = f
        .traces
        .iter()
        .map(|t| t.last().copied().unwrap_or(f64::NAN))
        .collect();
    let cl = clusters(&finals, f.cluster_tol);
    let mut of = vec![0usize; n];
    for (k, c) in cl.iter().enumerate() {
        for &i in &c.nodes {
            of[i] = k;
        }
    }
    let tstride = stride(f.times.len(), MAX_SAMPLES);
    let nstride = stride(n, MAX_TRACES);
    let shown: Vec<usize> = (0..n).step_by(nstride).collect();
    let (x0, x1) = range(f.times.iter());
    let (y0, y1) = range(shown.iter().flat_map(|&i| f.traces[i].iter()));
    let mut title = f.title.clone();
    if nstride > 1 {
        title.push_str(&format!(" ({} of {n} nodes drawn)", shown.len()));
    }
    let mut ch = chart(
        root,
        &Frame {
            title: Some(&title),
            x: (x0, x1),
            y: (y0, y1),
            x_desc: f.x_label.as_deref().unwrap_or("time t (s)"),
            y_desc: f.y_label.as_deref().unwrap_or("node potential y (V)"),
            y_area: 80,
            right: if cl.len() <= 12 { 150 } else { 18 },
        },
    )?;
    let width = if shown.len() > 50 { 1 } else { 2 };
    for &i in &shown {
        let c = color(of[i]);
        let pts: Vec<(f64, f64)> = f
            .times
            .iter()
            .zip(&f.traces[i])
            .step_by(tstride)
            .chain(f.times.last().zip(f.traces[i].last()))
            .filter(|(t, v)| t.is_finite() && v.is_finite())
            .map(|(t, v)| (*t, *v))
            .collect();
        ch.draw_series(LineSeries::new(pts, c.mix(0.8).stroke_width(width)))
            .map_err(e)?;
    }
    // One legend entry per cluster (the first nine; the rest summarised).
    let shown_cl = if cl.len() > 10 { 9 } else { cl.len() };
    for (k, c) in cl.iter().enumerate().take(shown_cl) {
        let col = color(k);
        let names: Vec<&str> = c
            .nodes
            .iter()
            .take(4)
            .map(|&i| f.names[i].as_str())
            .collect();
        let more = if c.nodes.len() > 4 { ", …" } else { "" };
        let label = if cl.len() == 1 && f.sweep_end {
            format!(
                "all {} node{} end at {} V",
                c.nodes.len(),
                if c.nodes.len() == 1 { "" } else { "s" },
                short(c.value)
            )
        } else if cl.len() == 1 {
            format!(
                "agreement: all {} nodes → {} V",
                c.nodes.len(),
                short(c.value)
            )
        } else {
            format!(
                "cluster {} → {} V: {} node{} ({}{more})",
                k + 1,
                short(c.value),
                c.nodes.len(),
                if c.nodes.len() == 1 { "" } else { "s" },
                names.join(", ")
            )
        };
        ch.draw_series(std::iter::once(PathElement::new(
            if cl.len() <= 10 {
                // A short mark where the traces end, not across the picture.
                vec![(x1 - 0.12 * (x1 - x0), c.value), (x1, c.value)]
            } else {
                vec![(x1, c.value), (x1, c.value)]
            },
            col.stroke_width(1),
        )))
        .map_err(e)?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], col.stroke_width(3)));
    }
    if cl.len() > shown_cl {
        let rest: usize = cl[shown_cl..].iter().map(|c| c.nodes.len()).sum();
        ch.draw_series(std::iter::once(PathElement::new(
            vec![(x0, y0), (x0, y0)],
            color(9).stroke_width(1),
        )))
        .map_err(e)?
        .label(format!(
            "… {} more clusters ({rest} nodes), colours repeat",
            cl.len() - shown_cl
        ))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], color(9).stroke_width(3)));
    }
    // Cluster values on the right, where the traces end.
    if cl.len() <= 12 {
        let mut last_y: Option<i32> = None;
        for (k, c) in cl.iter().enumerate() {
            let (px, py) = ch.backend_coord(&(x1, c.value));
            // Keep labels apart (clusters are listed from the top down).
            let py = match last_y {
                Some(l) if py < l + 16 => l + 16,
                _ => py,
            };
            last_y = Some(py);
            let text = if cl.len() == 1 && f.sweep_end {
                format!("{} V", short(c.value))
            } else if cl.len() == 1 {
                format!("agreement {} V", short(c.value))
            } else {
                format!("C{} {} V", k + 1, short(c.value))
            };
            root.draw(&Text::new(
                text,
                (px + 6, py - 7),
                (FAMILY, 14).into_font().color(&color(k)),
            ))
            .map_err(e)?;
        }
    }
    ch.configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FAMILY, 14))
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()
        .map_err(e)
}

fn draw_dc<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, f: &DcFig) -> Res {
    root.fill(&WHITE).map_err(e)?;
    let (top, bottom) = root.split_vertically((H as f64 * 0.64) as u32);
    let tf = TranFig {
        title: f.title.clone(),
        times: f.values.clone(),
        names: f.names.clone(),
        traces: f.traces.clone(),
        cluster_tol: f.cluster_tol,
        x_label: Some(f.x_label.clone()),
        y_label: Some("node potential (V)".into()),
        sweep_end: true,
    };
    tran_panel(&top, &tf)?;
    let (x0, x1) = range(f.values.iter());
    let (y0, y1) = range(f.response.iter());
    // The same x extent as the panel above (its right margin holds the
    // cluster labels when there are few clusters).
    let finals: Vec<f64> = f
        .traces
        .iter()
        .map(|t| t.last().copied().unwrap_or(f64::NAN))
        .collect();
    let few = clusters(&finals, f.cluster_tol).len() <= 12;
    let mut ch = chart(
        &bottom,
        &Frame {
            title: None,
            x: (x0, x1),
            y: (y0, y1),
            x_desc: &f.x_label,
            y_desc: &f.response_label,
            y_area: 80,
            right: if few { 150 } else { 18 },
        },
    )?;
    let c = color(0);
    let pts: Vec<(f64, f64)> = f
        .values
        .iter()
        .zip(&f.response)
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(|(x, y)| (*x, *y))
        .collect();
    ch.draw_series(LineSeries::new(pts, c.stroke_width(2)))
        .map_err(e)?
        .label(f.response_desc.clone())
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(2)));
    // The legend in the corner the curve leaves free.
    let rising = f.response.first() <= f.response.last();
    ch.configure_series_labels()
        .position(if rising {
            SeriesLabelPosition::UpperLeft
        } else {
            SeriesLabelPosition::LowerLeft
        })
        .label_font((FAMILY, 14))
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()
        .map_err(e)?;
    root.present().map_err(e)
}

fn draw_criterion<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, f: &CriterionFig) -> Res {
    root.fill(&WHITE).map_err(e)?;
    let neg: Vec<f64> = f.psik.iter().map(|v| -v).collect();
    let (x0, x1) = range(f.zeta.iter());
    let (y0, y1) = range(f.psibar.iter().chain(&neg));
    let mut ch = chart(
        root,
        &Frame {
            title: Some(&f.title),
            x: (x0, x1),
            y: (y0, y1),
            x_desc: "ζ, the tension of edge k (V)",
            y_desc: "flow (A)",
            y_area: 90,
            right: 18,
        },
    )?;
    let good = RGBColor(44, 160, 44);
    let badc = RGBColor(214, 39, 40);
    let holds = criterion_signs(&f.zeta, &f.psibar, &f.psik);
    let finite = |k: usize| f.zeta[k].is_finite() && f.psibar[k].is_finite() && neg[k].is_finite();
    // One polygon per run of segments with the same verdict: ψ_eq forward,
    // −ψ_k back (per-segment polygons leave seams where they overlap).
    let mut seen = (false, false);
    let mut k = 1;
    while k < f.zeta.len() {
        if !(finite(k - 1) && finite(k)) {
            k += 1;
            continue;
        }
        let ok = holds[k - 1] && holds[k];
        let start = k - 1;
        while k < f.zeta.len() && finite(k) && (holds[k - 1] && holds[k]) == ok {
            k += 1;
        }
        let end = k - 1;
        let mut poly: Vec<(f64, f64)> = (start..=end).map(|j| (f.zeta[j], f.psibar[j])).collect();
        poly.extend((start..=end).rev().map(|j| (f.zeta[j], neg[j])));
        let c = if ok { good } else { badc };
        let s = ch
            .draw_series(std::iter::once(Polygon::new(poly, c.mix(0.25).filled())))
            .map_err(e)?;
        if ok && !seen.0 {
            seen.0 = true;
            s.label("criterion holds: (ψ_k + ψ_eq)·ζ ≥ 0")
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 24, y + 6)], good.mix(0.35).filled())
                });
        } else if !ok && !seen.1 {
            seen.1 = true;
            s.label("criterion fails: (ψ_k + ψ_eq)·ζ < 0")
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 24, y + 6)], badc.mix(0.35).filled())
                });
        }
    }
    let line = |v: &[f64]| -> Vec<(f64, f64)> {
        f.zeta
            .iter()
            .zip(v)
            .filter(|(a, b)| a.is_finite() && b.is_finite())
            .map(|(a, b)| (*a, *b))
            .collect()
    };
    let blue = color(0);
    let orange = color(3);
    ch.draw_series(LineSeries::new(line(&f.psibar), blue.stroke_width(2)))
        .map_err(e)?
        .label(f.psibar_label.clone())
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], blue.stroke_width(2)));
    ch.draw_series(LineSeries::new(line(&neg), orange.stroke_width(2)))
        .map_err(e)?
        .label(if f.edge_label.is_empty() {
            "−ψ_k(ζ), the edge k".to_string()
        } else {
            format!("−ψ_k(ζ), edge k = {}", f.edge_label)
        })
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], orange.stroke_width(2)));
    ch.configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font((FAMILY, 15))
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()
        .map_err(e)?;
    root.present().map_err(e)
}

/// Where the criterion (ψ_k̂(ζ) + ψ̄(ζ))·ζ ≥ 0 holds, sample by sample.
pub fn criterion_signs(zeta: &[f64], psibar: &[f64], psik: &[f64]) -> Vec<bool> {
    zeta.iter()
        .zip(psibar.iter().zip(psik))
        .map(|(z, (b, k))| (b + k) * z >= 0.0)
        .collect()
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, fig: &Figure) -> Res {
    match fig {
        Figure::Sweep(f) => draw_sweep(root, f),
        Figure::Tran(f) => draw_tran(root, f),
        Figure::Criterion(f) => draw_criterion(root, f),
        Figure::Dc(f) => draw_dc(root, f),
    }
}

/// Whether `path` names a picture format we draw.
pub fn check_extension(path: &Path) -> Result<(), Failure> {
    match ext(path).as_deref() {
        Some("svg") | Some("png") => Ok(()),
        _ => Err(Failure::Usage(format!(
            "error: cannot draw `{}`: the picture must end in .svg or .png\n",
            path.display()
        ))),
    }
}

fn ext(path: &Path) -> Option<String> {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
}

/// Renders a figure to SVG (text) or PNG bytes.
pub fn render(fig: &Figure, png: bool) -> Result<Vec<u8>, String> {
    register();
    if png {
        let mut buf = vec![0u8; (W * H * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (W, H)).into_drawing_area();
            draw(&root, fig)?;
        }
        let mut out = Vec::new();
        use image::ImageEncoder;
        image::codecs::png::PngEncoder::new(&mut out)
            .write_image(&buf, W, H, image::ColorType::Rgb8)
            .map_err(e)?;
        Ok(out)
    } else {
        let mut s = String::new();
        {
            let root = SVGBackend::with_string(&mut s, (W, H)).into_drawing_area();
            draw(&root, fig)?;
        }
        Ok(s.into_bytes())
    }
}

/// Draws `fig` into an output opened earlier (before the run).
pub fn write(out: crate::out::Output, fig: &Figure) -> Result<(), Failure> {
    let png = ext(out.path()).as_deref() == Some("png");
    let bytes = render(fig, png).map_err(|m| {
        Failure::Input(format!(
            "error: cannot draw `{}`: {m}\n",
            out.path().display()
        ))
    })?;
    let mut out = out;
    out.w().write_all(&bytes).map_err(|e| out.err(e))?;
    out.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The criterion's sign regions come from (ψ_k̂ + ψ̄)·ζ: for the paper's
    /// corollary with linear edges, ψ̄ = ζ/r̄ and ψ_k̂ = w·ζ, it holds for
    /// every ζ exactly when w ≥ −1/r̄. Here r̄ = 2 Ω: w = −0.4 holds
    /// everywhere, w = −0.6 fails everywhere except ζ = 0; a cubic
    /// ψ̄ = ζ³ against w = −1 fails for |ζ| < 1 and holds outside.
    #[test]
    fn criterion_regions_match_the_closed_form() {
        let z: Vec<f64> = (-20..=20).map(|k| k as f64 * 0.1).collect();
        let bar: Vec<f64> = z.iter().map(|v| v / 2.0).collect();
        let ok: Vec<f64> = z.iter().map(|v| -0.4 * v).collect();
        assert!(criterion_signs(&z, &bar, &ok).iter().all(|b| *b));
        let no: Vec<f64> = z.iter().map(|v| -0.6 * v).collect();
        let s = criterion_signs(&z, &bar, &no);
        for (k, v) in z.iter().enumerate() {
            assert_eq!(s[k], *v == 0.0, "ζ = {v}");
        }
        let cube: Vec<f64> = z.iter().map(|v| v * v * v).collect();
        let lin: Vec<f64> = z.iter().map(|v| -v).collect();
        let s = criterion_signs(&z, &cube, &lin);
        for (k, v) in z.iter().enumerate() {
            let expect = v.abs() >= 1.0 - 1e-12 || *v == 0.0;
            assert_eq!(s[k], expect, "ζ = {v}");
        }
        // And the picture renders, with the labels as text in the SVG.
        let fig = Figure::Criterion(CriterionFig {
            title: "criterion".into(),
            zeta: z.clone(),
            psibar: cube,
            psik: lin,
            psibar_label: "ψ_eq between p and q".into(),
            edge_label: "e1".into(),
        });
        let svg = String::from_utf8(render(&fig, false).unwrap()).unwrap();
        assert!(svg.contains("criterion holds"), "legend missing");
        assert!(svg.contains("criterion fails"), "legend missing");
        assert!(svg.contains("edge k = e1"));
        let png = render(&fig, true).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }

    #[test]
    fn tran_legend_names_clusters_not_nodes() {
        // 120 traces settling to three values.
        let times: Vec<f64> = (0..50).map(|k| k as f64 * 0.1).collect();
        let traces: Vec<Vec<f64>> = (0..120)
            .map(|i| {
                let target = [1.0, 2.0, 3.0][i % 3];
                let start = i as f64 * 0.05;
                times
                    .iter()
                    .map(|t| target + (start - target) * (-t * 2.0f64).exp())
                    .collect()
            })
            .collect();
        // Settled to 1e-3 after t = 4.9 from starts up to 6: tolerance 0.01.
        let fig = Figure::Tran(TranFig {
            title: "t".into(),
            times,
            names: (0..120).map(|i| format!("n{i}")).collect(),
            traces,
            cluster_tol: 0.01,
            ..TranFig::default()
        });
        let svg = String::from_utf8(render(&fig, false).unwrap()).unwrap();
        assert_eq!(
            svg.matches("cluster ").count(),
            3,
            "one legend entry per cluster"
        );
        assert!(svg.contains("40 nodes"));
    }
}
