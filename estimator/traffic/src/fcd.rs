//! Traffic from the SUMO traffic simulator: its floating-car-data output (`sumo --fcd-output`)
//! read into per-vehicle trajectories ([`read_fcd`], [`parse_fcd`]), and those seen by the
//! radar of [`crate::simulate::RadarSampler`] as the same scans `estimator traffic export`
//! writes ([`FcdScans`]).
//!
//! # The file
//!
//! `<fcd-export>` holds `<timestep time="t">` elements (times strictly increasing), each with
//! one `<vehicle>` per vehicle in the network at that time; other elements (`<person>`,
//! `<container>`, ...) are skipped. Of a vehicle's attributes, `id`, `x`, `y` (m), `angle` (deg)
//! and `speed` (m/s) are required, `type` and `length` (m) optional, any others ignored.
//!
//! # Conversions
//!
//! * SUMO's position is the **front bumper**; the centre is half the vehicle's length back
//!   along its heading. The length is the vehicle's `length` attribute if present (SUMO writes
//!   none by default), else the length given for its `type` in [`FcdOptions::type_lengths`],
//!   else [`FcdOptions::default_length_m`] ([`DEFAULT_LENGTH_M`] = 5 m, SUMO's default
//!   passenger car).
//! * SUMO's `angle` is in degrees clockwise from north (+Y); the project's heading `psi` is in
//!   radians counter-clockwise from +X: `psi = pi/2 - angle * pi/180`, wrapped to `[-pi, pi)`
//!   ([`heading_from_sumo_angle`]).
//! * Vehicles are numbered `1, 2, ...` in the order of their first appearance in the file (the
//!   truth CSV's `id`; [`FcdTrajectory::sumo_id`] keeps SUMO's).
//!
//! # Scans
//!
//! Scan `k` is at `t = k / rate_hz` for every `k` with `t` within the file's first and last
//! timestep (and within `[begin_s, end_s]` when given). A vehicle is present at `t` if it has a
//! sample there (to 1e-6 s) or samples on both sides at most [`MAX_SAMPLE_GAP_S`] apart, between
//! which its centre, speed and heading are interpolated linearly (the heading the short way
//! round). The field of view is the one given, else the bounding box of every vehicle's centre
//! over the scans' time span, widened to whole metres.
//!
//! Every error names the file, the line (where the element ends) and the attribute.

use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

use quick_xml::events::{BytesStart, Event};
use quick_xml::{Reader, XmlVersion};
use vehicle::State;

use crate::fov::{FieldOfView, Rectangle};
use crate::scene::{Radar, SceneError};
use crate::simulate::{RadarSampler, Scan, TruthRow};

/// Length of a vehicle whose length the file does not give and whose type has none, m.
pub const DEFAULT_LENGTH_M: f64 = 5.0;
/// Largest FCD file read, bytes.
pub const MAX_FCD_FILE_BYTES: u64 = 4 << 30;
/// Longest gap between two samples of a vehicle across which it is interpolated, s.
pub const MAX_SAMPLE_GAP_S: f64 = 1.0;

/// Everything that can be wrong with an FCD file or an import request.
#[derive(Debug, thiserror::Error)]
pub enum FcdError {
    /// The file could not be read.
    #[error("{file}: cannot read FCD file: {source}")]
    Io {
        /// The file, as named in messages.
        file: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file is larger than the limit.
    #[error("{file}: FCD file is {bytes} bytes, more than the limit of {limit} bytes")]
    TooLarge {
        /// The file, as named in messages.
        file: String,
        /// Its size, bytes.
        bytes: u64,
        /// The largest size read, bytes.
        limit: u64,
    },
    /// Not well-formed XML.
    #[error("{file}:{line}: malformed XML: {message}")]
    Xml {
        /// The file, as named in messages.
        file: String,
        /// The line (1-based).
        line: u64,
        /// The XML reader's message.
        message: String,
    },
    /// An attribute that does not parse or is out of range.
    #[error("{file}:{line}: <{element}> attribute `{attribute}`: {message}: '{text}'")]
    Attribute {
        /// The file, as named in messages.
        file: String,
        /// The line (1-based).
        line: u64,
        /// The element.
        element: &'static str,
        /// The attribute.
        attribute: String,
        /// Its text.
        text: String,
        /// What is wrong with it.
        message: String,
    },
    /// A required attribute is missing.
    #[error("{file}:{line}: <{element}> has no attribute `{attribute}`")]
    MissingAttribute {
        /// The file, as named in messages.
        file: String,
        /// The line (1-based).
        line: u64,
        /// The element.
        element: &'static str,
        /// The attribute missing.
        attribute: String,
    },
    /// A `<vehicle>` outside a `<timestep>`, a timestep not after the previous one, a vehicle
    /// twice in one timestep.
    #[error("{file}:{line}: {message}")]
    Structure {
        /// The file, as named in messages.
        file: String,
        /// The line (1-based).
        line: u64,
        /// What is wrong.
        message: String,
    },
    /// The file has no vehicle.
    #[error("{file}: no <vehicle> in the file")]
    NoVehicles {
        /// The file, as named in messages.
        file: String,
    },
    /// An option out of range (a length, a rate, a time window).
    #[error("{what}: {message}")]
    Option {
        /// What is out of range (a vehicle type's length, the rate, ...).
        what: String,
        /// What is wrong with its value.
        message: String,
    },
    /// The radar asked for is not valid.
    #[error(transparent)]
    Radar(#[from] SceneError),
}

/// How to read a file: vehicle lengths (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct FcdOptions {
    /// Length of a vehicle without a `length` attribute whose type is not in `type_lengths`.
    pub default_length_m: f64,
    /// Lengths by SUMO vehicle type id.
    pub type_lengths: Vec<(String, f64)>,
}

impl Default for FcdOptions {
    fn default() -> Self {
        Self {
            default_length_m: DEFAULT_LENGTH_M,
            type_lengths: Vec::new(),
        }
    }
}

/// One sample of a vehicle, at its centre, in the project's conventions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FcdSample {
    /// Time of the sample, s.
    pub t_s: f64,
    /// Centre, speed, heading (`psi` counter-clockwise from +X, wrapped to `[-pi, pi)`).
    pub state: State,
}

/// One vehicle's samples, in time order.
#[derive(Debug, Clone, PartialEq)]
pub struct FcdTrajectory {
    /// `1, 2, ...` by first appearance (module docs).
    pub id: u64,
    /// The vehicle's id in the SUMO file.
    pub sumo_id: String,
    /// SUMO's vehicle type (empty when the file has no `type`).
    pub vtype: String,
    /// The length used for the bumper-to-centre shift, m.
    pub length_m: f64,
    /// Its samples, in time order.
    pub samples: Vec<FcdSample>,
}

/// The vehicles of one FCD file.
#[derive(Debug, Clone, PartialEq)]
pub struct FcdTraffic {
    /// The file, for messages.
    pub origin: String,
    /// In id order.
    pub trajectories: Vec<FcdTrajectory>,
    /// First and last timestep.
    pub t_first_s: f64,
    /// Last timestep, s.
    pub t_last_s: f64,
    /// Number of timesteps.
    pub n_timesteps: u64,
}

/// SUMO's `angle` (degrees clockwise from north) as the project's heading (module docs).
pub fn heading_from_sumo_angle(angle_deg: f64) -> f64 {
    let psi = std::f64::consts::FRAC_PI_2 - angle_deg.to_radians();
    wrap_pi(psi)
}

/// An angle wrapped to `[-pi, pi)`.
fn wrap_pi(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    (a + PI).rem_euclid(TAU) - PI
}

/// Reads an FCD file (module docs).
pub fn read_fcd(path: impl AsRef<Path>, opts: &FcdOptions) -> Result<FcdTraffic, FcdError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let io = |source| FcdError::Io {
        file: file.clone(),
        source,
    };
    let f = std::fs::File::open(path).map_err(io)?;
    let bytes = f.metadata().map_err(io)?.len();
    if bytes > MAX_FCD_FILE_BYTES {
        return Err(FcdError::TooLarge {
            file,
            bytes,
            limit: MAX_FCD_FILE_BYTES,
        });
    }
    let mut text = Vec::with_capacity(bytes as usize);
    f.take(MAX_FCD_FILE_BYTES + 1)
        .read_to_end(&mut text)
        .map_err(io)?;
    parse_fcd(&text, &file, opts)
}

/// Where the parser is: the file, and the line count up to a byte offset (offsets only grow).
struct Cursor<'a> {
    text: &'a [u8],
    file: &'a str,
    counted_to: usize,
    line: u64,
}

impl Cursor<'_> {
    /// The line of byte `pos` (1-based).
    fn line_at(&mut self, pos: u64) -> u64 {
        let pos = (pos as usize).min(self.text.len());
        if pos > self.counted_to {
            let newlines = self.text[self.counted_to..pos]
                .iter()
                .filter(|&&b| b == b'\n')
                .count();
            self.line += newlines as u64;
            self.counted_to = pos;
        }
        self.line
    }
}

/// One `<vehicle>`'s attributes as read.
struct VehicleRow {
    id: String,
    vtype: String,
    front_x_m: f64,
    front_y_m: f64,
    angle_deg: f64,
    v_mps: f64,
    length_m: Option<f64>,
}

/// Parses FCD text; `origin` names it in errors (module docs).
pub fn parse_fcd(text: &[u8], origin: &str, opts: &FcdOptions) -> Result<FcdTraffic, FcdError> {
    check_options(opts)?;
    let mut reader = Reader::from_reader(text);
    reader.config_mut().trim_text(true);
    let mut at = Cursor {
        text,
        file: origin,
        counted_to: 0,
        line: 1,
    };
    let mut b = Builder::new(opts);
    loop {
        let event = reader.read_event().map_err(|e| FcdError::Xml {
            file: origin.to_string(),
            line: at.line_at(reader.error_position()),
            message: e.to_string(),
        })?;
        let line = at.line_at(reader.buffer_position().saturating_sub(1));
        match event {
            Event::Eof => break,
            Event::Start(e) | Event::Empty(e) if e.name().as_ref() == "timestep" => {
                let t_s = number(&e, "timestep", "time", &mut at, line)?;
                b.timestep(t_s, &at, line)?;
            }
            Event::Start(e) | Event::Empty(e) if e.name().as_ref() == "vehicle" => {
                let row = vehicle_row(&e, &mut at, line)?;
                b.vehicle(row, &at, line)?;
            }
            _ => {}
        }
    }
    b.finish(origin)
}

fn check_options(opts: &FcdOptions) -> Result<(), FcdError> {
    let lengths = std::iter::once(("default".to_string(), opts.default_length_m))
        .chain(opts.type_lengths.iter().cloned());
    for (what, len) in lengths {
        if !(len.is_finite() && len > 0.0 && len <= 100.0) {
            return Err(FcdError::Option {
                what: format!("length of vehicle type '{what}'"),
                message: format!("must be finite and within (0, 100] m, got {len}"),
            });
        }
    }
    Ok(())
}

/// The value of an attribute, unescaped, if present.
fn attribute(
    e: &BytesStart<'_>,
    element: &'static str,
    name: &str,
    at: &mut Cursor<'_>,
    line: u64,
) -> Result<Option<String>, FcdError> {
    for a in e.attributes() {
        let a = a.map_err(|err| FcdError::Xml {
            file: at.file.to_string(),
            line,
            message: format!("<{element}>: {err}"),
        })?;
        if a.key.as_ref() == name {
            let v =
                a.normalized_value(XmlVersion::Implicit1_0)
                    .map_err(|err| FcdError::Attribute {
                        file: at.file.to_string(),
                        line,
                        element,
                        attribute: name.to_string(),
                        text: a.value.to_string(),
                        message: err.to_string(),
                    })?;
            return Ok(Some(v.into_owned()));
        }
    }
    Ok(None)
}

/// A required attribute.
fn required(
    e: &BytesStart<'_>,
    element: &'static str,
    name: &str,
    at: &mut Cursor<'_>,
    line: u64,
) -> Result<String, FcdError> {
    attribute(e, element, name, at, line)?.ok_or_else(|| FcdError::MissingAttribute {
        file: at.file.to_string(),
        line,
        element,
        attribute: name.to_string(),
    })
}

/// A finite number.
fn parse_number(
    text: &str,
    element: &'static str,
    name: &str,
    at: &Cursor<'_>,
    line: u64,
) -> Result<f64, FcdError> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        other => Err(FcdError::Attribute {
            file: at.file.to_string(),
            line,
            element,
            attribute: name.to_string(),
            text: text.to_string(),
            message: if other.is_ok() {
                "must be finite".into()
            } else {
                "not a number".into()
            },
        }),
    }
}

/// A required finite number.
fn number(
    e: &BytesStart<'_>,
    element: &'static str,
    name: &str,
    at: &mut Cursor<'_>,
    line: u64,
) -> Result<f64, FcdError> {
    let text = required(e, element, name, at, line)?;
    parse_number(&text, element, name, at, line)
}

fn vehicle_row(e: &BytesStart<'_>, at: &mut Cursor<'_>, line: u64) -> Result<VehicleRow, FcdError> {
    let el = "vehicle";
    let length_m = match attribute(e, el, "length", at, line)? {
        Some(text) => {
            let len = parse_number(&text, el, "length", at, line)?;
            if len <= 0.0 {
                return Err(FcdError::Attribute {
                    file: at.file.to_string(),
                    line,
                    element: el,
                    attribute: "length".into(),
                    text,
                    message: "must be > 0".into(),
                });
            }
            Some(len)
        }
        None => None,
    };
    Ok(VehicleRow {
        id: required(e, el, "id", at, line)?,
        vtype: attribute(e, el, "type", at, line)?.unwrap_or_default(),
        front_x_m: number(e, el, "x", at, line)?,
        front_y_m: number(e, el, "y", at, line)?,
        angle_deg: number(e, el, "angle", at, line)?,
        v_mps: number(e, el, "speed", at, line)?,
        length_m,
    })
}

/// Collects the trajectories while the file is read.
struct Builder<'o> {
    opts: &'o FcdOptions,
    t_s: Option<f64>,
    t_first_s: Option<f64>,
    n_timesteps: u64,
    by_sumo_id: HashMap<String, usize>,
    trajectories: Vec<FcdTrajectory>,
}

impl<'o> Builder<'o> {
    fn new(opts: &'o FcdOptions) -> Self {
        Self {
            opts,
            t_s: None,
            t_first_s: None,
            n_timesteps: 0,
            by_sumo_id: HashMap::new(),
            trajectories: Vec::new(),
        }
    }

    fn structure(at: &Cursor<'_>, line: u64, message: String) -> FcdError {
        FcdError::Structure {
            file: at.file.to_string(),
            line,
            message,
        }
    }

    fn timestep(&mut self, t_s: f64, at: &Cursor<'_>, line: u64) -> Result<(), FcdError> {
        if let Some(prev) = self.t_s {
            if t_s <= prev {
                let m = format!("<timestep> time {t_s} s is not after the previous one, {prev} s");
                return Err(Self::structure(at, line, m));
            }
        }
        self.t_s = Some(t_s);
        self.t_first_s.get_or_insert(t_s);
        self.n_timesteps += 1;
        Ok(())
    }

    fn length_of(&self, row: &VehicleRow) -> f64 {
        row.length_m.unwrap_or_else(|| {
            let by_type = self.opts.type_lengths.iter().find(|(t, _)| *t == row.vtype);
            by_type.map_or(self.opts.default_length_m, |&(_, len)| len)
        })
    }

    fn vehicle(&mut self, row: VehicleRow, at: &Cursor<'_>, line: u64) -> Result<(), FcdError> {
        let Some(t_s) = self.t_s else {
            let m = format!("<vehicle id=\"{}\"> outside a <timestep>", row.id);
            return Err(Self::structure(at, line, m));
        };
        let length_m = self.length_of(&row);
        let psi_rad = heading_from_sumo_angle(row.angle_deg);
        let (s, c) = psi_rad.sin_cos();
        let half = 0.5 * length_m;
        let state = State::new(
            row.front_x_m - half * c,
            row.front_y_m - half * s,
            row.v_mps,
            psi_rad,
        );
        let n = self.trajectories.len();
        let i = *self.by_sumo_id.entry(row.id.clone()).or_insert(n);
        if i == n {
            self.trajectories.push(FcdTrajectory {
                id: n as u64 + 1,
                sumo_id: row.id.clone(),
                vtype: row.vtype.clone(),
                length_m,
                samples: Vec::new(),
            });
        }
        let tr = &mut self.trajectories[i];
        if tr.samples.last().is_some_and(|p| p.t_s == t_s) {
            let m = format!("vehicle '{}' appears twice at t = {t_s} s", row.id);
            return Err(Self::structure(at, line, m));
        }
        tr.samples.push(FcdSample { t_s, state });
        Ok(())
    }

    fn finish(self, origin: &str) -> Result<FcdTraffic, FcdError> {
        let (Some(t_first_s), Some(t_last_s)) = (self.t_first_s, self.t_s) else {
            return Err(FcdError::NoVehicles {
                file: origin.to_string(),
            });
        };
        if self.trajectories.is_empty() {
            return Err(FcdError::NoVehicles {
                file: origin.to_string(),
            });
        }
        Ok(FcdTraffic {
            origin: origin.to_string(),
            trajectories: self.trajectories,
            t_first_s,
            t_last_s,
            n_timesteps: self.n_timesteps,
        })
    }
}

/// The radar and the time window of an import (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FcdRadar {
    /// Scans per second.
    pub rate_hz: f64,
    /// Per-axis noise sigma, m.
    pub sigma_m: f64,
    /// Probability that a vehicle inside the field of view is detected in a scan.
    pub p_detect: f64,
    /// Mean number of clutter detections per scan.
    pub clutter_per_scan: f64,
    /// `None`: the bounding box of the vehicles (module docs).
    pub fov: Option<FieldOfView>,
    /// Seed of the detection and clutter noise.
    pub seed: u64,
    /// Scans from this time on (default: the first timestep).
    pub begin_s: Option<f64>,
    /// Scans up to this time (default: the last timestep).
    pub end_s: Option<f64>,
}

/// The state of a trajectory at `t_s` (module docs), if present; `from` is where to start
/// looking and is moved on (scan times only grow).
pub(crate) fn state_at(tr: &FcdTrajectory, t_s: f64, from: &mut usize) -> Option<State> {
    let s = &tr.samples;
    while *from + 1 < s.len() && s[*from + 1].t_s <= t_s + 1e-6 {
        *from += 1;
    }
    let a = s.get(*from)?;
    if (a.t_s - t_s).abs() <= 1e-6 {
        return Some(a.state);
    }
    let b = s.get(*from + 1)?;
    if !(a.t_s < t_s && t_s < b.t_s && b.t_s - a.t_s <= MAX_SAMPLE_GAP_S) {
        return None;
    }
    let w = (t_s - a.t_s) / (b.t_s - a.t_s);
    let lerp = |p: f64, q: f64| p + w * (q - p);
    let dpsi = wrap_pi(b.state.psi_rad - a.state.psi_rad);
    Some(State::new(
        lerp(a.state.x_m, b.state.x_m),
        lerp(a.state.y_m, b.state.y_m),
        lerp(a.state.v_mps, b.state.v_mps),
        wrap_pi(a.state.psi_rad + w * dpsi),
    ))
}

/// The scans of imported traffic (module docs), one per radar period.
pub struct FcdScans {
    traffic: FcdTraffic,
    sampler: RadarSampler,
    rate_hz: f64,
    /// Next and last scan index.
    k: u64,
    k_last: u64,
    /// Per trajectory, the sample at or before the last scan.
    cursors: Vec<usize>,
}

impl FcdScans {
    /// The scans of `traffic` under `radar`; the window and radar are checked here.
    pub fn new(traffic: FcdTraffic, radar: &FcdRadar) -> Result<Self, FcdError> {
        let (k_first, k_last) = scan_range(&traffic, radar)?;
        let fov = match radar.fov {
            Some(f) => f,
            None => bounding_box(&traffic, k_first, k_last, radar.rate_hz),
        };
        let r = Radar {
            fov,
            rate_hz: radar.rate_hz,
            sigma_x_m: radar.sigma_m,
            sigma_y_m: radar.sigma_m,
            p_detect: radar.p_detect,
            clutter_per_scan: radar.clutter_per_scan,
        };
        let sampler = RadarSampler::new(r, radar.seed, &traffic.origin)?;
        Ok(Self {
            cursors: vec![0; traffic.trajectories.len()],
            traffic,
            sampler,
            rate_hz: radar.rate_hz,
            k: k_first,
            k_last,
        })
    }

    /// The radar in use (with the field of view worked out).
    pub fn radar(&self) -> &Radar {
        self.sampler.radar()
    }

    /// The vehicles imported.
    pub fn traffic(&self) -> &FcdTraffic {
        &self.traffic
    }

    /// Scans still to come.
    pub fn remaining(&self) -> u64 {
        (self.k_last + 1).saturating_sub(self.k)
    }
}

impl Iterator for FcdScans {
    type Item = Scan;
    fn next(&mut self) -> Option<Scan> {
        if self.k > self.k_last {
            return None;
        }
        let k = self.k;
        self.k += 1;
        let t_s = k as f64 / self.rate_hz;
        let present: Vec<TruthRow> = self
            .traffic
            .trajectories
            .iter()
            .zip(&mut self.cursors)
            .filter_map(|(tr, from)| {
                state_at(tr, t_s, from).map(|state| TruthRow { id: tr.id, state })
            })
            .collect();
        Some(self.sampler.scan(k, t_s, present))
    }
}

/// The first and last scan index within the file and the window.
fn scan_range(traffic: &FcdTraffic, radar: &FcdRadar) -> Result<(u64, u64), FcdError> {
    let bad = |what: &str, message: String| {
        Err(FcdError::Option {
            what: what.to_string(),
            message,
        })
    };
    let r = radar.rate_hz;
    if !(r.is_finite() && r > 0.0 && r <= crate::scene::MAX_RATE_HZ) {
        return bad(
            "rate",
            format!("must be in (0, {}] Hz, got {r}", crate::scene::MAX_RATE_HZ),
        );
    }
    let t0 = radar
        .begin_s
        .unwrap_or(traffic.t_first_s)
        .max(traffic.t_first_s);
    let t1 = radar
        .end_s
        .unwrap_or(traffic.t_last_s)
        .min(traffic.t_last_s);
    let k0 = (t0 * r - 1e-6).ceil().max(0.0);
    let k1 = (t1 * r + 1e-6).floor();
    if !(t0.is_finite() && t1.is_finite() && k1 >= k0) {
        return bad(
            "time window",
            format!(
                "no scan at {r} Hz between {t0} s and {t1} s (the file spans {} to {} s)",
                traffic.t_first_s, traffic.t_last_s
            ),
        );
    }
    Ok((k0 as u64, k1 as u64))
}

/// The bounding box of every centre at the scans `k_first..=k_last`, widened to whole metres.
fn bounding_box(traffic: &FcdTraffic, k_first: u64, k_last: u64, rate_hz: f64) -> FieldOfView {
    let (t0, t1) = (
        k_first as f64 / rate_hz - 1e-6,
        k_last as f64 / rate_hz + 1e-6,
    );
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    let inside = traffic
        .trajectories
        .iter()
        .flat_map(|tr| &tr.samples)
        .filter(|s| (t0..=t1).contains(&s.t_s));
    for s in inside {
        x0 = x0.min(s.state.x_m);
        x1 = x1.max(s.state.x_m);
        y0 = y0.min(s.state.y_m);
        y1 = y1.max(s.state.y_m);
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    FieldOfView::Rectangle(Rectangle {
        x_min_m: x0.floor() - 1.0,
        x_max_m: x1.ceil() + 1.0,
        y_min_m: y0.floor() - 1.0,
        y_max_m: y1.ceil() + 1.0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const SNIPPET: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fcd-export>
    <timestep time="0.00">
        <vehicle id="a" x="10.00" y="20.00" angle="0.00" type="car" speed="5.00"/>
        <vehicle id="b" x="0.00" y="0.00" angle="90.00" type="bus" speed="10.00"/>
    </timestep>
    <timestep time="0.10">
        <vehicle id="a" x="10.00" y="20.50" angle="0.00" type="car" speed="5.00"/>
        <vehicle id="b" x="1.00" y="0.00" angle="90.00" type="bus" speed="10.00" length="12"/>
        <vehicle id="c" x="5.00" y="5.00" angle="225.00" speed="3.00"/>
    </timestep>
</fcd-export>
"#;

    #[test]
    fn the_front_bumper_becomes_the_centre_and_the_angle_the_heading() {
        let opts = FcdOptions {
            default_length_m: 5.0,
            type_lengths: vec![("bus".into(), 10.0)],
        };
        let t = parse_fcd(SNIPPET.as_bytes(), "snippet.xml", &opts).unwrap();
        assert_eq!(t.trajectories.len(), 3);
        assert_eq!((t.t_first_s, t.t_last_s, t.n_timesteps), (0.0, 0.1, 2));
        let [a, b, c] = [&t.trajectories[0], &t.trajectories[1], &t.trajectories[2]];
        assert_eq!((a.id, a.sumo_id.as_str(), b.id, c.id), (1, "a", 2, 3));
        // North (angle 0) is psi = 90 deg: the centre is 2.5 m south of the bumper.
        let s = a.samples[0].state;
        assert!((s.psi_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((s.x_m - 10.0).abs() < 1e-12 && (s.y_m - 17.5).abs() < 1e-12);
        // East (angle 90) is psi = 0; a bus of the given type length 10 m, then a `length`
        // attribute of 12 m wins over it.
        let s = b.samples[0].state;
        assert!(s.psi_rad.abs() < 1e-12 && (s.x_m + 5.0).abs() < 1e-12 && s.y_m.abs() < 1e-12);
        assert!((b.samples[1].state.x_m + 5.0).abs() < 1e-12);
        // South-west (angle 225) is psi = -135 deg; the default length of 5 m.
        let s = c.samples[0].state;
        assert!((s.psi_rad.to_degrees() + 135.0).abs() < 1e-9);
        let back = 2.5 / std::f64::consts::SQRT_2;
        assert!((s.x_m - (5.0 + back)).abs() < 1e-9 && (s.y_m - (5.0 + back)).abs() < 1e-9);
        assert!((heading_from_sumo_angle(270.0) - -std::f64::consts::PI).abs() < 1e-12);
        assert!((heading_from_sumo_angle(180.0) + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn a_bad_attribute_is_named_with_its_line() {
        let bad = SNIPPET.replace(r#"y="20.50""#, r#"y="2O.5""#);
        let e = parse_fcd(bad.as_bytes(), "bad.xml", &FcdOptions::default()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "bad.xml:8: <vehicle> attribute `y`: not a number: '2O.5'"
        );
        let missing = SNIPPET.replace(r#" speed="3.00""#, "");
        let e = parse_fcd(missing.as_bytes(), "m.xml", &FcdOptions::default()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "m.xml:10: <vehicle> has no attribute `speed`"
        );
        let back = SNIPPET.replace(r#"time="0.10""#, r#"time="0.00""#);
        let e = parse_fcd(back.as_bytes(), "b.xml", &FcdOptions::default()).unwrap_err();
        assert!(
            e.to_string().starts_with("b.xml:7: <timestep> time 0 s"),
            "{e}"
        );
        let broken = SNIPPET.replace("</timestep>\n</fcd-export>", "</fcd-export>");
        let e = parse_fcd(broken.as_bytes(), "x.xml", &FcdOptions::default()).unwrap_err();
        assert!(matches!(e, FcdError::Xml { line: 11, .. }), "{e}");
    }

    #[test]
    fn scans_interpolate_between_samples_and_use_the_radar_sampler() {
        let t = parse_fcd(SNIPPET.as_bytes(), "s.xml", &FcdOptions::default()).unwrap();
        let radar = FcdRadar {
            rate_hz: 20.0,
            sigma_m: 0.0,
            p_detect: 1.0,
            clutter_per_scan: 0.0,
            fov: None,
            seed: 1,
            begin_s: None,
            end_s: None,
        };
        let scans: Vec<Scan> = FcdScans::new(t, &radar).unwrap().collect();
        assert_eq!(scans.len(), 3);
        let mid = &scans[1];
        assert_eq!(mid.truth.len(), 2, "c has one sample only");
        let a = mid.truth[0].state;
        assert!((a.y_m - 17.75).abs() < 1e-9, "{a:?}");
        assert_eq!(mid.detections.len(), 2);
        assert_eq!(scans[2].truth.len(), 3);
    }
}
