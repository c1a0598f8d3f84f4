//! The `dsmc sweep` and `dsmc merge` commands: their flags and exit statuses.

use super::SweepError;
use super::execute::{Options, execute};
use super::merge::merge;
use super::merge::merge_inputs;
use super::plan::bad;
use super::plan::{Shard, plan};
use super::summary::write_summary;
use crate::scene::SceneError;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// Scene file with a "sweep" object (lists or ranges of parameters).
    #[arg(long)]
    pub config: PathBuf,
    /// Output directory: points/NAME.json and the summary.
    #[arg(long, default_value = "sweep-out")]
    pub out_dir: PathBuf,
    /// K/N: run only the K-th (1-based) of N slices of the points (index % N == K - 1).
    #[arg(long)]
    pub shard: Option<String>,
    /// Rerun points whose result exists.
    #[arg(long)]
    pub force: bool,
    /// No progress lines and no warnings on standard error.
    #[arg(long)]
    pub quiet: bool,
    /// Worker threads for the whole sweep (default: all cores). Results do not depend on it.
    #[arg(long, value_parser = crate::cli::whole_number::<usize>)]
    pub threads: Option<usize>,
}

#[derive(clap::Args, Debug)]
pub struct MergeArgs {
    /// Summary files (JSON) of shards, or sweep output directories.
    pub inputs: Vec<PathBuf>,
    /// Output: a directory (gets summary.json and summary.csv) or a file X.json (gets X.json and X.csv).
    #[arg(long)]
    pub out: PathBuf,
}

/// `dsmc sweep`: exit status 0 when every point of the slice is complete, 2 on bad input
/// (nothing written), 1 when a point failed or the sweep was stopped.
pub fn sweep_command(a: &SweepArgs) -> u8 {
    match sweep_main(a) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("dsmc sweep: {e}");
            e.exit_status()
        }
    }
}

fn sweep_main(a: &SweepArgs) -> Result<u8, SweepError> {
    let bad_input = |e: SceneError| SweepError::BadInput(e.to_string());
    let text = std::fs::read_to_string(&a.config).map_err(|e| {
        SweepError::BadInput(format!(
            "flag --config = {}: cannot be read ({e})",
            a.config.display()
        ))
    })?;
    let shard = a
        .shard
        .as_deref()
        .map(Shard::parse)
        .transpose()
        .map_err(bad_input)?;
    if a.threads == Some(0) {
        return Err(bad_input(bad("flag --threads", 0, "at least 1")));
    }
    let plan = plan(&text).map_err(bad_input)?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        if let Err(e) = signal_hook::flag::register(sig, stop.clone()) {
            eprintln!("dsmc sweep: warning: cannot watch signal {sig}: {e}");
        }
    }
    let opt = Options {
        out_dir: a.out_dir.clone(),
        shard,
        force: a.force,
        quiet: a.quiet,
        threads: a.threads,
        command: std::env::args().collect(),
        config: a.config.display().to_string(),
    };
    let out = execute(&plan, &opt, &stop)?;
    if !a.quiet {
        eprintln!(
            "dsmc sweep: {} points: {} run, {} skipped, {} incomplete; summary {} and {}",
            out.ran + out.skipped,
            out.ran,
            out.skipped,
            out.incomplete.len(),
            out.summary_json.display(),
            out.summary_csv.display()
        );
    }
    if !out.incomplete.is_empty() {
        eprintln!(
            "dsmc sweep: incomplete points (rerun the same command to resume): {}",
            out.incomplete.join(", ")
        );
        return Ok(1);
    }
    Ok(0)
}

/// `dsmc merge`: exit status 0 on success, 2 on bad input (unreadable or mismatched inputs,
/// points missing; nothing written), 1 when writing fails.
pub fn merge_command(a: &MergeArgs) -> u8 {
    match merge_main(a) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("dsmc merge: {e}");
            e.exit_status()
        }
    }
}

fn merge_main(a: &MergeArgs) -> Result<(), SweepError> {
    let mut summaries = Vec::new();
    for input in &a.inputs {
        for path in merge_inputs(input)? {
            let name = path.display().to_string();
            let text = std::fs::read_to_string(&path).map_err(|e| {
                SweepError::BadInput(format!("merge input {name}: cannot be read ({e})"))
            })?;
            let v: Value = crate::json::parse(&text).map_err(|e| {
                SweepError::BadInput(format!("merge input {name}: not a summary (JSON: {e})"))
            })?;
            summaries.push((name, v));
        }
    }
    let merged = merge(&summaries)?;
    let (dir, stem) = match a.out.extension().and_then(|e| e.to_str()) {
        Some("json") => (
            a.out
                .parent()
                .filter(|d| !d.as_os_str().is_empty())
                .unwrap_or(Path::new("."))
                .to_path_buf(),
            a.out
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_else(|| "summary".into()),
        ),
        _ => (a.out.clone(), "summary".to_string()),
    };
    std::fs::create_dir_all(&dir).map_err(|e| {
        SweepError::BadInput(format!(
            "flag --out = {}: cannot be created ({e})",
            a.out.display()
        ))
    })?;
    let (j, c) = write_summary(&dir, &stem, &merged).map_err(SweepError::Failure)?;
    eprintln!(
        "dsmc merge: {} points from {} summaries -> {} and {}",
        merged["rows"].as_array().map_or(0, Vec::len),
        summaries.len(),
        j.display(),
        c.display()
    );
    Ok(())
}
