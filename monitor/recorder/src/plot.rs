//! A figure of one recorded run (feature `plot`; `recorder-export plot`): the positions of every
//! estimator's estimates and every tracker's tracks over the truth in the plane, and over
//! simulated time each estimator's position error (against the truth of the same seq) and the
//! latency of every estimator and tracker (radar or scan publish to answer publish, on
//! CLOCK_MONOTONIC; between two hosts on CLOCK_REALTIME). The errors are computed here from
//! `/estimate/<name>` and `/truth`, so recordings without `/error/<name>` channels plot too.
//!
//! PNG through `plotters`, with the lab's embedded font and atomic write
//! (`estimator_lab::figure`): a failed drawing leaves no file.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use estimator_lab::figure::{log_tick_label, write_png, FigureError};
use plotters::prelude::*;

use crate::read::SalvagedRun;
use crate::records::RecordedAnswerTimes;

/// Why a run could not be plotted.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The figure's path is not one to write (a directory, the recording itself).
    #[error(transparent)]
    Output(#[from] cli_support::atomic_file::AtomicFileError),
    /// The recording could not be read.
    #[error(transparent)]
    Read(#[from] crate::ReadError),
    /// The recording has nothing to plot.
    #[error("'{path}': nothing to plot (no /truth, /estimate/* or /tracks/* messages)")]
    Nothing {
        /// The recording.
        path: PathBuf,
    },
    /// The figure could not be written.
    #[error(transparent)]
    Figure(#[from] FigureError),
}

impl PlotError {
    /// True when the recording is at fault (exit code 2).
    pub fn is_bad_input(&self) -> bool {
        match self {
            PlotError::Nothing { .. } | PlotError::Read(_) => true,
            PlotError::Output(e) => e.is_bad_path(),
            PlotError::Figure(_) => false,
        }
    }
}

/// Most points drawn per curve (evenly thinned).
pub const MAX_POINTS: usize = 4000;

const TRUTH_COLOR: RGBColor = RGBColor(44, 160, 44);
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
    RGBColor(188, 189, 34),
];

/// One named curve (or cloud of points).
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// The legend's label.
    pub label: String,
    /// The points `(x, y)`.
    pub points: Vec<(f64, f64)>,
    /// Drawn as dots instead of a line (scans of many vehicles).
    pub dots: bool,
}

/// What the figure shows, computed from a recording.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunFigure {
    /// Y over X: the truth first, then every estimator and tracker.
    pub plane: Vec<Curve>,
    /// Position error (m) over t_sim_s, per estimator.
    pub position_error: Vec<Curve>,
    /// Latency (us) over t_sim_s, per estimator and tracker.
    pub latency: Vec<Curve>,
}

/// Latency of one answer (us), or NaN when its stamps cannot be compared.
fn latency_us(t: &RecordedAnswerTimes) -> f64 {
    let one_host = t.host_id == 0 || t.radar_host_id == 0 || t.host_id == t.radar_host_id;
    let ns = if one_host {
        t.publish_ns as f64 - t.radar_publish_ns as f64
    } else if t.publish_realtime_ns != 0 && t.radar_publish_realtime_ns != 0 {
        t.publish_realtime_ns as f64 - t.radar_publish_realtime_ns as f64
    } else {
        f64::NAN
    };
    ns / 1e3
}

fn finite(p: &(f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite()
}

/// A point of the plane.
fn xy(p: &crate::RecordedPoint) -> (f64, f64) {
    (p.x_m, p.y_m)
}

/// `items` grouped by their `name`, in the order of the names (each group in the order of
/// `items`).
fn by_name<'a, T>(
    items: &'a [T],
    name: impl Fn(&'a T) -> &'a str,
) -> BTreeMap<&'a str, Vec<&'a T>> {
    let mut groups: BTreeMap<&str, Vec<&T>> = BTreeMap::new();
    for item in items {
        groups.entry(name(item)).or_default().push(item);
    }
    groups
}

/// The curve `label` through `points` (the finite ones), drawn as a line or as `dots`.
fn curve(label: String, points: impl Iterator<Item = (f64, f64)>, dots: bool) -> Curve {
    Curve {
        label,
        points: points.filter(finite).collect(),
        dots,
    }
}

impl RunFigure {
    /// The curves of `run` (estimators and trackers in the order of their names).
    pub fn of(run: &SalvagedRun) -> Self {
        let mut fig = RunFigure::default();
        fig.add_truth(run);
        let truth_by_seq: HashMap<u64, (f64, f64)> = run
            .truth
            .iter()
            .map(|t| (t.seq, xy(&t.state.pose.position)))
            .collect();
        for (name, estimates) in &by_name(&run.estimates, |e| e.name.as_str()) {
            fig.add_estimator(name, estimates, &truth_by_seq);
        }
        for (name, lists) in &by_name(&run.track_lists, |l| l.name.as_str()) {
            fig.add_tracker(name, lists);
        }
        fig
    }

    /// The truth in the plane: the single vehicle's positions, then every vehicle of the truth
    /// scans as dots (each only if it has points).
    fn add_truth(&mut self, run: &SalvagedRun) {
        let truth = curve(
            "truth".into(),
            run.truth.iter().map(|t| xy(&t.state.pose.position)),
            false,
        );
        let vehicles = curve(
            "truth (vehicles)".into(),
            run.truth_scans
                .iter()
                .flat_map(|s| s.vehicles.iter().map(|v| xy(&v.pose.position))),
            true,
        );
        self.plane.extend(
            [truth, vehicles]
                .into_iter()
                .filter(|c| !c.points.is_empty()),
        );
    }

    /// The estimator `name`: its positions in the plane, its position error against the truth
    /// of the same seq (`truth_by_seq`; only if some estimate has one) and its latency.
    fn add_estimator(
        &mut self,
        name: &str,
        estimates: &[&crate::RecordedEstimate],
        truth_by_seq: &HashMap<u64, (f64, f64)>,
    ) {
        let position = |e: &crate::RecordedEstimate| xy(&e.state.pose.position);
        self.plane.push(curve(
            name.to_string(),
            estimates.iter().map(|e| position(e)),
            false,
        ));
        let errors = curve(
            name.to_string(),
            estimates.iter().filter_map(|e| {
                let (tx, ty) = truth_by_seq.get(&e.seq)?;
                let (x, y) = position(e);
                Some((e.t_sim_s, (x - tx).hypot(y - ty)))
            }),
            false,
        );
        if !errors.points.is_empty() {
            self.position_error.push(errors);
        }
        self.latency.push(curve(
            name.to_string(),
            estimates.iter().map(|e| (e.t_sim_s, latency_us(&e.times))),
            false,
        ));
    }

    /// The tracker `name`: its tracks in the plane as dots and its latency.
    fn add_tracker(&mut self, name: &str, lists: &[&crate::RecordedTrackList]) {
        self.plane.push(curve(
            format!("{name} (tracks)"),
            lists
                .iter()
                .flat_map(|l| l.tracks.iter().map(|t| xy(&t.pose.position))),
            true,
        ));
        self.latency.push(curve(
            name.to_string(),
            lists.iter().map(|l| (l.t_sim_s, latency_us(&l.times))),
            false,
        ));
    }

    /// True when there is nothing to draw.
    pub fn is_empty(&self) -> bool {
        self.plane.iter().all(|c| c.points.is_empty())
    }
}

/// Keeps at most `max` evenly spaced points.
fn thin(v: &[(f64, f64)], max: usize) -> Vec<(f64, f64)> {
    let stride = v.len().div_ceil(max.max(1)).max(1);
    v.iter().step_by(stride).copied().collect()
}

fn range(curves: &[Curve], axis: impl Fn(&(f64, f64)) -> f64, positive: bool) -> (f64, f64) {
    let (lo, hi) = curves
        .iter()
        .flat_map(|c| c.points.iter().map(&axis))
        .filter(|v| v.is_finite() && (!positive || *v > 0.0))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !(lo.is_finite() && hi.is_finite()) {
        return if positive { (0.1, 1.0) } else { (0.0, 1.0) };
    }
    if positive {
        let (lo, hi) = if hi / lo < 1.5 {
            (lo / 1.5, hi * 1.5)
        } else {
            (lo, hi)
        };
        (lo / 1.15, hi * 1.15)
    } else {
        let pad = 0.05 * (hi - lo).abs().max(1e-9);
        (lo - pad, hi + pad)
    }
}

fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// The plane: Y over X with equal-ish padding, the truth in green.
fn draw_plane(area: &Area<'_>, curves: &[Curve]) -> Result<(), String> {
    let (x0, x1) = range(curves, |p| p.0, false);
    let (y0, y1) = range(curves, |p| p.1, false);
    let mut chart = ChartBuilder::on(area)
        .caption("positions: Y over X", ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(34)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("X [m]")
        .y_desc("Y [m]")
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(err)?;
    let mut other = 0;
    for c in curves {
        let col = if c.label.starts_with("truth") {
            TRUTH_COLOR
        } else {
            other += 1;
            color(other - 1)
        };
        let pts = thin(&c.points, MAX_POINTS);
        if c.dots {
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 1, col.filled())))
                .map_err(err)?
                .label(c.label.as_str())
                .legend(move |(x, y)| Circle::new((x + 8, y), 3, col.filled()));
        } else {
            chart
                .draw_series(LineSeries::new(pts, col.stroke_width(2)))
                .map_err(err)?
                .label(c.label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], col));
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()
        .map_err(err)
}

/// A time plot on a log scale (values <= 0 left out); only its title, saying so, when there is
/// no curve (a multi-target run has no position errors).
fn draw_over_time(
    area: &Area<'_>,
    title: &str,
    y_desc: &str,
    curves: &[Curve],
) -> Result<(), String> {
    if curves.iter().all(|c| c.points.is_empty()) {
        return area
            .titled(
                &format!("{title}: none in this recording"),
                ("sans-serif", 18),
            )
            .map(|_| ())
            .map_err(err);
    }
    let (x0, x1) = range(curves, |p| p.0, false);
    let (y0, y1) = range(curves, |p| p.1, true);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(34)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("t_sim [s]")
        .y_desc(y_desc)
        .y_label_formatter(&|v| log_tick_label(*v))
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(err)?;
    for (i, c) in curves.iter().enumerate() {
        let col = color(i);
        let pts: Vec<(f64, f64)> = thin(&c.points, MAX_POINTS)
            .into_iter()
            .filter(|p| p.1 > 0.0)
            .collect();
        chart
            .draw_series(LineSeries::new(pts, col.stroke_width(1)))
            .map_err(err)?
            .label(c.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], col));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()
        .map_err(err)
}

/// What [`plot_file`] drew: the run as read, and its figure.
#[derive(Debug)]
pub struct Plotted {
    /// What was read (with the reason when the file ends early).
    pub run: SalvagedRun,
    /// The figure's curves.
    pub figure: RunFigure,
}

/// Reads the recording `input` (what it holds before a cut or damage, see
/// [`crate::read_salvaged_mcap`]) and draws it as a PNG at `output` (appears whole; checked
/// before anything is read: not a directory, not `input`). `recorder-export plot` and the
/// launcher's `plot.png` of a recorded run.
pub fn plot_file(input: &Path, output: &Path) -> Result<Plotted, PlotError> {
    cli_support::atomic_file::check_output(output, &[input])?;
    let run = crate::read_salvaged_mcap(input)?;
    let figure = plot_run(input, &run, output)?;
    Ok(Plotted { run, figure })
}

/// Draws `run` (read from `input`) as a PNG at `output`.
pub fn plot_run(input: &Path, run: &SalvagedRun, output: &Path) -> Result<RunFigure, PlotError> {
    let fig = RunFigure::of(run);
    if fig.is_empty() {
        return Err(PlotError::Nothing {
            path: input.to_path_buf(),
        });
    }
    let title = format!(
        "{}{}",
        input
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        if run.stopped_early.is_some() {
            " (truncated: what was read)"
        } else {
            ""
        }
    );
    write_png(output, |path| {
        let root = BitMapBackend::new(path, (1200, 1400)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root.titled(&title, ("sans-serif", 22)).map_err(err)?;
        let (top, bottom) = root.split_vertically(700);
        draw_plane(&top, &fig.plane)?;
        let (errors, latency) = bottom.split_vertically(340);
        draw_over_time(
            &errors,
            "position error against the truth of the same seq",
            "error [m]",
            &fig.position_error,
        )?;
        draw_over_time(
            &latency,
            "latency: input publish -> answer publish",
            "latency [us]",
            &fig.latency,
        )?;
        root.present().map_err(err)
    })?;
    Ok(fig)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinning_keeps_at_most_the_maximum_evenly() {
        let v: Vec<(f64, f64)> = (0..10_001).map(|i| (i as f64, 1.0)).collect();
        let t = thin(&v, 4000);
        assert!(t.len() <= 4000 && t.len() >= 3000, "{}", t.len());
        assert_eq!(t[0], (0.0, 1.0));
        assert_eq!(thin(&v[..3], 4000).len(), 3);
    }

    #[test]
    fn a_log_range_leaves_out_what_is_not_positive() {
        let c = [Curve {
            label: "a".into(),
            points: vec![(0.0, 0.0), (1.0, 2.0), (2.0, 200.0), (3.0, f64::NAN)],
            dots: false,
        }];
        let (lo, hi) = range(&c, |p| p.1, true);
        assert!(lo > 0.0 && lo < 2.0 && hi > 200.0, "{lo} {hi}");
        assert_eq!(range(&[], |p| p.1, true), (0.1, 1.0));
    }
}
