//! The detections, truth and tracks CSV formats.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use traffic::csv_io::{
    CsvError, DetectionsReader, DetectionsWriter, TrackRow, TracksReader, TracksWriter,
    TruthReader, TruthWriter, MAX_LINE_BYTES,
};
use traffic::{Detection, TruthRow};
use vehicle::csv_layout::LayoutError;
use vehicle::State;

#[test]
fn detections_round_trip_bit_exact_with_empty_scans() {
    let scans = vec![
        (
            0.0,
            vec![
                Detection {
                    x_m: 1.0 / 3.0,
                    y_m: -2e-17,
                },
                Detection { x_m: 5.0, y_m: 6.0 },
            ],
        ),
        (0.1, vec![]),
        (
            0.2,
            vec![Detection {
                x_m: 1e16,
                y_m: 0.1,
            }],
        ),
    ];
    let mut w = DetectionsWriter::detections(Vec::new(), "mem").unwrap();
    for (t, d) in &scans {
        w.write_detections(*t, d).unwrap();
    }
    let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
    assert!(text.starts_with("t,x_meas,y_meas\n0.0,"), "{text}");
    assert!(text.contains("\n0.1,NaN,NaN\n"), "{text}");
    let mut r = DetectionsReader::new(text.as_bytes(), "mem").unwrap();
    let back: Vec<_> = r.by_ref().map(|s| s.unwrap()).collect();
    assert_eq!(back.len(), 3);
    for (b, (t, d)) in back.iter().zip(&scans) {
        assert_eq!((b.t_s, &b.rows), (*t, d));
    }
    assert_eq!(r.nan_rows(), 1);
}

#[test]
fn nan_detections_are_counted_and_skipped_and_columns_found_by_name() {
    let text = "# comment\ny_meas,extra,t,x_meas\n2,a,0,1\n,b,0,\nnan,c,0.5,3\n4,d,1,NaN\n";
    let mut r = DetectionsReader::new(text.as_bytes(), "f.csv").unwrap();
    let s: Vec<_> = r.by_ref().map(|s| s.unwrap()).collect();
    assert_eq!(s.len(), 3);
    assert_eq!(s[0].rows, vec![Detection { x_m: 1.0, y_m: 2.0 }]);
    assert!(s[1].rows.is_empty() && s[2].rows.is_empty());
    assert_eq!(r.nan_rows(), 3);
}

fn first_error<I: Iterator<Item = Result<T, CsvError>>, T>(it: I) -> CsvError {
    it.filter_map(Result::err).next().expect("an error")
}

#[test]
fn time_going_backwards_names_both_lines() {
    let text = "t,x_meas,y_meas\n0,1,1\n0.2,1,1\n0.1,1,1\n";
    let e = first_error(DetectionsReader::new(text.as_bytes(), "b.csv").unwrap());
    assert!(
        matches!(
            e,
            CsvError::TimeBackwards {
                line: 4,
                prev_line: 3,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().starts_with("b.csv:4: column `t`"), "{e}");
}

#[test]
fn long_lines_bad_numbers_and_missing_columns_are_located() {
    let long = format!(
        "t,x_meas,y_meas\n0,1,1\n0,{},1\n",
        "1".repeat(MAX_LINE_BYTES + 10)
    );
    // The reader reads ahead, so the error may come with the header or with the row.
    let e = match DetectionsReader::new(long.as_bytes(), "l.csv") {
        Ok(r) => first_error(r),
        Err(e) => e,
    };
    assert!(matches!(e, CsvError::LineTooLong { line: 3, .. }), "{e}");
    let e =
        first_error(DetectionsReader::new("t,x_meas,y_meas\n0,1,x\n".as_bytes(), "n.csv").unwrap());
    assert!(e.to_string().starts_with("n.csv:2: column `y_meas`"), "{e}");
    let e = first_error(
        DetectionsReader::new("t,x_meas,y_meas\n0,inf,1\n".as_bytes(), "i.csv").unwrap(),
    );
    assert!(matches!(e, CsvError::Value { .. }), "{e}");
    match TruthReader::new("t,id,x,y,v\n".as_bytes(), "m.csv") {
        Err(CsvError::Layout(LayoutError::MissingColumn {
            column, line: 1, ..
        })) => assert_eq!(column, "psi"),
        other => panic!("{:?}", other.err()),
    }
    assert!(matches!(
        DetectionsReader::new("".as_bytes(), "e.csv"),
        Err(CsvError::Empty { .. })
    ));
}

#[test]
fn truth_and_tracks_round_trip_and_refuse_duplicate_ids() {
    let rows = vec![
        TruthRow {
            id: 3,
            state: State::new(1.5, -2.0, 10.0, 0.25),
        },
        TruthRow {
            id: 9,
            state: State::new(0.1, 0.2, 0.0, -3.0),
        },
    ];
    let mut w = TruthWriter::truth(Vec::new(), "mem").unwrap();
    w.write_truth(0.05, &rows).unwrap();
    w.write_truth(0.10, &rows[..1]).unwrap();
    let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
    assert!(text.starts_with("t,id,x,y,v,psi\n"));
    let back: Vec<_> = TruthReader::new(text.as_bytes(), "mem")
        .unwrap()
        .map(|s| s.unwrap())
        .collect();
    assert_eq!(back.len(), 2);
    assert_eq!(back[0].rows, rows);
    assert_eq!(back[1].rows, rows[..1].to_vec());

    let mut w = TracksWriter::tracks(Vec::new(), "mem", &["confirmed_age"]).unwrap();
    let tr = TrackRow {
        track_id: 4,
        state: State::new(1.0, 2.0, 3.0, 0.5),
    };
    w.write_track(0.0, &tr, &[7.0]).unwrap();
    assert!(w.write_track(0.0, &tr, &[1.0, 2.0]).is_err());
    let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
    assert!(
        text.starts_with("t,track_id,x,y,v,psi,confirmed_age\n"),
        "{text}"
    );
    let back: Vec<_> = TracksReader::new(text.as_bytes(), "mem")
        .unwrap()
        .map(|s| s.unwrap())
        .collect();
    assert_eq!(back[0].rows, vec![tr]);

    let dup = "t,track_id,x,y,v,psi\n0,1,0,0,0,0\n0,2,0,0,0,0\n0,1,0,0,0,0\n";
    let e = first_error(TracksReader::new(dup.as_bytes(), "d.csv").unwrap());
    assert!(
        matches!(e, CsvError::DuplicateId { line: 4, id: 1, .. }),
        "{e}"
    );
    let nan = "t,id,x,y,v,psi\n0,1,NaN,0,0,0\n";
    let e = first_error(TruthReader::new(nan.as_bytes(), "n.csv").unwrap());
    assert!(e.to_string().contains("column `x`"), "{e}");
}
