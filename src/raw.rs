//! Tables of results: CSV (the default) and ngspice rawfiles, written row by
//! row as they are produced, plus a reader for both (for `sncircuit plot`).
//!
//! CSV: a header row, one row per sample, numbers in the shortest form that
//! reads back to the same f64. A run that stopped early ends with a comment
//! line `# partial: …`.
//!
//! Rawfile: the layout ngspice's `write` command produces (docs/output.md):
//! `Title:`, `Date:`, `Plotname:`, `Flags: real`, `No. Variables:`,
//! `No. Points:`, `Variables:` (index, name, type), then `Values:` (ASCII,
//! 17 significant digits) or `Binary:` (little-endian f64, one point after
//! another). The point count is written when the run ends (patched in place;
//! to a pipe the rawfile is held in memory and written at the end). A partial
//! run says so in its `Title:`.

use crate::cli::RawFormat;
use crate::out::{Failure, Output};
use sncircuit_model::family::num;
use std::path::Path;

/// An ngspice variable type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarType {
    Time,
    Voltage,
    Current,
    NoType,
}

impl VarType {
    /// The type's name in a rawfile's `Variables:` section (and in the
    /// JSON summaries).
    pub fn name(self) -> &'static str {
        match self {
            VarType::Time => "time",
            VarType::Voltage => "voltage",
            VarType::Current => "current",
            VarType::NoType => "notype",
        }
    }
    fn parse(s: &str) -> VarType {
        match s {
            "time" => VarType::Time,
            "voltage" => VarType::Voltage,
            "current" => VarType::Current,
            _ => VarType::NoType,
        }
    }
}

/// A column: its CSV header, its rawfile name and type.
#[derive(Debug, Clone)]
pub struct Column {
    pub csv: String,
    pub raw: String,
    pub kind: VarType,
}

impl Column {
    pub fn new(csv: impl Into<String>, raw: impl Into<String>, kind: VarType) -> Column {
        Column {
            csv: csv.into(),
            raw: raw.into(),
            kind,
        }
    }
    /// `V(name)` in the CSV, `v(name)` in the rawfile, as ngspice names them.
    pub fn node(name: &str) -> Column {
        Column::new(
            format!("V({name})"),
            format!("v({})", name.to_ascii_lowercase()),
            VarType::Voltage,
        )
    }
    /// `I(name)` in the CSV, `i(name)` in the rawfile, typed `current`: the
    /// branch current of voltage source `name` (as `dc NETLIST` and ngspice
    /// name it).
    pub fn current(name: &str) -> Column {
        Column::new(
            format!("I({name})"),
            format!("i({})", name.to_ascii_lowercase()),
            VarType::Current,
        )
    }
}

/// The format of an output, from its extension and `--raw-format`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Csv,
    Raw(RawFormat),
}

impl Format {
    pub fn of(path: Option<&Path>, raw: RawFormat) -> Format {
        match path.and_then(|p| p.extension()).and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("raw") => Format::Raw(raw),
            _ => Format::Csv,
        }
    }
}

const TITLE_WIDTH: usize = 160;
const COUNT_WIDTH: usize = 20;

/// A table being written.
pub struct Table {
    out: Output,
    format: Format,
    ncols: usize,
    points: usize,
    /// Rawfile: byte offsets of the padded title and point count (when the
    /// output can seek), or the whole file held until the end.
    title_at: u64,
    count_at: u64,
    title: String,
    header: Option<(String, String)>,
    held: Option<Vec<u8>>,
    buf: String,
    /// The header, written with the first row (or at the end): a run that
    /// fails before its first row writes nothing, not even to stdout.
    pending: Option<Vec<u8>>,
}

fn pad(s: &str, w: usize) -> String {
    let mut t: String = s.chars().filter(|c| *c != '\n').collect();
    while t.len() > w {
        t.pop();
    }
    format!("{t:<w$}")
}

/// A C-style `%.16e` (17 significant digits, `e+00` exponent), as ngspice
/// writes ASCII rawfiles.
pub fn c_exp(x: f64) -> String {
    let s = format!("{x:.16e}");
    let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
    let e: i32 = e.parse().unwrap_or(0);
    format!(
        "{m}e{}{:02}",
        if e < 0 { '-' } else { '+' },
        e.unsigned_abs()
    )
}

/// `Date:` as ngspice prints it (asctime). From SOURCE_DATE_EPOCH when set,
/// else the epoch: the same input gives the same bytes out.
fn date() -> String {
    let t: i64 = std::env::var("SOURCE_DATE_EPOCH")
        .ok()
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(0);
    let days = t.div_euclid(86400);
    let secs = t.rem_euclid(86400);
    // Civil from days (H. Hinnant's algorithm).
    let z = days + 719468;
    let era = z.div_euclid(146097);
    let doe = z - era * 146097;
    let yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    let wd = ["Thu", "Fri", "Sat", "Sun", "Mon", "Tue", "Wed"][days.rem_euclid(7) as usize];
    let mon = [
        "Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec",
    ][(m - 1) as usize];
    format!(
        "{wd} {mon} {d:>2} {:02}:{:02}:{:02}  {y}",
        secs / 3600,
        secs / 60 % 60,
        secs % 60
    )
}

impl Table {
    /// Starts a table on an opened output: writes the header.
    pub fn start(
        out: Output,
        format: Format,
        title: &str,
        plotname: &str,
        cols: &[Column],
    ) -> Result<Table, Failure> {
        let mut t = Table {
            format,
            ncols: cols.len(),
            points: 0,
            title_at: 0,
            count_at: 0,
            title: title.to_string(),
            header: None,
            held: None,
            buf: String::new(),
            pending: None,
            out,
        };
        match format {
            Format::Csv => {
                let head: Vec<String> = cols.iter().map(|c| csv_field(&c.csv)).collect();
                t.pending = Some(format!("{}\n", head.join(",")).into_bytes());
            }
            Format::Raw(enc) => {
                let before = "Title: ";
                let mid = format!(
                    "\nDate: {}\nPlotname: {plotname}\nFlags: real\nNo. Variables: {}\nNo. Points: ",
                    date(),
                    cols.len()
                );
                let mut vars = String::from("\nVariables:\n");
                for (k, c) in cols.iter().enumerate() {
                    vars.push_str(&format!("\t{k}\t{}\t{}\n", c.raw, c.kind.name()));
                }
                vars.push_str(match enc {
                    RawFormat::Ascii => "Values:\n",
                    RawFormat::Binary => "Binary:\n",
                });
                if t.out.can_seek() {
                    t.title_at = before.len() as u64;
                    t.count_at = (before.len() + TITLE_WIDTH + mid.len()) as u64;
                    let h = format!(
                        "{before}{}{mid}{}{vars}",
                        pad(title, TITLE_WIDTH),
                        pad("0", COUNT_WIDTH)
                    );
                    t.pending = Some(h.into_bytes());
                } else {
                    t.header = Some((mid, vars));
                    t.held = Some(Vec::new());
                }
            }
        }
        Ok(t)
    }

    fn write(&mut self, b: &[u8]) -> Result<(), Failure> {
        if let Some(p) = self.pending.take() {
            self.write(&p)?;
        }
        if let Some(h) = &mut self.held {
            h.extend_from_slice(b);
            return Ok(());
        }
        let r = self.out.w().write_all(b);
        r.map_err(|e| self.out.err(e))
    }

    /// Writes one row (`ncols` values).
    pub fn row(&mut self, vals: &[f64]) -> Result<(), Failure> {
        debug_assert_eq!(vals.len(), self.ncols);
        let mut s = std::mem::take(&mut self.buf);
        s.clear();
        match self.format {
            Format::Csv => {
                for (k, v) in vals.iter().enumerate() {
                    if k > 0 {
                        s.push(',');
                    }
                    s.push_str(&num(*v));
                }
                s.push('\n');
                self.write(s.as_bytes())?;
            }
            Format::Raw(RawFormat::Ascii) => {
                for (k, v) in vals.iter().enumerate() {
                    if k == 0 {
                        s.push_str(&format!(" {}\t{}\n", self.points, c_exp(*v)));
                    } else {
                        s.push_str(&format!("\t{}\n", c_exp(*v)));
                    }
                }
                s.push('\n');
                self.write(s.as_bytes())?;
            }
            Format::Raw(RawFormat::Binary) => {
                let mut b = Vec::with_capacity(8 * vals.len());
                for v in vals {
                    b.extend_from_slice(&v.to_le_bytes());
                }
                self.write(&b)?;
            }
        }
        self.buf = s;
        self.points += 1;
        Ok(())
    }

    /// Rows written so far.
    pub fn points(&self) -> usize {
        self.points
    }

    /// Ends the table; `partial` (why the run stopped early) is recorded in
    /// the file. Commits the output.
    pub fn finish(mut self, partial: Option<&str>) -> Result<(), Failure> {
        self.write(&[])?;
        let title = match partial {
            Some(why) => format!("{} (partial: {why})", self.title),
            None => self.title.clone(),
        };
        match self.format {
            Format::Csv => {
                if let Some(why) = partial {
                    let line = format!("# partial: {why}\n");
                    self.write(line.as_bytes())?;
                }
            }
            Format::Raw(_) => {
                if let Some(data) = self.held.take() {
                    let (mid, vars) = self.header.take().unwrap_or_default();
                    let h = format!("Title: {title}{mid}{}{vars}", self.points);
                    let w = self.out.w();
                    let r = w.write_all(h.as_bytes()).and_then(|_| w.write_all(&data));
                    r.map_err(|e| self.out.err(e))?;
                } else {
                    let count = pad(&self.points.to_string(), COUNT_WIDTH);
                    let tl = pad(&title, TITLE_WIDTH);
                    let (ta, ca) = (self.title_at, self.count_at);
                    let r = self
                        .out
                        .patch(ca, count.as_bytes())
                        .and_then(|_| self.out.patch(ta, tl.as_bytes()));
                    r.map_err(|e| self.out.err(e))?;
                }
            }
        }
        self.out.finish()
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

// ---------------------------------------------------------------------------
// Reading.

/// A table read back: column names and types, and the values by column.
#[derive(Debug, Clone, Default)]
pub struct Data {
    pub names: Vec<String>,
    pub kinds: Vec<VarType>,
    pub columns: Vec<Vec<f64>>,
    /// The `# partial:` line or the rawfile title's note, if any.
    pub partial: Option<String>,
    pub title: String,
}

fn bad(path: &Path, what: impl std::fmt::Display) -> Failure {
    Failure::Input(format!(
        "error: {}: {what}\n  = help: `sncircuit plot` reads the CSV and rawfiles that `tran` and `dc` write\n",
        path.display()
    ))
}

/// Reads a CSV or rawfile written by sncircuit (or a real-valued ngspice
/// rawfile).
pub fn read(path: &Path) -> Result<Data, Failure> {
    let bytes = read_regular(path)?;
    if bytes.starts_with(b"Title:") {
        read_raw(path, &bytes)
    } else {
        read_csv(path, &bytes)
    }
}

/// Reads a regular file of at most 4 GiB (a FIFO or device would block or
/// never end).
fn read_regular(path: &Path) -> Result<Vec<u8>, Failure> {
    let m = std::fs::metadata(path).map_err(|e| bad(path, format!("cannot read it: {e}")))?;
    if !m.is_file() {
        return Err(bad(path, "not a regular file"));
    }
    if m.len() > 4 << 30 {
        return Err(bad(path, "larger than 4 GiB"));
    }
    std::fs::read(path).map_err(|e| bad(path, format!("cannot read it: {e}")))
}

fn read_csv(path: &Path, bytes: &[u8]) -> Result<Data, Failure> {
    let text = std::str::from_utf8(bytes).map_err(|_| bad(path, "not UTF-8 text"))?;
    let mut d = Data::default();
    let mut lines = text.lines().enumerate();
    let Some((_, head)) = lines.next() else {
        return Err(bad(path, "empty file"));
    };
    d.names = head
        .split(',')
        .map(|s| s.trim_matches('"').to_string())
        .collect();
    d.kinds = d
        .names
        .iter()
        .map(|n| {
            if n == "time" {
                VarType::Time
            } else if n.starts_with("V(") {
                VarType::Voltage
            } else if n.starts_with("I(") || n == "mu" {
                VarType::Current
            } else {
                VarType::NoType
            }
        })
        .collect();
    d.columns = vec![Vec::new(); d.names.len()];
    for (ln, line) in lines {
        if let Some(c) = line.strip_prefix('#') {
            if let Some(p) = c.trim().strip_prefix("partial:") {
                d.partial = Some(p.trim().to_string());
            }
            continue;
        }
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != d.names.len() {
            return Err(bad(
                path,
                format!(
                    "line {}: {} fields, the header has {}",
                    ln + 1,
                    f.len(),
                    d.names.len()
                ),
            ));
        }
        for (k, x) in f.iter().enumerate() {
            let v: f64 = x.trim().parse().map_err(|_| {
                bad(
                    path,
                    format!("line {}:{}: `{x}` is not a number", ln + 1, k + 1),
                )
            })?;
            d.columns[k].push(v);
        }
    }
    Ok(d)
}

fn read_raw(path: &Path, bytes: &[u8]) -> Result<Data, Failure> {
    let mut d = Data::default();
    let mut pos = 0usize;
    let mut nvars = 0usize;
    let mut npoints = 0usize;
    let mut line_no = 0usize;
    let next_line = |pos: &mut usize| -> Option<String> {
        if *pos >= bytes.len() {
            return None;
        }
        let end = bytes[*pos..]
            .iter()
            .position(|b| *b == b'\n')
            .map(|k| *pos + k)
            .unwrap_or(bytes.len());
        let l = String::from_utf8_lossy(&bytes[*pos..end]).into_owned();
        *pos = (end + 1).min(bytes.len());
        Some(l)
    };
    let binary;
    loop {
        line_no += 1;
        let Some(l) = next_line(&mut pos) else {
            return Err(bad(path, "the rawfile ends before its values"));
        };
        let (key, val) = l.split_once(':').unwrap_or((l.as_str(), ""));
        match key.trim() {
            "Title" => d.title = val.trim().to_string(),
            "No. Variables" => {
                nvars = val
                    .trim()
                    .parse()
                    .map_err(|_| bad(path, format!("line {line_no}: bad variable count `{val}`")))?
            }
            "No. Points" => {
                npoints = val
                    .trim()
                    .parse()
                    .map_err(|_| bad(path, format!("line {line_no}: bad point count `{val}`")))?
            }
            "Flags" if val.contains("complex") => {
                return Err(bad(path, "complex rawfiles (AC analyses) are not plotted"))
            }
            "Variables" => {
                for _ in 0..nvars {
                    line_no += 1;
                    let v = next_line(&mut pos)
                        .ok_or_else(|| bad(path, "the variable list is cut short"))?;
                    let f: Vec<&str> = v.split_whitespace().collect();
                    if f.len() < 3 {
                        return Err(bad(path, format!("line {line_no}: bad variable `{v}`")));
                    }
                    d.names.push(f[1].to_string());
                    d.kinds.push(VarType::parse(f[2]));
                }
            }
            "Values" => {
                binary = false;
                break;
            }
            "Binary" => {
                binary = true;
                break;
            }
            _ => {}
        }
    }
    if nvars == 0 || d.names.len() != nvars {
        return Err(bad(path, "the rawfile lists no variables"));
    }
    if let Some(k) = d.title.find("(partial: ") {
        d.partial = Some(d.title[k + 10..].trim_end_matches(')').to_string());
    }
    d.columns = vec![Vec::with_capacity(npoints); nvars];
    if binary {
        let need = npoints * nvars * 8;
        if bytes.len() - pos < need {
            return Err(bad(
                path,
                format!(
                    "the binary data holds {} bytes, {npoints} points of {nvars} variables need {need}",
                    bytes.len() - pos
                ),
            ));
        }
        for k in 0..npoints * nvars {
            let b: [u8; 8] = bytes[pos + 8 * k..pos + 8 * k + 8]
                .try_into()
                .expect("8 bytes");
            d.columns[k % nvars].push(f64::from_le_bytes(b));
        }
    } else {
        let text = String::from_utf8_lossy(&bytes[pos..]);
        for (k, tok) in text.split_whitespace().enumerate() {
            // Each point starts with its index.
            if k % (nvars + 1) != 0 {
                let v: f64 = tok
                    .parse()
                    .map_err(|_| bad(path, format!("`{tok}` is not a number")))?;
                d.columns[k % (nvars + 1) - 1].push(v);
            }
        }
        if d.columns[nvars - 1].len() != npoints {
            return Err(bad(
                path,
                format!(
                    "{} points read, the header says {npoints}",
                    d.columns[nvars - 1].len()
                ),
            ));
        }
    }
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn c_style_exponent() {
        assert_eq!(c_exp(0.0), "0.0000000000000000e+00");
        assert_eq!(c_exp(-0.0078125), "-7.8125000000000000e-03");
        assert_eq!(c_exp(1e100), "1.0000000000000000e+100");
        // 17 significant digits read back exactly.
        let x = 0.1 + 0.2;
        assert_eq!(c_exp(x).parse::<f64>().unwrap(), x);
    }

    #[test]
    fn date_is_asctime() {
        std::env::remove_var("SOURCE_DATE_EPOCH");
        assert_eq!(date(), "Thu Jan  1 00:00:00  1970");
    }

    /// Writes a table in each format and reads it back: every value must
    /// come back bit for bit (CSV uses the shortest round-trip form, ASCII
    /// raw 17 digits, binary raw the bytes).
    #[test]
    fn round_trip_every_format() {
        let d = tempfile::tempdir().unwrap();
        let cols = [
            Column::new("time", "time", VarType::Time),
            Column::node("a"),
        ];
        let rows: Vec<[f64; 2]> = (0..7)
            .map(|k| [k as f64 * 0.1, (k as f64 * 0.37).sin() * 1e-3 - 1.0 / 3.0])
            .collect();
        for (fmt, name) in [
            (Format::Csv, "t.csv"),
            (Format::Raw(RawFormat::Ascii), "a.raw"),
            (Format::Raw(RawFormat::Binary), "b.raw"),
        ] {
            let p = d.path().join(name);
            let o = Output::open(Some(&p), &[]).unwrap();
            let mut t = Table::start(o, fmt, "test", "Transient Analysis", &cols).unwrap();
            for r in &rows {
                t.row(r).unwrap();
            }
            t.finish(Some("stopped at t = 0.6")).unwrap();
            let back = read(&p).unwrap();
            assert_eq!(back.columns.len(), 2, "{name}");
            assert_eq!(back.columns[0].len(), rows.len(), "{name}");
            for (k, r) in rows.iter().enumerate() {
                assert_eq!(back.columns[0][k], r[0], "{name}");
                assert_eq!(back.columns[1][k], r[1], "{name}");
            }
            assert_eq!(
                back.partial.as_deref(),
                Some("stopped at t = 0.6"),
                "{name}"
            );
        }
    }
}
