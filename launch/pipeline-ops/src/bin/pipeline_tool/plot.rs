//! `plot-latency`: the percentile distributions of `.hgrm` files (HdrHistogram's percentile
//! output, microseconds, as written by `monitor --histogram`, `bench-hop --hgrm` and
//! `bench-timer --hgrm`) on one log-log figure: x = percentile as 1 / (1 - q) (50 %, 90 %,
//! 99 %, ...), y = latency in microseconds. Drawn with plotters and the lab's embedded font
//! (`estimator_lab::figure::write_png`).

use std::path::{Path, PathBuf};

use anyhow::Context;
use cli_support::exit::BadInput;
use plotters::prelude::*;

#[derive(clap::Args, Debug)]
pub struct PlotArgs {
    /// The PNG to write (atomically).
    #[arg(long)]
    out: PathBuf,
    /// Figure title.
    #[arg(long, default_value = "latency distribution")]
    title: String,
    /// Curves as LABEL=FILE.hgrm (at least one).
    #[arg(required = true, value_parser = parse_series)]
    series: Vec<(String, PathBuf)>,
}

fn parse_series(s: &str) -> Result<(String, PathBuf), String> {
    match s.split_once('=') {
        Some((label, file)) if !label.is_empty() && !file.is_empty() => {
            Ok((label.to_string(), PathBuf::from(file)))
        }
        _ => Err(format!("'{s}': expected LABEL=FILE.hgrm")),
    }
}

/// (1 / (1 - q), value in us) per row of an `.hgrm` text; the q = 1 row is placed at the total
/// count (the resolution of the distribution).
pub fn parse_hgrm(text: &str) -> Result<Vec<(f64, f64)>, String> {
    let mut points = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || line.starts_with("Value") {
            continue;
        }
        let cols: Vec<&str> = line.split_whitespace().collect();
        let bad = || format!("line {}: not an hgrm row: '{line}'", i + 1);
        if cols.len() < 3 {
            return Err(bad());
        }
        let value: f64 = cols[0].parse().map_err(|_| bad())?;
        let q: f64 = cols[1].parse().map_err(|_| bad())?;
        let count: f64 = cols[2].parse().map_err(|_| bad())?;
        if !(value.is_finite() && (0.0..=1.0).contains(&q)) {
            return Err(bad());
        }
        let x = if q < 1.0 {
            1.0 / (1.0 - q)
        } else {
            count.max(1.0)
        };
        points.push((x, value.max(0.1)));
    }
    if points.is_empty() {
        return Err("no rows".into());
    }
    Ok(points)
}

pub fn plot(a: PlotArgs) -> anyhow::Result<()> {
    let mut curves = Vec::new();
    for (label, file) in &a.series {
        let text = std::fs::read_to_string(file)
            .map_err(|e| BadInput(format!("reading {}: {e}", file.display())))?;
        let pts = parse_hgrm(&text).map_err(|e| BadInput(format!("{}: {e}", file.display())))?;
        curves.push((label.clone(), pts));
    }
    draw(&a.out, &a.title, &curves).with_context(|| format!("plotting {}", a.out.display()))
}

fn draw(out: &Path, title: &str, curves: &[(String, Vec<(f64, f64)>)]) -> anyhow::Result<()> {
    let all = curves.iter().flat_map(|(_, p)| p.iter());
    let (mut x_hi, mut y_lo, mut y_hi) = (10.0f64, f64::MAX, 1.0f64);
    for &(x, y) in all {
        x_hi = x_hi.max(x);
        y_lo = y_lo.min(y);
        y_hi = y_hi.max(y);
    }
    let y_lo = (y_lo * 0.8).max(0.1);
    let y_hi = y_hi * 1.5;
    let x_hi = x_hi * 1.2;
    estimator_lab::figure::write_png(out, |path| {
        let root = BitMapBackend::new(path, (1100, 700)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d((1.0..x_hi).log_scale(), (y_lo..y_hi).log_scale())
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("percentile")
            .y_desc("latency (us)")
            .x_label_formatter(&|x| {
                let q = 100.0 * (1.0 - 1.0 / x);
                if q < 99.0 {
                    format!("{q:.0}%")
                } else {
                    let digits = format!("{q:.4}");
                    format!("{}%", digits.trim_end_matches('0').trim_end_matches('.'))
                }
            })
            .label_style(("sans-serif", 15))
            .draw()
            .map_err(|e| e.to_string())?;
        for (i, (label, pts)) in curves.iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label(label.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())
    })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_an_hgrm_and_refuses_garbage() {
        let text = "       Value     Percentile TotalCount 1/(1-Percentile)\n\n      10.000 0.500000000000        5           2.00\n      20.000 1.000000000000       10\n#[Mean    =       15.000, StdDeviation   =        5.000]\n";
        let p = parse_hgrm(text).expect("parses");
        assert_eq!(p, vec![(2.0, 10.0), (10.0, 20.0)]);
        assert!(parse_hgrm("abc def ghi\n").is_err());
        assert!(parse_hgrm("").is_err());
    }
}
