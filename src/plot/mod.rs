//! `dsmc plot FILE [--out DIR]`: the SVG figures a physicist looks at, of a result file
//! (`dsmc-result/1`, DSMC or MD) or of a sweep summary (`dsmc-sweep/2` or `/1`, JSON or CSV).
//!
//! Where each part lives: `chart.rs` (panels of lines, points with error bars and shaded spans,
//! with axis labels and a legend), `result.rs` (the figures of one run), `summary.rs` (every
//! measured quantity of a sweep against its swept parameters, with the theory columns).
//! Figures whose data a file does not hold (a VACF, distributions) are skipped with a note on
//! standard error. Bad input (not a result or summary file) is exit status 2, nothing written.

mod chart;
mod result;
mod summary;

use serde_json::Value;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct PlotArgs {
    /// A result file (dsmc-result/1) or a sweep summary (summary.json or summary.csv).
    pub input: PathBuf,
    /// Directory of the SVG files (created if missing); default: beside the input.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No notes on standard error.
    #[arg(long)]
    pub quiet: bool,
}

/// Why plotting failed: bad input (exit status 2) or a failure writing (exit status 1).
#[derive(Clone, Debug, PartialEq)]
pub enum PlotError {
    BadInput(String),
    Failure(String),
}

impl std::fmt::Display for PlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlotError::BadInput(s) => write!(f, "bad input: {s}"),
            PlotError::Failure(s) => write!(f, "failed: {s}"),
        }
    }
}

/// What was drawn: the files written and what was skipped (and why).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Plotted {
    pub written: Vec<PathBuf>,
    pub skipped: Vec<String>,
}

/// What a file holds, read and recognised.
pub enum Input {
    Result(Value),
    Summary(Value),
}

/// Reads and recognises a plot input: a result (JSON, schema `dsmc-result/1`), a sweep summary
/// (JSON, schema `dsmc-sweep/2` or `/1`, or the CSV `dsmc sweep` writes beside it).
pub fn read_input(path: &Path) -> Result<Input, PlotError> {
    let name = path.display();
    let text = std::fs::read_to_string(path)
        .map_err(|e| PlotError::BadInput(format!("{name}: cannot be read ({e})")))?;
    let what = "not a dsmc result file or sweep summary";
    if crate::sweep::READABLE_SUMMARY_SCHEMAS
        .iter()
        .any(|s| text.starts_with(&format!("# {s} ")))
    {
        return summary::from_csv(&text)
            .map(Input::Summary)
            .map_err(|e| PlotError::BadInput(format!("{name}: {what} ({e})")));
    }
    let v: Value = crate::json::parse(&text)
        .map_err(|e| PlotError::BadInput(format!("{name}: {what} (JSON: {e})")))?;
    match v["schema"].as_str() {
        Some("dsmc-result/1") => Ok(Input::Result(v)),
        Some(s) if crate::sweep::READABLE_SUMMARY_SCHEMAS.contains(&s) => Ok(Input::Summary(v)),
        _ => Err(PlotError::BadInput(format!(
            "{name}: {what} (schema {}, expected \"dsmc-result/1\" or \"{}\")",
            v["schema"],
            crate::sweep::SUMMARY_SCHEMA
        ))),
    }
}

/// Draws the figures of `input` into `dir` (which must exist).
pub fn plot(input: &Input, dir: &Path) -> Result<Plotted, PlotError> {
    match input {
        Input::Result(v) => result::figures(v, dir),
        Input::Summary(v) => summary::figures(v, dir),
    }
}

/// `dsmc plot`: exit status 0 on success, 2 on bad input (nothing written), 1 when drawing or
/// writing fails.
pub fn plot_command(a: &PlotArgs) -> u8 {
    match plot_main(a) {
        Ok(p) => {
            if !a.quiet {
                for s in &p.skipped {
                    eprintln!("dsmc plot: note: {s}");
                }
                for w in &p.written {
                    eprintln!("dsmc plot: wrote {}", w.display());
                }
            }
            0
        }
        Err(e) => {
            eprintln!("dsmc plot: {e}");
            match e {
                PlotError::BadInput(_) => 2,
                PlotError::Failure(_) => 1,
            }
        }
    }
}

fn plot_main(a: &PlotArgs) -> Result<Plotted, PlotError> {
    let input = read_input(&a.input)?;
    let dir = match &a.out {
        Some(d) => d.clone(),
        None => a
            .input
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .map_or_else(|| PathBuf::from("."), Path::to_path_buf),
    };
    std::fs::create_dir_all(&dir).map_err(|e| {
        PlotError::BadInput(format!(
            "flag --out = {}: cannot be created ({e})",
            dir.display()
        ))
    })?;
    plot(&input, &dir)
}

/// Numbers of a JSON array (`None` entries for nulls); empty when it is not an array.
pub(crate) fn numbers(v: &Value) -> Vec<Option<f64>> {
    v.as_array()
        .map(|a| a.iter().map(Value::as_f64).collect())
        .unwrap_or_default()
}

/// Writes one figure: drawn to a temporary file beside the target, then renamed (no reader
/// sees half a figure).
pub(crate) fn write_figure(
    dir: &Path,
    file: &str,
    title: &str,
    panels: &[chart::Panel],
    out: &mut Plotted,
) -> Result<(), PlotError> {
    let path = dir.join(file);
    let tmp = dir.join(format!(".{file}.{}.tmp", std::process::id()));
    chart::draw(&tmp, title, panels).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        PlotError::Failure(e)
    })?;
    std::fs::rename(&tmp, &path)
        .map_err(|e| PlotError::Failure(format!("cannot write {}: {e}", path.display())))?;
    out.written.push(path);
    Ok(())
}
