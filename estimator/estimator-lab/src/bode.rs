//! Frequency responses of a Youla design (the paper's Figures 3 and 4): magnitude (dB) and phase
//! (deg, unwrapped along frequency) of `T_y`, `S_y`, `Y` and `G_c`, every non-negligible entry,
//! on a log grid; written as CSV or drawn as a PNG.
//!
//! `T_y` and `S_y` map references `[Y, X]` to outputs `[Y, X]`; `Y` and `G_c` map errors
//! `[e_y, e_x]` to inputs `[delta, a]`. The paper's pair `(Y, delta_f)` is entry (0, 0) of each
//! matrix and `(X, a)` is entry (1, 1).
//!
//! The PNG's text uses the lab's embedded font, and a failed drawing leaves no file
//! ([`crate::figure`]).

use std::io::{self, Write};
use std::path::{Path, PathBuf};

use plotters::prelude::*;

use estimator_core::poly::C64;
use estimator_core::rational::RMat2;
use estimator_core::youla::YoulaDesign;

/// Errors of frequency-response output.
#[derive(Debug, thiserror::Error)]
pub enum BodeError {
    /// A frequency grid that is empty or not positive and finite.
    #[error("invalid frequency grid: {0}")]
    InvalidGrid(String),
    /// The figure could not be written.
    #[error(transparent)]
    Figure(#[from] crate::figure::FigureError),
    /// Drawing failed.
    #[error("drawing {path}: {message}")]
    Draw {
        /// The figure's file.
        path: PathBuf,
        /// The plotting library's message.
        message: String,
    },
    /// Writing a file failed.
    #[error("writing {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: io::Error,
    },
}

/// One entry's frequency response.
#[derive(Debug, Clone, PartialEq)]
pub struct BodeCurve {
    /// `"T_y"`, `"S_y"`, `"Y"` or `"G_c"`.
    pub matrix: &'static str,
    /// Row of the entry (the output's index).
    pub row: usize,
    /// Column of the entry (the input's index).
    pub col: usize,
    /// Output name (`"Y"`, `"X"`, `"delta"`, `"a"`).
    pub output: &'static str,
    /// Input name (`"Y"`, `"X"` for `T_y`/`S_y`; `"e_y"`, `"e_x"` for `Y`/`G_c`).
    pub input: &'static str,
    /// Magnitude at each frequency, dB.
    pub mag_db: Vec<f64>,
    /// Phase at each frequency, deg.
    pub phase_deg: Vec<f64>,
}

impl BodeCurve {
    /// CSV column stem, e.g. `G_c_delta_e_y`.
    pub fn stem(&self) -> String {
        format!("{}_{}_{}", self.matrix, self.output, self.input)
    }
}

/// Frequency responses on a common grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Bode {
    /// The frequencies, rad/s.
    pub freqs_rad_s: Vec<f64>,
    /// One curve per entry.
    pub curves: Vec<BodeCurve>,
}

/// `points` log-spaced frequencies from `lo` to `hi` rad/s inclusive.
pub fn log_grid(lo_rad_s: f64, hi_rad_s: f64, points: usize) -> Result<Vec<f64>, BodeError> {
    if !(lo_rad_s > 0.0 && hi_rad_s > lo_rad_s && hi_rad_s.is_finite()) {
        return Err(BodeError::InvalidGrid(format!(
            "need 0 < lo < hi, got lo = {lo_rad_s}, hi = {hi_rad_s}"
        )));
    }
    if points < 2 {
        return Err(BodeError::InvalidGrid(format!(
            "need at least 2 points, got {points}"
        )));
    }
    let ratio = hi_rad_s / lo_rad_s;
    Ok((0..points)
        .map(|i| lo_rad_s * ratio.powf(i as f64 / (points - 1) as f64))
        .collect())
}

/// The grid of Figures 3-4: 1e-1 .. 1e5 rad/s, 601 points.
pub fn paper_grid() -> Vec<f64> {
    (0..601)
        .map(|i| 10f64.powf(-1.0 + i as f64 / 100.0))
        .collect()
}

fn curves_of(
    m: &RMat2,
    matrix: &'static str,
    outputs: [&'static str; 2],
    inputs: [&'static str; 2],
    freqs: &[f64],
) -> Vec<BodeCurve> {
    let mut out = Vec::new();
    for (row, output) in outputs.into_iter().enumerate() {
        for (col, input) in inputs.into_iter().enumerate() {
            if m.is_negligible(row, col) {
                continue;
            }
            let g = m.get(row, col);
            let mut mag_db = Vec::with_capacity(freqs.len());
            let mut phase_deg = Vec::with_capacity(freqs.len());
            let mut prev: Option<f64> = None;
            for &w in freqs {
                let h = g.eval(C64::new(0.0, w));
                mag_db.push(20.0 * h.norm().log10());
                let mut ph = h.arg().to_degrees();
                if let Some(p) = prev {
                    ph -= 360.0 * ((ph - p) / 360.0).round();
                }
                prev = Some(ph);
                phase_deg.push(ph);
            }
            out.push(BodeCurve {
                matrix,
                row,
                col,
                output,
                input,
                mag_db,
                phase_deg,
            });
        }
    }
    out
}

/// Responses of `T_y`, `S_y`, `Y`, `G_c` (non-negligible entries) at `freqs_rad_s`.
pub fn bode(design: &YoulaDesign, freqs_rad_s: &[f64]) -> Bode {
    let yx = ["Y", "X"];
    let ua = ["delta", "a"];
    let ee = ["e_y", "e_x"];
    let mut curves = curves_of(&design.t_y, "T_y", yx, yx, freqs_rad_s);
    curves.extend(curves_of(&design.s_y, "S_y", yx, yx, freqs_rad_s));
    curves.extend(curves_of(&design.y, "Y", ua, ee, freqs_rad_s));
    curves.extend(curves_of(&design.g_c, "G_c", ua, ee, freqs_rad_s));
    Bode {
        freqs_rad_s: freqs_rad_s.to_vec(),
        curves,
    }
}

/// CSV: `freq_rad_s` then `<stem>_mag_db,<stem>_phase_deg` for every curve.
pub fn write_csv(b: &Bode, mut w: impl Write) -> io::Result<()> {
    write!(w, "freq_rad_s")?;
    for c in &b.curves {
        write!(w, ",{0}_mag_db,{0}_phase_deg", c.stem())?;
    }
    writeln!(w)?;
    for (i, f) in b.freqs_rad_s.iter().enumerate() {
        write!(w, "{f:.6e}")?;
        for c in &b.curves {
            write!(w, ",{:.6},{:.6}", c.mag_db[i], c.phase_deg[i])?;
        }
        writeln!(w)?;
    }
    w.flush()
}

fn series_color(matrix: &str) -> RGBColor {
    match matrix {
        "T_y" => RGBColor(31, 119, 180),
        "S_y" => RGBColor(214, 39, 40),
        "Y" => RGBColor(44, 160, 44),
        _ => RGBColor(148, 103, 189),
    }
}

fn draw_err(path: &Path, e: impl std::fmt::Display) -> BodeError {
    BodeError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Draws the two pairs of Figures 3-4 — `(Y, delta)` (entries (0,0)) and `(X, a)` (entries (1,1))
/// — magnitude and phase of `T_y`, `S_y`, `Y`, `G_c`, as a 1400x1000 PNG at `path`; a failure
/// leaves nothing.
pub fn write_png(b: &Bode, path: &Path, title: &str) -> Result<(), BodeError> {
    if b.freqs_rad_s.len() < 2 {
        return Err(BodeError::InvalidGrid("need at least 2 frequencies".into()));
    }
    crate::figure::write_png(path, |temp| {
        draw_png(b, temp, title).map_err(|e| e.to_string())
    })?;
    Ok(())
}

fn draw_png(b: &Bode, path: &Path, title: &str) -> Result<(), BodeError> {
    let lo = b.freqs_rad_s[0];
    let hi = b.freqs_rad_s[b.freqs_rad_s.len() - 1];
    let root = BitMapBackend::new(path, (1400, 1000)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_err(path, e))?;
    let root = root
        .titled(title, ("sans-serif", 26))
        .map_err(|e| draw_err(path, e))?;
    let panels = root.split_evenly((2, 2));
    let pairs = [(0usize, "(Y, delta_f)"), (1usize, "(X, a)")];
    for (pi, (k, pair)) in pairs.iter().enumerate() {
        let curves: Vec<&BodeCurve> = b
            .curves
            .iter()
            .filter(|c| c.row == *k && c.col == *k)
            .collect();
        for (qi, is_mag) in [true, false].into_iter().enumerate() {
            let area = &panels[pi * 2 + qi];
            let values = |c: &BodeCurve| -> Vec<f64> {
                if is_mag {
                    c.mag_db.clone()
                } else {
                    c.phase_deg.clone()
                }
            };
            let all: Vec<f64> = curves
                .iter()
                .flat_map(|c| values(c))
                .filter(|v| v.is_finite())
                .collect();
            let (mut ymin, mut ymax) = all
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, z), &v| {
                    (a.min(v), z.max(v))
                });
            if !(ymin.is_finite() && ymax.is_finite()) {
                ymin = -1.0;
                ymax = 1.0;
            }
            if is_mag {
                ymin = ymin.max(-200.0);
            }
            let pad = 0.05 * (ymax - ymin).max(1.0);
            let caption = format!(
                "{pair}: {}",
                if is_mag {
                    "magnitude (dB)"
                } else {
                    "phase (deg)"
                }
            );
            let mut chart = ChartBuilder::on(area)
                .caption(caption, ("sans-serif", 20))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d((lo..hi).log_scale(), (ymin - pad)..(ymax + pad))
                .map_err(|e| draw_err(path, e))?;
            chart
                .configure_mesh()
                .x_desc("frequency (rad/s)")
                .x_label_formatter(&|x| format!("{x:.0e}"))
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(|e| draw_err(path, e))?;
            for c in &curves {
                let color = series_color(c.matrix);
                let pts: Vec<(f64, f64)> = b
                    .freqs_rad_s
                    .iter()
                    .copied()
                    .zip(values(c))
                    .filter(|(_, v)| v.is_finite() && (!is_mag || *v >= -200.0))
                    .collect();
                chart
                    .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                    .map_err(|e| draw_err(path, e))?
                    .label(format!("{} {}/{}", c.matrix, c.output, c.input))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .position(SeriesLabelPosition::LowerLeft)
                .draw()
                .map_err(|e| draw_err(path, e))?;
        }
    }
    root.present().map_err(|e| draw_err(path, e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use estimator_core::youla::{design, YoulaSpec};

    fn at(b: &Bode, stem: &str, w: f64) -> (f64, f64) {
        let c = b.curves.iter().find(|c| c.stem() == stem).unwrap();
        let i = b
            .freqs_rad_s
            .iter()
            .position(|&f| (f - w).abs() <= 1e-9 * w)
            .unwrap();
        (c.mag_db[i], c.phase_deg[i])
    }

    #[test]
    fn observer_1_crossovers_match_figures_3_and_4() {
        let d = design(&YoulaSpec::paper_observer(1).unwrap()).unwrap();
        let b = bode(&d, &paper_grid());
        // psi0 = 0: only diagonal entries
        assert_eq!(b.curves.len(), 8);
        // below the bandwidth T_y ~ 1 (0 dB) and S_y << 1; above it T_y falls off
        assert!(at(&b, "T_y_Y_Y", 1.0).0.abs() < 0.01);
        // with the roll-off pole S_y = 1 - M_T ~ tau s at low frequency (one zero at s = 0),
        // i.e. -60 dB at 1 rad/s for tau = 1 ms
        assert!((at(&b, "S_y_Y_Y", 1.0).0 + 60.0).abs() < 0.1);
        assert!(at(&b, "T_y_X_X", 1.0).0.abs() < 0.1);
        assert!(at(&b, "T_y_Y_Y", 10000.0).0 < -20.0);
        // crossover |T_y| = |S_y| near the bandwidths 500 and 30 rad/s (within a factor 2)
        for (t, s, w) in [("T_y_Y_Y", "S_y_Y_Y", 500.0), ("T_y_X_X", "S_y_X_X", 30.0)] {
            let tc = b.curves.iter().find(|c| c.stem() == t).unwrap();
            let sc = b.curves.iter().find(|c| c.stem() == s).unwrap();
            let i = (0..b.freqs_rad_s.len())
                .find(|&i| sc.mag_db[i] >= tc.mag_db[i])
                .unwrap();
            let wc = b.freqs_rad_s[i];
            assert!(wc > w / 2.0 && wc < 2.0 * w, "{t}: crossover {wc}");
        }
        let mut csv = Vec::new();
        write_csv(&b, &mut csv).unwrap();
        let text = String::from_utf8(csv).unwrap();
        assert!(text.starts_with("freq_rad_s,T_y_Y_Y_mag_db,T_y_Y_Y_phase_deg"));
        assert_eq!(text.lines().count(), 602);
    }

    #[test]
    fn grid_errors_are_reported() {
        assert!(log_grid(0.0, 1.0, 10).is_err());
        assert!(log_grid(1.0, 1.0, 10).is_err());
        assert!(log_grid(1.0, 10.0, 1).is_err());
        let g = log_grid(1.0, 100.0, 3).unwrap();
        assert!((g[1] - 10.0).abs() < 1e-12);
    }

    #[test]
    fn png_is_written_with_the_embedded_font() {
        let d = design(&YoulaSpec::paper_observer(2).unwrap()).unwrap();
        let b = bode(&d, &log_grid(1.0, 1e4, 80).unwrap());
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("b.png");
        write_png(&b, &p, "observer 2").unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
