//! Command-line plumbing that is not physics: whole-number flags, the atomic result sink and the
//! progress bar.

use crate::dsmc::Control;
use crate::scene::Scene;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::Duration;

/// Parses a whole-number flag in a physicist's notation: digits, optionally grouped by `_`
/// (`100_000`), optionally with a sign and a non-negative power of ten (`1e5`, `3E4`). A
/// decimal point (`1.5e3`, `2.0`) or a negative power is refused, as is a value outside `T`:
/// a whole-number flag is written as one. For `clap`'s `value_parser`; clap's message then
/// names the flag and the value, and the exit status is 2 (bad input).
pub fn whole_number<T: TryFrom<i128>>(text: &str) -> Result<T, String> {
    const FORMS: &str = "write a whole number: 100000, 100_000 or 1e5";
    let t = text.trim();
    let (neg, body) = match t.as_bytes().first() {
        Some(b'-') => (true, &t[1..]),
        Some(b'+') => (false, &t[1..]),
        _ => (false, t),
    };
    let (mantissa, exponent) = match body.find(['e', 'E']) {
        Some(i) => (&body[..i], Some(&body[i + 1..])),
        None => (body, None),
    };
    let digits = |s: &str| -> Option<i128> {
        // `_` only between digits
        let ok = !s.is_empty()
            && !s.starts_with('_')
            && !s.ends_with('_')
            && !s.contains("__")
            && s.chars().all(|c| c.is_ascii_digit() || c == '_');
        if !ok {
            return None;
        }
        s.chars().filter(|c| *c != '_').try_fold(0i128, |n, c| {
            n.checked_mul(10)?.checked_add(c as i128 - '0' as i128)
        })
    };
    let not_whole = || format!("not a whole number ({FORMS})");
    let m = digits(mantissa).ok_or_else(not_whole)?;
    let e = match exponent {
        None => 0,
        Some(x) => {
            let x = x.strip_prefix('+').unwrap_or(x);
            u32::try_from(digits(x).ok_or_else(not_whole)?).map_err(|_| not_whole())?
        }
    };
    let too_large = || "too large".to_string();
    let v = 10i128
        .checked_pow(e)
        .and_then(|p| m.checked_mul(p))
        .ok_or_else(too_large)?;
    let v = if neg { -v } else { v };
    T::try_from(v).map_err(|_| {
        if neg {
            "must not be negative".to_string()
        } else {
            too_large()
        }
    })
}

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
        let text = crate::json::to_string_pretty(v)? + "\n";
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

/// Collisions a scene will perform (for the progress bar): the whole run with its transient
/// (the floor of an automatic one), and the window alone.
pub fn expected_collisions(scene: &Scene) -> Expected {
    let per = scene.replicas as f64 * scene.particles as f64 * 0.5;
    Expected {
        total: (per * (scene.transient_floor() + scene.collisions_per_particle)) as u64,
        window: (per * scene.collisions_per_particle) as u64,
        auto_transient: scene.transient.fixed().is_none(),
    }
}

/// What the progress bar expects.
#[derive(Clone, Copy, Debug)]
pub struct Expected {
    pub total: u64,
    pub window: u64,
    /// The transient's length is found while running: the bar's end moves with it.
    pub auto_transient: bool,
}

impl Expected {
    /// The bar's length after `done` collisions, the window having opened at `opened` (`1 +`
    /// collisions, 0 while an automatic transient runs).
    pub fn length(&self, done: u64, opened: u64) -> u64 {
        if !self.auto_transient {
            self.total
        } else if opened > 0 {
            opened - 1 + self.window
        } else {
            self.total.max(done + self.window)
        }
    }
}

/// Runs `f` while a progress bar on standard error follows `ctl.collisions`.
pub fn with_progress<T: Send>(
    show: bool,
    expected: Expected,
    ctl: &Control,
    f: impl FnOnce() -> T + Send,
) -> T {
    if !show {
        return f();
    }
    let bar = indicatif::ProgressBar::new(expected.total.max(1));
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
                let opened = ctl.window_opened_at.load(Ordering::Relaxed);
                let total = expected.length(c, opened).max(1);
                bar.set_length(total);
                bar.set_position(c.min(total));
                if expected.auto_transient && opened == 0 {
                    bar.set_message(format!("{:.2e} collisions, automatic transient", c as f64));
                } else {
                    bar.set_message(format!("{:.2e} collisions", c as f64));
                }
                std::thread::sleep(Duration::from_millis(200));
            }
            bar.finish_and_clear();
        });
        let out = f();
        done.store(true, Ordering::Relaxed);
        out
    })
}

#[cfg(test)]
mod tests {
    use super::whole_number;

    /// Regression (a reviewer's finding): the bar assumed the automatic transient's floor, so
    /// it sat at 100 % through a long transient. Its end now moves with the transient and is
    /// fixed when the window opens.
    #[test]
    fn the_progress_bar_follows_an_automatic_transient() {
        let e = super::Expected {
            total: 120,
            window: 100,
            auto_transient: true,
        };
        assert_eq!(e.length(0, 0), 120);
        assert_eq!(
            e.length(500, 0),
            600,
            "a long transient: the window still ahead"
        );
        assert_eq!(e.length(700, 501), 600, "the window opened after 500");
        let fixed = super::Expected {
            auto_transient: false,
            ..e
        };
        assert_eq!(fixed.length(500, 0), 120);
    }

    #[test]
    fn whole_numbers_in_a_physicists_notation() {
        let ok = |s: &str| whole_number::<i64>(s).unwrap();
        assert_eq!(ok("100000"), 100_000);
        assert_eq!(ok("100_000"), 100_000);
        assert_eq!(ok("1e5"), 100_000);
        assert_eq!(ok("1E5"), 100_000);
        assert_eq!(ok("1e+5"), 100_000);
        assert_eq!(ok("25e3"), 25_000);
        assert_eq!(ok("1_000e3"), 1_000_000);
        assert_eq!(ok("0"), 0);
        assert_eq!(ok("-5"), -5);
        assert_eq!(ok("+7"), 7);
        assert_eq!(whole_number::<u64>("18446744073709551615"), Ok(u64::MAX));
        for bad in [
            "1.5e3", "2.0", "1.5", "1e-3", "abc", "", "_1", "1_", "1__0", "1e", "e5", "0x10",
            "1 000", "1e5.0", "inf", "NaN",
        ] {
            let e = whole_number::<i64>(bad).unwrap_err();
            assert!(e.contains("whole number"), "{bad:?}: {e}");
        }
        assert!(whole_number::<u64>("-1").unwrap_err().contains("negative"));
        assert!(
            whole_number::<u32>("1e10")
                .unwrap_err()
                .contains("too large")
        );
        assert!(
            whole_number::<i64>("1e40")
                .unwrap_err()
                .contains("too large")
        );
        assert!(whole_number::<i64>("1e400").is_err());
    }
}
