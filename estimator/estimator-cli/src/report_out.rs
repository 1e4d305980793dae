//! What the lab's report commands (`tables`, `matrix`, `tradeoff`) share at their edge: the
//! progress bar on stderr and the atomic JSON report file.

use std::io::Write;
use std::path::Path;

use anyhow::Context;
use cli_support::atomic_file::AtomicFile;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

/// A progress bar of `total` steps named `unit` (`runs`, `cells`, `points`) with the elapsed
/// time and an estimate of the rest.
pub fn progress_bar(total: usize, unit: &str) -> ProgressBar {
    let bar = ProgressBar::new(total as u64);
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{elapsed_precise}} [{{bar:40}}] {{pos}}/{{len}} {unit}, eta {{eta}}"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// Writes `report` as pretty JSON to `path`, whole or not at all, and says so on stderr.
pub fn write_json(path: &Path, report: &impl Serialize) -> anyhow::Result<()> {
    let mut f = AtomicFile::create(path).with_context(|| format!("creating {}", path.display()))?;
    serde_json::to_writer_pretty(&mut f, report).context("serialising the report")?;
    writeln!(f)?;
    f.commit()
        .with_context(|| format!("writing {}", path.display()))?;
    eprintln!("wrote {}", path.display());
    Ok(())
}
