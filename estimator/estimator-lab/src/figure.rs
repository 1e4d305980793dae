//! What every figure of the lab shares: the embedded font and an atomic PNG write.
//!
//! The font is DejaVu Sans (its licence is in `assets/DejaVuSans.LICENSE`), compiled into the
//! binary with `include_bytes!` and registered with plotters once per process, so that figures
//! need no system font. A figure is drawn into a temporary file beside its target and renamed
//! over it only when the drawing succeeded ([`cli_support::atomic_file`]), so a failure leaves
//! nothing.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use cli_support::atomic_file::{AtomicFile, AtomicFileError};
use plotters::style::FontStyle;

static FONT_TTF: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static FONT: OnceLock<bool> = OnceLock::new();

/// Why a figure could not be written.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// The embedded font could not be registered.
    #[error("the embedded figure font could not be registered")]
    Font,
    /// Drawing failed.
    #[error("drawing {path}: {message}")]
    Draw {
        /// The figure's file.
        path: PathBuf,
        /// The plotting library's message.
        message: String,
    },
    /// Writing the file failed.
    #[error(transparent)]
    File(#[from] AtomicFileError),
}

/// Registers the embedded font as "sans-serif" (once per process).
pub fn ensure_font() -> Result<(), FigureError> {
    let ok = *FONT.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT_TTF).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(FigureError::Font)
    }
}

/// Draws a PNG at `path`: `draw` renders into the path it is given (a temporary file with the
/// same extension), and the result replaces `path` only if `draw` succeeded.
pub fn write_png(
    path: &Path,
    draw: impl FnOnce(&Path) -> Result<(), String>,
) -> Result<(), FigureError> {
    ensure_font()?;
    let file = AtomicFile::create(path)?;
    let temp = file
        .temp_path()
        .ok_or(AtomicFileError::NotForStdout { what: "a PNG" })?;
    draw(temp).map_err(|message| FigureError::Draw {
        path: path.to_path_buf(),
        message,
    })?;
    file.commit()?;
    Ok(())
}

/// A tick label of a log-scale axis: whole numbers as integers (`10`, `3000`), powers of ten from
/// 1e5 up as `1e5`, fractions with at most three decimals and no trailing zeros (`0.01`), instead
/// of plotters' default `100000.0` / `10.0`.
pub fn log_tick_label(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    if a >= 1e5 {
        let exp = a.log10().round();
        let mantissa = v / 10f64.powf(exp);
        if (mantissa.abs() - 1.0).abs() < 1e-9 {
            return format!("{}1e{exp}", if v < 0.0 { "-" } else { "" });
        }
        return format!("{v:.0e}");
    }
    if a >= 1.0 || a == 0.0 {
        return format!("{v:.0}");
    }
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-" || s == "0" || s == "-0" {
        format!("{v:.0e}")
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use plotters::prelude::*;

    #[test]
    fn a_figure_is_written_whole_with_the_embedded_font() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let path = dir.path().join("f.png");
        write_png(&path, |p| {
            let root = BitMapBackend::new(p, (200, 100)).into_drawing_area();
            root.fill(&WHITE).map_err(|e| e.to_string())?;
            root.draw_text(
                "text",
                &("sans-serif", 20).into_font().color(&BLACK),
                (10, 10),
            )
            .map_err(|e| e.to_string())?;
            root.present().map_err(|e| e.to_string())
        })?;
        let bytes = std::fs::read(&path)?;
        assert_eq!(&bytes[1..4], b"PNG");
        assert_eq!(std::fs::read_dir(dir.path())?.count(), 1);
        Ok(())
    }

    #[test]
    fn log_tick_labels_are_integers_or_powers_of_ten() {
        assert_eq!(log_tick_label(100_000.0), "1e5");
        assert_eq!(log_tick_label(1_000_000.0), "1e6");
        assert_eq!(log_tick_label(10.0), "10");
        assert_eq!(log_tick_label(3000.0), "3000");
        assert_eq!(log_tick_label(1.0), "1");
        assert_eq!(log_tick_label(0.01), "0.01");
        assert_eq!(log_tick_label(0.1), "0.1");
        assert_eq!(log_tick_label(0.25), "0.25");
        assert_eq!(log_tick_label(1e-5), "1e-5");
    }

    #[test]
    fn a_failed_drawing_leaves_nothing() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let path = dir.path().join("f.png");
        let err = write_png(&path, |_| Err("no data".into())).err();
        assert!(matches!(err, Some(FigureError::Draw { .. })));
        assert_eq!(std::fs::read_dir(dir.path())?.count(), 0);
        Ok(())
    }
}
