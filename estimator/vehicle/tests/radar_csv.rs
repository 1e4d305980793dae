//! Measurement CSV: reading, dropouts, and an error naming file, line and field for every bad case.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use vehicle::csv_layout::LayoutError;
use vehicle::radar_csv::{
    parse_radar_csv_str, read_radar_csv, write_radar_csv, RadarCsvError, RadarCsvWriter, RadarRow,
};

fn err_of(text: &str) -> (RadarCsvError, String) {
    match parse_radar_csv_str(text, "meas.csv") {
        Ok(rows) => panic!("accepted {rows:?}:\n{text}"),
        Err(e) => {
            let m = e.to_string();
            (e, m)
        }
    }
}

fn assert_mentions(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "`{p}` missing from: {msg}");
    }
}

#[test]
fn reads_columns_by_name_ignores_extras_and_marks_dropouts() {
    let text = "# recorded by a test\n\
                y_meas, t ,speed,x_meas\n\
                3.5,0.0,10,1.0\n\
                NaN,0.01,10,1.1\n\
                ,0.02,10,1.2\n\
                3.6,0.03,10,\n\
                \n\
                3.7,0.04,10,1.4\n";
    let rows = parse_radar_csv_str(text, "meas.csv").unwrap();
    assert_eq!(rows.len(), 5);
    assert_eq!(rows[0], RadarRow::new(0.0, 1.0, 3.5));
    assert!(rows[1].is_dropout() && rows[2].is_dropout() && rows[3].is_dropout());
    assert!(rows[1].x_m.is_nan() && rows[1].y_m.is_nan());
    assert_eq!(rows[3].t_s, 0.03);
    assert_eq!(rows[4].position(), Some((1.4, 3.7)));
}

#[test]
fn empty_file_and_header_only() {
    let (e, m) = err_of("");
    assert!(matches!(e, RadarCsvError::Empty { .. }));
    assert_mentions(&m, &["meas.csv", "empty"]);
    let (e, m) = err_of("t,x_meas,y_meas\n");
    assert!(matches!(e, RadarCsvError::NoRows { .. }));
    assert_mentions(&m, &["meas.csv", "no data rows"]);
}

#[test]
fn missing_column() {
    let (e, m) = err_of("t,x,y_meas\n0,1,2\n");
    assert!(matches!(
        e,
        RadarCsvError::Layout(LayoutError::MissingColumn { .. })
    ));
    assert_mentions(&m, &["meas.csv:1:", "`x_meas`", "t,x,y_meas"]);
    let (_, m) = err_of("t,x_meas,y_meas,x_meas\n0,1,2,3\n");
    assert_mentions(&m, &["meas.csv:1:", "`x_meas`", "twice"]);
}

#[test]
fn unparsable_number_names_line_column_and_text() {
    let (e, m) = err_of("t,x_meas,y_meas\n0,1,2\n0.1,1.5m,2\n");
    assert!(matches!(e, RadarCsvError::Number { .. }));
    assert_mentions(&m, &["meas.csv:3:", "`x_meas`", "'1.5m'"]);
    let (_, m) = err_of("t,x_meas,y_meas\nzero,1,2\n");
    assert_mentions(&m, &["meas.csv:2:", "`t`", "'zero'"]);
    let (_, m) = err_of("t,x_meas,y_meas\n,1,2\n");
    assert_mentions(&m, &["meas.csv:2:", "`t`", "''"]);
}

#[test]
fn short_row() {
    let (e, m) = err_of("t,x_meas,y_meas\n0,1,2\n0.1,1\n");
    assert!(matches!(
        e,
        RadarCsvError::Layout(LayoutError::MissingField { .. })
    ));
    assert_mentions(&m, &["meas.csv:3:", "`y_meas`", "2 fields"]);
}

#[test]
fn non_finite_time_or_value() {
    let (e, m) = err_of("t,x_meas,y_meas\n0,1,2\nNaN,1,2\n");
    assert!(matches!(e, RadarCsvError::NonFiniteTime { .. }));
    assert_mentions(&m, &["meas.csv:3:", "`t`", "NaN"]);
    let (_, m) = err_of("t,x_meas,y_meas\ninf,1,2\n");
    assert_mentions(&m, &["meas.csv:2:", "`t`", "inf"]);
    let (e, m) = err_of("t,x_meas,y_meas\n0,1,-inf\n");
    assert!(matches!(e, RadarCsvError::NonFiniteValue { .. }));
    assert_mentions(&m, &["meas.csv:2:", "`y_meas`", "-inf"]);
}

#[test]
fn non_increasing_time_names_both_times_and_lines() {
    let (e, m) = err_of("t,x_meas,y_meas\n0,1,2\n0.2,1,2\n0.1,1,2\n");
    assert!(matches!(e, RadarCsvError::NonIncreasingTime { .. }));
    assert_mentions(&m, &["meas.csv:4:", "`t`", "0.1", "0.2", "line 3"]);
    let (_, m) = err_of("t,x_meas,y_meas\n0,1,2\n0,1,2\n");
    assert_mentions(&m, &["meas.csv:3:", "line 2"]);
}

#[test]
fn files_round_trip_and_missing_files_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.csv");
    let rows: Vec<RadarRow> = (0..100)
        .map(|k| {
            let t = k as f64 * 0.01;
            if k == 50 {
                RadarRow::dropout(t)
            } else {
                RadarRow::new(t, 10.0 * t + 1e-3 * (k as f64).sin(), 3.5 - t * t)
            }
        })
        .collect();
    write_radar_csv(&path, &rows).unwrap();
    let back = read_radar_csv(&path).unwrap();
    assert_eq!(back.len(), rows.len());
    for (a, b) in rows.iter().zip(&back) {
        if a.is_dropout() {
            assert!(b.is_dropout() && a.t_s == b.t_s);
        } else {
            assert_eq!(a, b);
        }
    }
    // extra columns are written and ignored by the reader
    let p2 = dir.path().join("extra.csv");
    let mut w = RadarCsvWriter::create_with_extra_columns(&p2, &["x_true", "y_true"]).unwrap();
    w.write_row_with(&rows[1], &[0.1, 3.5]).unwrap();
    assert!(w.write_row_with(&rows[2], &[1.0, 2.0, 3.0]).is_err());
    w.flush().unwrap();
    let text = std::fs::read_to_string(&p2).unwrap();
    assert_eq!(text.lines().next(), Some("t,x_meas,y_meas,x_true,y_true"));
    assert_eq!(read_radar_csv(&p2).unwrap(), vec![rows[1]]);

    let missing = dir.path().join("nope.csv");
    let e = read_radar_csv(&missing).unwrap_err();
    assert!(matches!(e, RadarCsvError::Io { .. }));
    assert_mentions(&e.to_string(), &["nope.csv"]);
    // a file's errors carry its path
    std::fs::write(&path, "t,x_meas,y_meas\n0,1,2\n0.1,x,2\n").unwrap();
    assert_mentions(
        &read_radar_csv(&path).unwrap_err().to_string(),
        &[&format!("{}:3:", path.display()), "`x_meas`"],
    );
}

#[test]
fn radar_rows_from_truth_sample_every_stride_with_dropouts_and_aligned_noise() {
    use vehicle::noise::{NoiseSpec, RadarNoise};
    use vehicle::radar_csv::radar_rows_from_truth;
    use vehicle::scenario::Scenario;
    let s = Scenario::extra("dropouts").unwrap();
    let truth = s.truth(1e-4, 1.0).unwrap();
    let spec = NoiseSpec::Sigma { sigma_m: 0.1 };
    let mut noise = RadarNoise::new(spec, 1e-2, 9).unwrap();
    let rows = radar_rows_from_truth(&s, &truth, 100, &mut noise);
    assert_eq!(rows.len(), 1001);
    assert_eq!(rows[300].t_s, truth.t_s[30_000]);
    // [3.0, 3.5) and [6.0, 6.2) at 100 Hz: 50 + 20 samples
    assert_eq!(rows.iter().filter(|r| r.is_dropout()).count(), 70);
    assert!(
        rows[299].position().is_some() && rows[300].is_dropout() && rows[350].position().is_some()
    );
    // the noise of sample j is the j-th draw whatever the dropouts
    let mut again = RadarNoise::new(spec, 1e-2, 9).unwrap();
    for (j, r) in rows.iter().enumerate() {
        let (dx, dy) = again.sample();
        if let Some((x, y)) = r.position() {
            let st = truth.states[j * 100];
            assert_eq!((x, y), (st.x_m + dx, st.y_m + dy));
        }
    }
}

#[test]
fn an_endless_line_is_refused_naming_the_line_without_growing() {
    let endless = std::io::Read::take(std::io::repeat(b'7'), 50_000_000);
    let err = vehicle::radar_csv::parse_radar_csv(endless, "/dev/zero")
        .err()
        .map(|e| format!("{e:#}"))
        .unwrap_or_default();
    assert!(err.contains("/dev/zero"), "{err}");
    assert!(err.len() < 300, "{err}");
}

#[test]
fn a_stray_quote_is_a_bad_number_on_its_line_and_the_message_stays_short() {
    let mut text = String::from("t,x_meas,y_meas\n0.0,1,2\n0.1,\"3,4\n");
    for k in 2..200_000 {
        text.push_str(&format!("{}.0,1,2\n", k));
    }
    let err = vehicle::radar_csv::parse_radar_csv_str(&text, "big.csv")
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(err.starts_with("big.csv:3:"), "{err}");
    assert!(err.len() < 300, "{}", err.len());
}

#[test]
fn a_huge_field_is_quoted_short() {
    let text = format!("t,x_meas,y_meas\n0.0,{},2\n", "9x".repeat(20_000));
    let err = vehicle::radar_csv::parse_radar_csv_str(&text, "f.csv")
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(err.starts_with("f.csv:2: column `x_meas`"), "{err}");
    assert!(err.len() < 300);
}
