//! Errors name the file, the line (and column), the key or column, and the reason.

use hsc_drive::track::build::{self, ErrorKind, HeadingUnit, ImportOptions};

use crate::{build_toml, build_toml_with};

#[test]
fn misspelt_segment_key_names_file_line_and_key() {
    let text = "[track]\nclosed = false\n\n[[track.segment]]\nstraight = { length_m = 10.0 }\n\
                [[track.segment]]\narc = { radius_m = 5.0, angel_deg = 90.0 }\n";
    let err = build_toml(text).expect_err("unknown key");
    assert!(matches!(err.kind, ErrorKind::Toml { .. }));
    assert_eq!(err.at.file, "test.toml");
    assert_eq!(err.at.line, Some(7));
    assert_eq!(err.at.column, Some(25));
    assert_eq!(
        err.at.key.as_deref(),
        Some("track.segment[1].arc.angel_deg")
    );
    let msg = err.to_string();
    assert!(
        msg.starts_with("test.toml:7:25 (track.segment[1].arc.angel_deg): "),
        "{msg}"
    );
    assert!(msg.contains("angel_deg"), "{msg}");
}

#[test]
fn unknown_track_key_and_wrong_type() {
    let err = build_toml("[track]\nclosed = true\nspacing = 0.5\n").expect_err("unknown");
    assert_eq!(
        (err.at.line, err.at.key.as_deref()),
        (Some(3), Some("track.spacing")),
        "{err}"
    );
    let err = build_toml("[track]\nclosed = \"yes\"\n").expect_err("type");
    assert_eq!(
        (err.at.line, err.at.key.as_deref()),
        (Some(2), Some("track.closed")),
        "{err}"
    );
    let err = build_toml("[track]\nclosed = \n").expect_err("syntax");
    assert_eq!(err.at.line, Some(2), "{err}");
}

#[test]
fn segment_with_zero_or_two_kinds_and_bad_numbers() {
    let two = "[track]\n[[track.segment]]\nstraight = { length_m = 1.0 }\n\
               [[track.segment]]\nstraight = { length_m = 1.0 }\narc = { radius_m = 5.0, angle_deg = 9.0 }\n";
    let err = build_toml(two).expect_err("two kinds");
    assert!(
        matches!(&err.kind, ErrorKind::SegmentKinds { found } if found == &["straight", "arc"]),
        "{err}"
    );
    assert_eq!(
        (err.at.line, err.at.key.as_deref()),
        (Some(4), Some("track.segment[1]"))
    );
    assert!(err.to_string().contains("found straight and arc"), "{err}");

    let none = "[track]\n[[track.segment]]\n";
    let err = build_toml(none).expect_err("no kind");
    assert!(err.to_string().contains("found none"), "{err}");

    let negative = "[track]\n[[track.segment]]\narc = { radius_m = -5.0, angle_deg = 9.0 }\n";
    let err = build_toml(negative).expect_err("negative radius");
    assert!(matches!(err.kind, ErrorKind::OutOfRange { value, .. } if value == -5.0));
    assert_eq!(err.at.key.as_deref(), Some("track.segment[0].arc.radius_m"));
    assert_eq!((err.at.line, err.at.column), (Some(3), Some(9)), "{err}");

    let nan = "[track]\n[[track.segment]]\nstraight = { length_m = nan }\n";
    assert!(
        build_toml(nan)
            .expect_err("nan")
            .to_string()
            .contains("straight.length_m")
    );
    let neg_len = "[track]\n[[track.segment]]\nlane_change = { length_m = -1.0, offset_m = 3.5 }\n";
    assert!(
        build_toml(neg_len)
            .expect_err("negative")
            .to_string()
            .contains("must be > 0, got -1")
    );

    let spacing = "[track]\nspacing_m = 0.0\n[[track.segment]]\nstraight = { length_m = 1.0 }\n";
    let err = build_toml(spacing).expect_err("spacing");
    assert_eq!(
        (err.at.line, err.at.key.as_deref()),
        (Some(2), Some("track.spacing_m")),
        "{err}"
    );
}

#[test]
fn spec_conflicts_are_refused() {
    let both = "[track]\nfile = \"a.csv\"\nformat = \"csv\"\n[[track.segment]]\nstraight = { length_m = 1.0 }\n";
    assert!(
        build_toml(both)
            .expect_err("both")
            .to_string()
            .contains("not both")
    );
    assert!(
        build_toml("[track]\nclosed = true\n")
            .expect_err("neither")
            .to_string()
            .contains("no track")
    );
    let no_format = "[track]\nfile = \"a.csv\"\n";
    assert!(
        build_toml(no_format)
            .expect_err("format")
            .to_string()
            .contains("format")
    );
    let smooth = "[track]\nsmooth_m = 2.0\n[[track.segment]]\nstraight = { length_m = 1.0 }\n";
    let err = build_toml(smooth).expect_err("smooth");
    assert_eq!(err.at.line, Some(2), "{err}");
    let missing = "[track]\nfile = \"gone.csv\"\nformat = \"csv\"\n";
    let err = build_toml_with(missing, &[]).expect_err("read");
    assert!(
        matches!(err.kind, ErrorKind::Read { .. }) && err.at.file == "gone.csv",
        "{err}"
    );
}

#[test]
fn bad_csv_cell_names_line_and_column() {
    let opts = ImportOptions::default();
    let text = "x_m,y_m,speed_m_s\n0,0,1\n1,0,1\n\n2,zero,1\n";
    let err = build::from_csv(text, "lap.csv", &opts).expect_err("bad cell");
    assert!(matches!(&err.kind, ErrorKind::BadNumber { text } if text == "zero"));
    assert_eq!(
        (err.at.line, err.at.column, err.at.key.as_deref()),
        (Some(5), Some(2), Some("y_m"))
    );
    assert_eq!(err.to_string(), "lap.csv:5:2 (y_m): not a number: \"zero\"");

    let err = build::from_csv("x_m,y_m\n0,0\n1,inf\n", "lap.csv", &opts).expect_err("inf");
    assert!(matches!(err.kind, ErrorKind::NotFinite { .. }) && err.at.line == Some(3));

    let err = build::from_csv("x_m,y_m,z_m,lap\n0,0,0,0\n", "lap.csv", &opts).expect_err("unknown");
    assert!(
        err.to_string().contains("unknown columns z_m, lap"),
        "{err}"
    );
    let err = build::from_csv("x_m,speed_m_s\n0,0\n", "lap.csv", &opts).expect_err("missing");
    assert!(err.to_string().contains("no column y_m"), "{err}");
    let err = build::from_csv("x_m,y_m\n0,0\n1,0,3\n", "lap.csv", &opts).expect_err("width");
    assert_eq!(err.at.line, Some(3));
    let err = build::from_csv("x_m,y_m\n0,0\n1,0\n1,0\n", "lap.csv", &opts).expect_err("dup");
    assert!(
        matches!(err.kind, ErrorKind::DuplicatePoint { previous_line: 3 }),
        "{err}"
    );
    let err = build::from_csv("x_m,y_m\n0,0\n", "lap.csv", &opts).expect_err("one point");
    assert!(matches!(err.kind, ErrorKind::TooFewPoints { .. }), "{err}");
    let err = build::from_csv("x_m,y_m\n", "lap.csv", &opts).expect_err("empty");
    assert!(matches!(err.kind, ErrorKind::Empty), "{err}");
}

#[test]
fn bad_joan_rows_are_located() {
    let opts = ImportOptions::default();
    let err = build::from_joan(
        "1, 0, 0, 0, 0, 0, 0\n2, 1, x, 0, 0, 0, 0\n",
        "j.csv",
        &opts,
        HeadingUnit::Rad,
    )
    .expect_err("bad y");
    assert_eq!(err.to_string(), "j.csv:2:3 (y): not a number: \"x\"");
    let err =
        build::from_joan("1, 0, 0, 0\n", "j.csv", &opts, HeadingUnit::Rad).expect_err("short");
    assert!(
        err.to_string().contains("expected 7 to 9 fields, got 4"),
        "{err}"
    );
    // A header line (JOAN has none) is a bad number on line 1.
    let err =
        build::from_joan("index,x,y\n", "j.csv", &opts, HeadingUnit::Rad).expect_err("header");
    assert_eq!(err.at.line, Some(1));
}
