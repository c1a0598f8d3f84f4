//! Command-line plumbing that is not physics: the atomic result sink and the progress bar.

use crate::dsmc::Control;
use crate::scene::Scene;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::Duration;

/// Where the result goes: standard output, or a file written atomically (a temporary file in
/// the same directory, created before the run so that an unwritable path fails at once, then
/// renamed over the target).
pub struct OutputSink {
    target: Option<(PathBuf, PathBuf)>,
}

impl OutputSink {
    pub fn open(path: Option<&Path>) -> Result<OutputSink, String> {
        let Some(path) = path else {
            return Ok(OutputSink { target: None });
        };
        let name = path
            .file_name()
            .ok_or_else(|| format!("flag --out = {}: not a file path", path.display()))?;
        let dir = path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let tmp = dir.join(format!(
            ".{}.{}.tmp",
            name.to_string_lossy(),
            std::process::id()
        ));
        std::fs::File::create(&tmp)
            .map_err(|e| format!("flag --out = {}: cannot be written ({e})", path.display()))?;
        Ok(OutputSink {
            target: Some((path.to_path_buf(), tmp)),
        })
    }

    /// Removes the temporary file (bad input found late: no result file at all).
    pub fn discard(self) {
        if let Some((_, tmp)) = self.target {
            let _ = std::fs::remove_file(tmp);
        }
    }

    pub fn write(self, v: &serde_json::Value) -> std::io::Result<()> {
        let text = serde_json::to_string_pretty(v)? + "\n";
        match self.target {
            None => match std::io::stdout().lock().write_all(text.as_bytes()) {
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
                r => r,
            },
            Some((path, tmp)) => {
                let mut f = std::fs::File::create(&tmp)?;
                f.write_all(text.as_bytes())?;
                f.sync_all()?;
                std::fs::rename(&tmp, &path)
            }
        }
    }
}

/// Collisions a scene will perform (for the progress bar).
pub fn expected_collisions(scene: &Scene) -> u64 {
    (scene.replicas as f64
        * scene.particles as f64
        * 0.5
        * (scene.transient + scene.collisions_per_particle)) as u64
}

/// Runs `f` while a progress bar on standard error follows `ctl.collisions`.
pub fn with_progress<T: Send>(
    show: bool,
    total: u64,
    ctl: &Control,
    f: impl FnOnce() -> T + Send,
) -> T {
    if !show {
        return f();
    }
    let bar = indicatif::ProgressBar::new(total.max(1));
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {percent}% {msg} (eta {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let done = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|s| {
        s.spawn(|| {
            while !done.load(Ordering::Relaxed) {
                let c = ctl.collisions.load(Ordering::Relaxed);
                bar.set_position(c.min(total));
                bar.set_message(format!("{:.2e} collisions", c as f64));
                std::thread::sleep(Duration::from_millis(200));
            }
            bar.finish_and_clear();
        });
        let out = f();
        done.store(true, Ordering::Relaxed);
        out
    })
}
