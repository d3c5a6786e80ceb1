use duckiebot::Wheel;
use duckiebot_io::csvlog::{parse_f64, parse_i64};
use duckiebot_io::{EncoderCsv, EncoderRow, InputError, LogFormat, Stamp, Truth};
use std::path::Path;

fn reader(text: &str) -> Result<EncoderCsv<&[u8]>, InputError> {
    EncoderCsv::from_reader(text.as_bytes(), Path::new("log.csv"))
}

fn rows(text: &str) -> Result<Vec<EncoderRow>, InputError> {
    let mut r = reader(text)?;
    let mut out = Vec::new();
    while let Some(row) = r.next_row()? {
        out.push(row);
    }
    Ok(out)
}

fn secs(t: f64) -> Stamp {
    Stamp::from_secs_f64(t).unwrap()
}

fn message(e: InputError) -> String {
    e.to_string()
}

#[test]
fn integers_parse_exactly_or_not_at_all() {
    assert_eq!(parse_i64(b"0"), Some(0));
    assert_eq!(parse_i64(b"+17"), Some(17));
    assert_eq!(parse_i64(b"-2147483648"), Some(-2147483648));
    assert_eq!(parse_i64(b"-9223372036854775808"), Some(i64::MIN));
    assert_eq!(parse_i64(b"9223372036854775807"), Some(i64::MAX));
    for bad in [
        &b"9223372036854775808"[..],
        b"",
        b"-",
        b"1.0",
        b"1e3",
        b"12a",
        b" 1",
    ] {
        assert_eq!(parse_i64(bad), None, "{:?}", String::from_utf8_lossy(bad));
    }
    assert_eq!(parse_f64(b"1.5e-3"), Some(1.5e-3));
    assert_eq!(parse_f64(b"NaN"), None);
    assert_eq!(parse_f64(b"inf"), None);
}

#[test]
fn the_header_tells_the_format() {
    let r = reader("t,left,right\n0,1,2\n").unwrap();
    assert_eq!(r.format(), LogFormat::Paired);
    // Columns in any order, spaces around fields, extra columns ignored.
    let got = rows(" right , t ,note, left\n 5 , 0.5 ,x, 7 \n").unwrap();
    assert_eq!(
        got,
        [EncoderRow::Paired {
            t: Stamp(500_000_000),
            left: 7,
            right: 5
        }]
    );
    let got = rows("t,wheel,ticks\n0.1,left,3\n0.2,right,-4\n").unwrap();
    assert_eq!(
        got,
        [
            EncoderRow::Event {
                t: Stamp(100_000_000),
                wheel: Wheel::Left,
                ticks: 3
            },
            EncoderRow::Event {
                t: Stamp(200_000_000),
                wheel: Wheel::Right,
                ticks: -4
            },
        ]
    );
}

#[test]
fn bad_rows_name_file_line_and_field() {
    let cases = [
        (
            "t,left,right\n0,0,0\n1,2,x\n",
            "log.csv:3: field 'right': 'x' is not a whole number of ticks",
        ),
        (
            "t,left,right\n0,0,0\nNaN,2,2\n",
            "log.csv:3: field 't': 'NaN' is not a time in seconds (a finite number within ±292 years)",
        ),
        (
            "t,left,right\n0,0,0\ninf,2,2\n",
            "log.csv:3: field 't': 'inf' is not a time in seconds (a finite number within ±292 years)",
        ),
        (
            "t,left,right\n0,0\n",
            "log.csv:2: field 'right': missing value",
        ),
        (
            "t,left,right\n0,,1\n",
            "log.csv:2: field 'left': missing value",
        ),
        (
            "t,wheel,ticks\n0,front,1\n",
            "log.csv:2: field 'wheel': expected 'left' or 'right', got 'front'",
        ),
        (
            "t,left,right\n0,1.5,1\n",
            "log.csv:2: field 'left': '1.5' is not a whole number of ticks",
        ),
    ];
    for (text, expected) in cases {
        assert_eq!(
            rows(text).map_err(message).unwrap_err(),
            expected,
            "{text:?}"
        );
    }
    let e = message(reader("time,a,b\n1,2,3\n").err().unwrap());
    assert!(e.starts_with("log.csv:1: unknown header 'time,a,b'"), "{e}");
    let e = message(reader("").err().unwrap());
    assert!(e.starts_with("log.csv:1: empty file"), "{e}");
}

#[test]
fn truth_reads_interpolates_and_refuses_bad_time() {
    let t = Truth::from_reader(
        "t,x,y,theta\n0,0,0,3.0\n1,1,2,-3.0\n".as_bytes(),
        Path::new("truth.csv"),
    )
    .unwrap();
    assert!(t.has_heading());
    let q = t.pose_at(secs(0.5)).unwrap();
    assert!((q.x - 0.5).abs() < 1e-15 && (q.y - 1.0).abs() < 1e-15);
    // From 3.0 to −3.0 the short way is through π: +0.283 rad.
    let half = 0.5 * (2.0 * std::f64::consts::PI - 6.0);
    assert!((q.theta - (3.0 + half)).abs() < 1e-12, "{}", q.theta);
    assert!(t.pose_at(secs(1.5)).is_none() && t.pose_at(secs(-0.1)).is_none());
    let t = Truth::from_reader("t,x,y\n0,1,1\n".as_bytes(), Path::new("truth.csv")).unwrap();
    assert!(!t.has_heading());
    assert_eq!(t.pose_at(secs(0.0)).unwrap().theta, 0.0);
    let e =
        Truth::from_reader("t,x,y\n0,0,0\n0,1,1\n".as_bytes(), Path::new("truth.csv")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "truth.csv:3: field 't': time 0.0 does not come after the previous row's 0.0"
    );
    let e = Truth::from_reader("t,x,y\n".as_bytes(), Path::new("truth.csv")).unwrap_err();
    assert!(e.to_string().contains("no rows"));
    let e = Truth::from_reader("t,x\n0,0\n".as_bytes(), Path::new("truth.csv")).unwrap_err();
    assert!(e.to_string().contains("unknown header 't,x'"));
}

#[test]
fn truth_heading_from_quaternions_and_rotation_vectors() {
    let yaw = 2.5f64;
    let text = format!(
        "t,x,y,qx,qy,qz,qw\n0,0,0,0,0,{},{}\n1,1,0,0,0,0,1\n",
        (yaw / 2.0).sin(),
        (yaw / 2.0).cos()
    );
    let t = Truth::from_reader(text.as_bytes(), Path::new("q.csv")).unwrap();
    assert!((t.pose_at(secs(0.0)).unwrap().theta - yaw).abs() < 1e-12);
    let text = format!("t,x,y,rx,ry,rz\n0,0,0,0,0,{yaw}\n1,1,0,0,0,-1\n");
    let t = Truth::from_reader(text.as_bytes(), Path::new("r.csv")).unwrap();
    assert!((t.pose_at(secs(0.0)).unwrap().theta - yaw).abs() < 1e-12);
    assert!((t.pose_at(secs(1.0)).unwrap().theta + 1.0).abs() < 1e-12);
}
