//! The terminal dashboard of `monitor --tui`, drawn with ratatui: what a [`Snapshot`] holds (built
//! once a second by the analysis thread, beside the status line: [`crate::analysis::Analyzer::with_dashboard`])
//! and how it is drawn ([`Dashboard`], a ratatui widget). Drawing is pure: a snapshot in, cells
//! of a ratatui `Buffer` out, so a unit test renders one into ratatui's `TestBackend`.
//!
//! The terminal itself (raw mode, alternate screen, the drawing thread, `q` / Ctrl-C, restoring
//! the terminal on every exit path) is [`terminal`].
//!
//! Layout, top to bottom: the header (run id, elapsed time, radar samples received and their rate
//! over the last second, the deadline), one table per kind of consumer (estimators; trackers in
//! multi-target runs) with latency p50/p99/max since the start and a sparkline of the largest
//! latency of each of the last [`HISTORY_S`] seconds, deadline misses, missing samples, errors
//! against truth (GOSPA for trackers) and CPU % over the last second; the busy share of each
//! core over the last second (/proc/stat, [`crate::procstat::CoreTracker`]); the newest log lines.

pub mod terminal;

use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Cell, Paragraph, Row, Table, Widget};

/// The dashboard's title (first thing on the top border).
pub const TITLE: &str = "monitor dashboard";
/// Seconds of latency history a row keeps for its sparkline.
pub const HISTORY_S: usize = 20;
/// Log lines a snapshot carries at most (the newest).
pub const LOG_LINES: usize = 6;

/// Everything the dashboard shows, as of one status tick.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Snapshot {
    /// The run id.
    pub run_id: String,
    /// Since the monitor's first event.
    pub elapsed_s: f64,
    /// Radar samples accepted so far.
    pub radar_received: u64,
    /// Radar samples accepted per second over the last status period (`None` at the first one).
    pub radar_rate_hz: Option<f64>,
    /// The emulator's nominal rate (from its status).
    pub nominal_rate_hz: Option<f64>,
    /// The deadline of an answer, us.
    pub deadline_us: f64,
    /// The emulator has published its final status.
    pub finished: bool,
    /// The estimators.
    pub estimators: Vec<ConsumerRow>,
    /// Multi-target runs: the trackers.
    pub trackers: Vec<ConsumerRow>,
    /// Scans accepted (multi-target runs only).
    pub scans_received: Option<u64>,
    /// Busy percent of each core over the last status period (core index, percent).
    pub cores: Vec<(usize, f64)>,
    /// The newest log lines (filled in by the drawing thread when it holds the log).
    pub log: Vec<String>,
    /// A footer note (e.g. "stopping: finishing the report").
    pub note: Option<String>,
}

/// One estimator or tracker.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ConsumerRow {
    /// The estimator's or tracker's name.
    pub name: String,
    /// Its algorithm's name.
    pub algo: String,
    /// Distinct seqs answered (estimates or track lists).
    pub answered: u64,
    /// Radar (scan) publish -> estimate (list) publish since the start, microseconds.
    pub latency_p50_us: Option<f64>,
    /// 99th percentile of the same, us.
    pub latency_p99_us: Option<f64>,
    /// Largest of the same, us.
    pub latency_max_us: Option<f64>,
    /// The largest latency of each of the last seconds, oldest first (`None`: nothing answered
    /// in that second).
    pub history_max_us: Vec<Option<f64>>,
    /// Answers published later than the deadline.
    pub deadline_misses: u64,
    /// Seqs of its window without an answer (up to the newest radar seq less those in flight).
    pub missing: u64,
    /// Errors against the truth (GOSPA for trackers).
    pub accuracy: Accuracy,
    /// Share of one core over the last status period.
    pub cpu_percent: Option<f64>,
}

/// Errors against truth, where truth exists.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub enum Accuracy {
    /// No truth (a CSV replay) or nothing paired yet.
    #[default]
    None,
    /// RMS errors of an estimator.
    Truth {
        /// Position RMS, m.
        pos_m: Option<f64>,
        /// Heading RMS, deg.
        psi_deg: Option<f64>,
        /// Speed RMS, m/s.
        v_mps: Option<f64>,
    },
    /// Mean GOSPA of a tracker.
    Gospa {
        /// Mean GOSPA, m.
        mean_m: Option<f64>,
    },
}

/// The dashboard widget: `frame.render_widget(Dashboard(&snapshot), frame.area())`.
#[derive(Debug, Clone, Copy)]
pub struct Dashboard<'a>(pub &'a Snapshot);

const BARS: [char; 8] = ['▁', '▂', '▃', '▄', '▅', '▆', '▇', '█'];

/// A text sparkline of `values` (one character each, scaled to their largest; a gap is ' ').
pub fn sparkline(values: &[Option<f64>]) -> String {
    let top = values
        .iter()
        .flatten()
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0_f64, f64::max);
    values
        .iter()
        .map(|v| match v {
            Some(v) if v.is_finite() && top > 0.0 => {
                let i = ((v / top) * (BARS.len() - 1) as f64).round() as usize;
                BARS[i.min(BARS.len() - 1)]
            }
            Some(v) if v.is_finite() => BARS[0],
            _ => ' ',
        })
        .collect()
}

/// A number with about three significant digits ("-" for none).
pub fn num(v: Option<f64>) -> String {
    match v {
        None => "-".into(),
        Some(v) if !v.is_finite() => "nan".into(),
        Some(0.0) => "0".into(),
        Some(v) => {
            let a = v.abs();
            if (1e-3..1e5).contains(&a) {
                let decimals = (2 - a.log10().floor() as i32).clamp(0, 5) as usize;
                format!("{v:.decimals$}")
            } else {
                format!("{v:.2e}")
            }
        }
    }
}

/// A bar of `width` cells filled to `percent`.
fn bar(percent: f64, width: usize) -> String {
    let filled = ((percent.clamp(0.0, 100.0) / 100.0) * width as f64).round() as usize;
    let mut s = String::with_capacity(width * 3);
    s.extend(std::iter::repeat_n('█', filled));
    s.extend(std::iter::repeat_n('░', width - filled.min(width)));
    s
}

fn header_lines(s: &Snapshot) -> Vec<Line<'static>> {
    let rate = match (s.radar_rate_hz, s.nominal_rate_hz) {
        (Some(r), Some(n)) => format!("{} Hz (nominal {})", num(Some(r)), num(Some(n))),
        (Some(r), None) => format!("{} Hz", num(Some(r))),
        (None, Some(n)) => format!("- Hz (nominal {})", num(Some(n))),
        (None, None) => "- Hz".into(),
    };
    let phase = if s.finished {
        "emulator finished"
    } else {
        "running"
    };
    let bold = Style::default().add_modifier(Modifier::BOLD);
    let mut first = vec![
        Span::styled("run ", bold),
        Span::raw(s.run_id.clone()),
        Span::styled("   elapsed ", bold),
        Span::raw(format!("{:.0} s", s.elapsed_s)),
        Span::styled("   radar ", bold),
        Span::raw(format!("{} received, {rate}", s.radar_received)),
    ];
    if let Some(n) = s.scans_received {
        first.push(Span::styled("   scans ", bold));
        first.push(Span::raw(n.to_string()));
    }
    vec![
        Line::from(first),
        Line::from(vec![
            Span::styled("deadline ", bold),
            Span::raw(format!("{} us", num(Some(s.deadline_us)))),
            Span::styled("   ", bold),
            Span::raw(phase),
        ]),
    ]
}

fn consumer_table<'a>(rows: &'a [ConsumerRow], trackers: bool) -> Table<'a> {
    let acc_titles: [&str; 3] = if trackers {
        ["gospa m", "", ""]
    } else {
        ["pos m", "psi deg", "V m/s"]
    };
    let header = Row::new(
        [
            "name",
            "algo",
            if trackers { "lists" } else { "estimates" },
            "p50 us",
            "p99 us",
            "max us",
            "max us, last 20 s",
            "dl miss",
            "missing",
            acc_titles[0],
            acc_titles[1],
            acc_titles[2],
            "cpu %",
        ]
        .map(|h| Cell::from(h).style(Style::default().add_modifier(Modifier::BOLD))),
    );
    let body = rows.iter().map(|r| {
        let (a, b, c) = match r.accuracy {
            Accuracy::None => ("-".to_string(), "-".to_string(), "-".to_string()),
            Accuracy::Truth {
                pos_m,
                psi_deg,
                v_mps,
            } => (num(pos_m), num(psi_deg), num(v_mps)),
            Accuracy::Gospa { mean_m } => (num(mean_m), String::new(), String::new()),
        };
        let warn = |bad: bool| {
            if bad {
                Style::default().fg(Color::Red)
            } else {
                Style::default()
            }
        };
        Row::new(vec![
            Cell::from(r.name.clone()),
            Cell::from(r.algo.clone()),
            Cell::from(r.answered.to_string()),
            Cell::from(num(r.latency_p50_us)),
            Cell::from(num(r.latency_p99_us)),
            Cell::from(num(r.latency_max_us)),
            Cell::from(sparkline(&r.history_max_us)).style(Style::default().fg(Color::Cyan)),
            Cell::from(r.deadline_misses.to_string()).style(warn(r.deadline_misses > 0)),
            Cell::from(r.missing.to_string()).style(warn(r.missing > 0)),
            Cell::from(a),
            Cell::from(b),
            Cell::from(c),
            Cell::from(crate::procstat::format_cpu_percent(r.cpu_percent)),
        ])
    });
    // The longest name and algorithm (names have at most 31 bytes on the wire).
    let name_w = rows
        .iter()
        .map(|r| r.name.len())
        .max()
        .unwrap_or(0)
        .clamp(4, 31) as u16;
    let algo_w = rows
        .iter()
        .map(|r| r.algo.len())
        .max()
        .unwrap_or(0)
        .clamp(4, 16) as u16;
    let widths = [
        Constraint::Length(name_w),
        Constraint::Length(algo_w),
        Constraint::Length(9),
        Constraint::Length(7),
        Constraint::Length(7),
        Constraint::Length(7),
        Constraint::Length(HISTORY_S as u16),
        Constraint::Length(7),
        Constraint::Length(7),
        Constraint::Length(9),
        Constraint::Length(8),
        Constraint::Length(8),
        Constraint::Length(6),
    ];
    Table::new(body, widths).header(header).column_spacing(1)
}

fn core_lines(cores: &[(usize, f64)], width: u16) -> Vec<Line<'static>> {
    // "cpu12 ██████████░░░░░░░░░░ 100%  " is 31 cells.
    const BAR: usize = 20;
    const CELL: usize = 31;
    let per_line = (usize::from(width) / CELL).max(1);
    if cores.is_empty() {
        return vec![Line::from("(no /proc/stat sample yet)")];
    }
    cores
        .chunks(per_line)
        .map(|chunk| {
            let spans: Vec<Span<'static>> = chunk
                .iter()
                .flat_map(|&(cpu, busy)| {
                    let color = if busy >= 90.0 {
                        Color::Red
                    } else if busy >= 60.0 {
                        Color::Yellow
                    } else {
                        Color::Green
                    };
                    [
                        Span::raw(format!("{:<6}", format!("cpu{cpu}"))),
                        Span::styled(bar(busy, BAR), Style::default().fg(color)),
                        Span::raw(format!(" {busy:>3.0}%  ")),
                    ]
                })
                .collect();
            Line::from(spans)
        })
        .collect()
}

impl Widget for Dashboard<'_> {
    fn render(self, area: Rect, buf: &mut Buffer) {
        let s = self.0;
        let table_h = |n: usize| (n.max(1) + 3) as u16; // header, rows, two borders
        let core_h = {
            let per_line = (usize::from(area.width.saturating_sub(2)) / 31).max(1);
            (s.cores.len().max(1).div_ceil(per_line) + 2) as u16
        };
        let mut constraints = vec![
            Constraint::Length(4),
            Constraint::Length(table_h(s.estimators.len())),
        ];
        if !s.trackers.is_empty() {
            constraints.push(Constraint::Length(table_h(s.trackers.len())));
        }
        constraints.push(Constraint::Length(core_h));
        constraints.push(Constraint::Length(LOG_LINES as u16 + 2));
        constraints.push(Constraint::Min(0));
        let areas = Layout::vertical(constraints).split(area);
        let mut next = areas.iter().copied();
        let mut take = || next.next().unwrap_or_default();

        let title = Line::from(vec![Span::styled(
            format!(" {TITLE} "),
            Style::default().add_modifier(Modifier::BOLD),
        )]);
        Paragraph::new(header_lines(s))
            .block(Block::default().borders(Borders::ALL).title(title))
            .render(take(), buf);

        let est_title = " estimators: latency radar publish -> estimate publish ";
        consumer_table(&s.estimators, false)
            .block(Block::default().borders(Borders::ALL).title(est_title))
            .render(take(), buf);
        if !s.trackers.is_empty() {
            consumer_table(&s.trackers, true)
                .block(
                    Block::default()
                        .borders(Borders::ALL)
                        .title(" trackers: latency scan publish -> track list publish "),
                )
                .render(take(), buf);
        }

        let cores_area = take();
        Paragraph::new(core_lines(&s.cores, cores_area.width.saturating_sub(2)))
            .block(
                Block::default()
                    .borders(Borders::ALL)
                    .title(" cores: busy over the last second (/proc/stat) "),
            )
            .render(cores_area, buf);

        let footer = s.note.clone().unwrap_or_else(|| {
            "q or Ctrl-C: stop the monitor (the report is still written)".into()
        });
        let log: Vec<Line> = if s.log.is_empty() {
            vec![Line::from("(no log lines)")]
        } else {
            s.log.iter().map(|l| Line::from(l.clone())).collect()
        };
        let log_area = take();
        // The newest lines at the bottom: skip what does not fit.
        let fits = usize::from(log_area.height.saturating_sub(2));
        let skip = log.len().saturating_sub(fits) as u16;
        Paragraph::new(log)
            .scroll((skip, 0))
            .block(
                Block::default()
                    .borders(Borders::ALL)
                    .title(" log ")
                    .title_bottom(Line::from(format!(" {footer} "))),
            )
            .render(log_area, buf);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ratatui::backend::TestBackend;
    use ratatui::Terminal;

    fn row(name: &str, p50: f64, p99: f64) -> ConsumerRow {
        ConsumerRow {
            name: name.into(),
            algo: name.into(),
            answered: 4000,
            latency_p50_us: Some(p50),
            latency_p99_us: Some(p99),
            latency_max_us: Some(812.0),
            history_max_us: vec![Some(100.0), None, Some(812.0), Some(400.0)],
            deadline_misses: 2,
            missing: 0,
            accuracy: Accuracy::Truth {
                pos_m: Some(0.0123),
                psi_deg: Some(0.57),
                v_mps: Some(0.031),
            },
            cpu_percent: Some(12.5),
        }
    }

    fn text_of(buf: &Buffer) -> String {
        let w = usize::from(buf.area.width);
        buf.content()
            .chunks(w)
            .map(|line| line.iter().map(|c| c.symbol()).collect::<String>())
            .collect::<Vec<_>>()
            .join("\n")
    }

    fn render(s: &Snapshot, w: u16, h: u16) -> String {
        let mut t = Terminal::new(TestBackend::new(w, h)).expect("a test terminal");
        t.draw(|f| f.render_widget(Dashboard(s), f.area()))
            .expect("drawn");
        text_of(t.backend().buffer())
    }

    fn snapshot() -> Snapshot {
        Snapshot {
            run_id: "tui-unit".into(),
            elapsed_s: 4.2,
            radar_received: 4200,
            radar_rate_hz: Some(1000.0),
            nominal_rate_hz: Some(1000.0),
            deadline_us: 1000.0,
            finished: false,
            estimators: vec![row("ycoo", 41.5, 236.0), row("luenberger", 38.26, 199.0)],
            trackers: Vec::new(),
            scans_received: None,
            cores: vec![(0, 63.0), (1, 7.0)],
            log: vec!["run 'tui-unit' listening".into()],
            note: None,
        }
    }

    #[test]
    fn the_dashboard_shows_names_percentiles_and_core_loads() {
        let text = render(&snapshot(), 140, 30);
        for want in [
            TITLE,
            "tui-unit",
            "ycoo",
            "luenberger",
            "41.5",
            "236",
            "38.3",
            "199",
            "812",
            "4200 received, 1000 Hz",
            "cpu0",
            "63%",
            "cpu1",
            "7%",
            "listening",
            "12.5",
            "max us, last 20 s",
            "0.0123",
        ] {
            assert!(text.contains(want), "no '{want}' in\n{text}");
        }
        assert!(!text.contains("trackers:"), "{text}");
    }

    #[test]
    fn trackers_get_their_table_with_gospa() {
        let mut s = snapshot();
        s.estimators.clear();
        let mut t = row("ekf-tracker", 120.0, 900.0);
        t.accuracy = Accuracy::Gospa { mean_m: Some(1.75) };
        s.trackers.push(t);
        s.scans_received = Some(77);
        let text = render(&s, 140, 30);
        for want in [
            "trackers:",
            "ekf-tracker",
            "gospa m",
            "1.75",
            "scans 77",
            "900",
        ] {
            assert!(text.contains(want), "no '{want}' in\n{text}");
        }
    }

    #[test]
    fn a_tiny_or_empty_terminal_does_not_panic() {
        let s = snapshot();
        for (w, h) in [(0, 0), (1, 1), (20, 5), (80, 24)] {
            let mut t = Terminal::new(TestBackend::new(w, h)).expect("a test terminal");
            t.draw(|f| f.render_widget(Dashboard(&s), f.area()))
                .expect("drawn");
        }
        let empty = Snapshot::default();
        assert!(render(&empty, 100, 20).contains(TITLE));
    }

    #[test]
    fn sparklines_scale_to_their_largest_value() {
        assert_eq!(
            sparkline(&[Some(0.0), Some(50.0), None, Some(100.0)]),
            "▁▅ █"
        );
        assert_eq!(sparkline(&[Some(0.0), Some(f64::NAN)]), "▁ ");
        assert_eq!(sparkline(&[]), "");
    }

    #[test]
    fn numbers_keep_about_three_digits() {
        assert_eq!(num(None), "-");
        assert_eq!(num(Some(0.0)), "0");
        assert_eq!(num(Some(236.4)), "236");
        assert_eq!(num(Some(41.54)), "41.5");
        assert_eq!(num(Some(1.234)), "1.23");
        assert_eq!(num(Some(0.01234)), "0.0123");
        assert_eq!(num(Some(99_999.0)), "99999");
        assert_eq!(num(Some(1.5e-5)), "1.50e-5");
        assert_eq!(bar(50.0, 4), "██░░");
        assert_eq!(bar(250.0, 2), "██");
    }
}
