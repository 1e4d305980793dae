//! `estimator plot`: a picture of a multi-target run, from the files `estimator track` and
//! `estimator traffic export` write: the tracks over the truth in the plane (left), and the
//! GOSPA of every scan with its parts over time (right), scored as `track-eval` scores them
//! ([`crate::track_eval_cmd::evaluate_with`]). Drawn with the lab's embedded font, written
//! atomically (`estimator_lab::figure::write_png`): a failed drawing leaves no file.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::Context;
use cli_support::exit::BadInput;
use plotters::prelude::*;

use crate::track_eval_cmd::{Evaluation, Scored};

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    scored: Scored,
    /// The figure, a PNG.
    #[arg(long)]
    output: PathBuf,
}

/// Everything the figure draws, read from the two files.
#[derive(Default)]
struct RunPicture {
    truth: BTreeMap<u64, Vec<(f64, f64)>>,
    tracks: BTreeMap<u64, Vec<(f64, f64)>>,
    /// Per scan: time, GOSPA, localisation, missed, false (m).
    gospa: Vec<[f64; 5]>,
}

impl RunPicture {
    fn read(scored: &Scored) -> anyhow::Result<(Self, Evaluation)> {
        let mut pic = RunPicture::default();
        let eval = scored.evaluate_with(|scan| {
            for &(id, [x, y]) in scan.truth {
                pic.truth.entry(id).or_default().push((x, y));
            }
            for &(id, [x, y]) in scan.tracks {
                pic.tracks.entry(id).or_default().push((x, y));
            }
            let g = &scan.scored.gospa;
            pic.gospa
                .push([scan.t_s, g.distance_m, g.localisation, g.missed, g.false_]);
        })?;
        Ok((pic, eval))
    }

    /// The plane's extent over truth and tracks, with a 5 % margin (a square metre at least).
    fn extent(&self) -> ([f64; 2], [f64; 2]) {
        let points = self.truth.values().chain(self.tracks.values()).flatten();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for &(x, y) in points {
            lo = [lo[0].min(x), lo[1].min(y)];
            hi = [hi[0].max(x), hi[1].max(y)];
        }
        let pad = |l: f64, h: f64| {
            let m = ((h - l) * 0.05).max(0.5);
            [l - m, h + m]
        };
        (pad(lo[0], hi[0]), pad(lo[1], hi[1]))
    }

    fn draw(&self, path: &std::path::Path, eval: &Evaluation) -> Result<(), String> {
        let root = BitMapBackend::new(path, (1600, 700)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let (left, right) = root.split_horizontally(800);
        self.draw_plane(&left)?;
        self.draw_gospa(&right, eval)?;
        root.present().map_err(|e| e.to_string())
    }

    fn draw_plane(
        &self,
        area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    ) -> Result<(), String> {
        let ([x0, x1], [y0, y1]) = self.extent();
        let mut chart = ChartBuilder::on(area)
            .caption("tracks (colour) over the truth (grey)", ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| e.to_string())?;
        let grey = RGBColor(170, 170, 170);
        for path in self.truth.values() {
            chart
                .draw_series(LineSeries::new(path.iter().copied(), grey.stroke_width(3)))
                .map_err(|e| e.to_string())?;
        }
        for (id, path) in &self.tracks {
            let colour = Palette99::pick(*id as usize).to_rgba();
            chart
                .draw_series(LineSeries::new(
                    path.iter().copied(),
                    colour.stroke_width(1),
                ))
                .map_err(|e| e.to_string())?;
        }
        Ok(())
    }

    fn draw_gospa(
        &self,
        area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
        eval: &Evaluation,
    ) -> Result<(), String> {
        let t0 = self.gospa.first().map_or(0.0, |g| g[0]);
        let t1 = self.gospa.last().map_or(1.0, |g| g[0]).max(t0 + 1e-3);
        let top = self.gospa.iter().map(|g| g[1]).fold(1.0_f64, f64::max) * 1.1;
        let caption = format!(
            "GOSPA per scan (mean {:.3} m; {} id switches)",
            eval.mean_gospa_m, eval.id_switches
        );
        let mut chart = ChartBuilder::on(area)
            .caption(caption, ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(t0..t1, 0.0..top)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc("GOSPA (m)")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| e.to_string())?;
        let parts = [
            ("GOSPA", 1, BLACK),
            ("localisation", 2, BLUE),
            ("missed", 3, RED),
        ];
        let false_part = [("false", 4, GREEN)];
        for (label, k, colour) in parts.into_iter().chain(false_part) {
            chart
                .draw_series(LineSeries::new(
                    self.gospa.iter().map(|g| (g[0], g[k])),
                    colour.stroke_width(2),
                ))
                .map_err(|e| e.to_string())?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(|e| e.to_string())
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let (pic, eval) = RunPicture::read(&args.scored)?;
    if pic.gospa.is_empty() {
        return Err(BadInput(format!(
            "{} and {} hold no scan to plot",
            args.scored.tracks.display(),
            args.scored.truth.display()
        ))
        .into());
    }
    estimator_lab::figure::write_png(&args.output, |p| pic.draw(p, &eval))
        .with_context(|| format!("drawing {}", args.output.display()))?;
    eprintln!(
        "plot: {} ({} scans, {} vehicles, {} tracks)",
        args.output.display(),
        pic.gospa.len(),
        pic.truth.len(),
        pic.tracks.len()
    );
    Ok(())
}
