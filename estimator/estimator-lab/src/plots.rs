//! Figures like the paper's 7-13: for one scenario, truth and both estimates of the trajectory,
//! psi and V, their absolute errors, and the inputs (true and YCOO-estimated); and the wheelbase
//! robustness figure. PNG through `plotters`' bitmap backend.
//!
//! Text uses the lab's embedded font, and a failed drawing leaves no file ([`crate::figure`]).

use std::path::Path;

use plotters::prelude::*;
use vehicle::scenario::Truth;
use vehicle::StateError;

use estimator_core::estimate::StateEstimate;

pub use crate::figure::{ensure_font, FigureError as PlotError};

/// A named curve.
pub struct Series {
    /// The legend's label.
    pub label: String,
    /// The curve's colour.
    pub color: RGBColor,
    /// The points `(x, y)`.
    pub points: Vec<(f64, f64)>,
}

fn bounds(series: &[Series]) -> ((f64, f64), (f64, f64)) {
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = (f64::INFINITY, f64::NEG_INFINITY);
    for s in series {
        for &(a, b) in &s.points {
            if a.is_finite() && b.is_finite() {
                x = (x.0.min(a), x.1.max(a));
                y = (y.0.min(b), y.1.max(b));
            }
        }
    }
    if !x.0.is_finite() {
        x = (0.0, 1.0);
    }
    if !y.0.is_finite() {
        y = (0.0, 1.0);
    }
    let pad = |(lo, hi): (f64, f64)| {
        let span = (hi - lo).abs().max(1e-9);
        (lo - 0.05 * span, hi + 0.05 * span)
    };
    (pad(x), pad(y))
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<(), String> {
    let ((x0, x1), (y0, y1)) = bounds(series);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(|e| e.to_string())?;
    for s in series {
        let color = s.color;
        chart
            .draw_series(LineSeries::new(
                s.points.iter().copied(),
                color.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?
            .label(s.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(())
}

/// Keeps at most `max` evenly spaced points.
fn thin<T: Copy>(v: &[T], max: usize) -> Vec<T> {
    let stride = v.len().div_ceil(max.max(1)).max(1);
    v.iter().step_by(stride).copied().collect()
}

fn estimate_series(
    estimates: &[(&str, &[StateEstimate])],
    f: &dyn Fn(&StateEstimate) -> (f64, f64),
) -> Vec<Series> {
    estimates
        .iter()
        .enumerate()
        .map(|(i, (label, est))| Series {
            label: label.to_string(),
            color: COLORS[(i + 1) % 3],
            points: thin(est, 3000).iter().map(f).collect(),
        })
        .collect()
}

const COLORS: [RGBColor; 3] = [
    RGBColor(0, 0, 0),
    RGBColor(200, 30, 30),
    RGBColor(30, 90, 200),
];

/// Figure 7-11 style: one scenario, truth and the estimates of each algorithm.
pub fn scenario_figure(
    path: &Path,
    scenario: &str,
    truth: &Truth,
    estimates: &[(&str, &[StateEstimate])],
) -> Result<(), PlotError> {
    crate::figure::write_png(path, |temp| draw_scenario(temp, scenario, truth, estimates))
}

fn draw_scenario(
    path: &Path,
    scenario: &str,
    truth: &Truth,
    estimates: &[(&str, &[StateEstimate])],
) -> Result<(), String> {
    let draw_err = |message: String| message;
    let root = BitMapBackend::new(path, (1400, 1600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_err(e.to_string()))?;
    let root = root
        .titled(&format!("Scenario {scenario}"), ("sans-serif", 24))
        .map_err(|e| draw_err(e.to_string()))?;
    let panels = root.split_evenly((4, 2));
    let dt_truth = if truth.len() > 1 {
        truth.t_s[1] - truth.t_s[0]
    } else {
        1.0
    };
    let truth_at = |t: f64| {
        let k = ((t - truth.t_s[0]) / dt_truth).round().max(0.0) as usize;
        truth.states[k.min(truth.len() - 1)]
    };
    let rows: Vec<usize> = thin(&(0..truth.len()).collect::<Vec<_>>(), 3000);
    let truth_series = |f: &dyn Fn(usize) -> (f64, f64)| Series {
        label: "truth".to_string(),
        color: COLORS[0],
        points: rows.iter().map(|&k| f(k)).collect(),
    };
    let est_series = |f: &dyn Fn(&StateEstimate) -> (f64, f64)| estimate_series(estimates, f);
    let mut traj = vec![truth_series(&|k| {
        (truth.states[k].x_m, truth.states[k].y_m)
    })];
    traj.extend(est_series(&|e| (e.state.x_m, e.state.y_m)));
    let mut psi = vec![truth_series(&|k| {
        (truth.t_s[k], truth.states[k].psi_rad.to_degrees())
    })];
    psi.extend(est_series(&|e| (e.t_sim_s, e.state.psi_rad.to_degrees())));
    let mut v = vec![truth_series(&|k| (truth.t_s[k], truth.states[k].v_mps))];
    v.extend(est_series(&|e| (e.t_sim_s, e.state.v_mps)));
    let error_series = |part: fn(&StateError) -> f64| {
        est_series(&|e| {
            let err = StateError::between(&e.state, &truth_at(e.t_sim_s));
            (e.t_sim_s, part(&err).abs())
        })
    };
    let pos_err = error_series(|e| e.pos_m);
    let psi_err = error_series(|e| e.psi_deg);
    let v_err = error_series(|e| e.v_mps);
    let mut delta = vec![Series {
        label: "true delta_f".to_string(),
        color: COLORS[0],
        points: rows
            .iter()
            .map(|&k| (truth.t_s[k], truth.inputs[k].delta_f_rad.to_degrees()))
            .collect(),
    }];
    let mut accel = vec![Series {
        label: "true a".to_string(),
        color: COLORS[0],
        points: rows
            .iter()
            .map(|&k| (truth.t_s[k], truth.inputs[k].accel_mps2))
            .collect(),
    }];
    if let Some((label, est)) = estimates.iter().find(|(l, _)| l.starts_with("ycoo")) {
        delta.push(Series {
            label: label.to_string(),
            color: COLORS[1],
            points: thin(est, 3000)
                .iter()
                .map(|e| (e.t_sim_s, e.inputs.delta_f_rad.to_degrees()))
                .collect(),
        });
        accel.push(Series {
            label: label.to_string(),
            color: COLORS[1],
            points: thin(est, 3000)
                .iter()
                .map(|e| (e.t_sim_s, e.inputs.accel_mps2))
                .collect(),
        });
    }
    let specs: [(&str, &str, &str, &[Series]); 8] = [
        ("Trajectory", "X [m]", "Y [m]", &traj),
        ("|position error|", "t [s]", "m", &pos_err),
        ("Orientation psi", "t [s]", "deg", &psi),
        ("|psi error|", "t [s]", "deg", &psi_err),
        ("Speed V", "t [s]", "m/s", &v),
        ("|V error|", "t [s]", "m/s", &v_err),
        ("Steering delta_f", "t [s]", "deg", &delta),
        ("Acceleration a", "t [s]", "m/s^2", &accel),
    ];
    for (area, (title, xl, yl, series)) in panels.iter().zip(specs.iter()) {
        draw_panel(area, title, xl, yl, series).map_err(draw_err)?;
    }
    root.present().map_err(|e| draw_err(e.to_string()))?;
    Ok(())
}

/// `(algo, wheelbase scale, [(t_s, psi_err_deg, v_err_mps)])`.
pub type RobustnessCurve<'a> = (&'a str, f64, &'a [(f64, f64, f64)]);

/// Figures 12-13 style: the psi and V errors of each algorithm on the double lane change with the
/// true wheelbase scaled, one curve per scale. `cells` is `(algo, scale, errors)` with errors as
/// `(t_s, psi_err_deg, v_err_mps)`.
pub fn robustness_figure(path: &Path, cells: &[RobustnessCurve<'_>]) -> Result<(), PlotError> {
    crate::figure::write_png(path, |temp| draw_robustness(temp, cells))
}

fn draw_robustness(path: &Path, cells: &[RobustnessCurve<'_>]) -> Result<(), String> {
    let draw_err = |message: String| message;
    let root = BitMapBackend::new(path, (1400, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_err(e.to_string()))?;
    let root = root
        .titled(
            "Robustness against the wheelbase l_t (double lane change, no noise)",
            ("sans-serif", 22),
        )
        .map_err(|e| draw_err(e.to_string()))?;
    let panels = root.split_evenly((2, 2));
    let mut algos: Vec<&str> = cells.iter().map(|c| c.0).collect();
    algos.dedup();
    let palette = [
        RGBColor(30, 90, 200),
        RGBColor(0, 0, 0),
        RGBColor(200, 30, 30),
    ];
    for (col, algo) in algos.iter().take(2).enumerate() {
        for (row, (quantity, unit)) in [("V error", "m/s"), ("psi error", "deg")]
            .iter()
            .enumerate()
        {
            let series: Vec<Series> = cells
                .iter()
                .filter(|c| c.0 == *algo)
                .enumerate()
                .map(|(i, (_, scale, errors))| Series {
                    label: format!("l_t x {scale:.1}"),
                    color: palette[i % 3],
                    points: thin(errors, 3000)
                        .iter()
                        .map(|&(t, psi, v)| (t, if row == 0 { v } else { psi }))
                        .collect(),
                })
                .collect();
            let title = format!("{algo}: {quantity}");
            draw_panel(&panels[row * 2 + col], &title, "t [s]", unit, &series).map_err(draw_err)?;
        }
    }
    root.present().map_err(|e| draw_err(e.to_string()))?;
    Ok(())
}
