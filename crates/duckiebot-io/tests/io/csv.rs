use approx::{abs_diff_eq, assert_abs_diff_eq};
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
            t: Stamp::from_nanos(500_000_000),
            left: 7,
            right: 5
        }]
    );
    let got = rows("t,wheel,ticks\n0.1,left,3\n0.2,right,-4\n").unwrap();
    assert_eq!(
        got,
        [
            EncoderRow::Event {
                t: Stamp::from_nanos(100_000_000),
                wheel: Wheel::Left,
                ticks: 3
            },
            EncoderRow::Event {
                t: Stamp::from_nanos(200_000_000),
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
    assert!(
        abs_diff_eq!(q.theta, (3.0 + half), epsilon = 1e-12),
        "{}",
        q.theta
    );
    assert!(t.pose_at(secs(1.5)).is_none() && t.pose_at(secs(-0.1)).is_none());
    let t = Truth::from_reader("t,x,y\n0,1,1\n".as_bytes(), Path::new("truth.csv")).unwrap();
    assert!(!t.has_heading());
    assert_eq!(t.pose_at(secs(0.0)).unwrap().theta, 0.0);
    let e =
        Truth::from_reader("t,x,y\n0,0,0\n0,1,1\n".as_bytes(), Path::new("truth.csv")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "truth.csv:3: field 't': time 0.0 is the previous row's, with another pose"
    );
    let e =
        Truth::from_reader("t,x,y\n1,0,0\n0,1,1\n".as_bytes(), Path::new("truth.csv")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "truth.csv:3: field 't': time 0.0 does not come after the previous row's 1.0"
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
    assert_abs_diff_eq!(t.pose_at(secs(0.0)).unwrap().theta, yaw, epsilon = 1e-12);
    let text = format!("t,x,y,rx,ry,rz\n0,0,0,0,0,{yaw}\n1,1,0,0,0,-1\n");
    let t = Truth::from_reader(text.as_bytes(), Path::new("r.csv")).unwrap();
    assert_abs_diff_eq!(t.pose_at(secs(0.0)).unwrap().theta, yaw, epsilon = 1e-12);
    assert!((t.pose_at(secs(1.0)).unwrap().theta + 1.0).abs() < 1e-12);
}

/// A paired log of 40 rows, the k-th at time `t(k)`.
fn log(t: &dyn Fn(u32) -> String) -> String {
    let mut s = String::from("t,left,right\n");
    for k in 0..40 {
        s += &format!("{},{k},{k}\n", t(k));
    }
    s
}

#[test]
fn times_in_other_units_are_refused_with_the_unit_they_look_like() {
    for (text, unit) in [
        (log(&|k| format!("{}", 33 * k)), "milliseconds"),
        (log(&|k| format!("{}", 33_333 * k)), "microseconds"),
        (log(&|k| format!("{}", 33_333_333 * k)), "nanoseconds"),
        (
            log(&|k| format!("{}", 1_700_000_000_000u64 + 33 * k as u64)),
            "milliseconds",
        ),
        (
            log(&|k| format!("{}", 1_700_000_000_000_000_000u64 + 33_333_333 * k as u64)),
            "nanoseconds",
        ),
    ] {
        let e = message(reader(&text).err().unwrap());
        assert!(
            e.contains(&format!("look like {unit} rather than seconds")),
            "{e}"
        );
        assert!(e.starts_with("log.csv: field 't'"), "{e}");
    }
}

#[test]
fn times_in_a_unit_given_are_read_exactly() {
    use duckiebot_io::TimeUnit;
    // Told the unit, read exactly.
    let text = log(&|k| format!("{}", 33_333_333 * k));
    let mut r = EncoderCsv::with_unit(text.as_bytes(), Path::new("log.csv"), TimeUnit::Ns).unwrap();
    r.next_row().unwrap();
    assert_eq!(
        r.next_row().unwrap().unwrap().t(),
        Stamp::from_nanos(33_333_333)
    );
    let ms = log(&|k| format!("{}.5", 33 * k));
    let mut r = EncoderCsv::with_unit(ms.as_bytes(), Path::new("log.csv"), TimeUnit::Ms).unwrap();
    assert_eq!(
        r.next_row().unwrap().unwrap().t(),
        Stamp::from_nanos(500_000)
    );
}

#[test]
fn seconds_and_epoch_seconds_are_taken_for_seconds() {
    use duckiebot_io::TimeUnit;
    // Seconds at 30 Hz and epoch seconds are seconds.
    assert!(reader(&log(&|k| format!("{}", k as f64 / 30.0))).is_ok());
    assert!(reader(&log(&|k| format!("{}", 1.7e9 + k as f64 / 30.0))).is_ok());
    // A commands file may step by seconds: only its magnitude counts.
    let cmds = "t,left,right\n0,0.5,0.5\n5,0.2,0.4\n10,0,0\n";
    assert!(
        duckiebot_io::read_commands(
            cmds.as_bytes(),
            Path::new("c.csv"),
            duckiebot_io::CommandInput::Duty,
            TimeUnit::Auto
        )
        .is_ok()
    );
}

#[test]
fn rostopic_echo_files_read_as_they_are() {
    use duckiebot_io::TimeUnit;
    let (s, c) = (0.3f64.sin(), 0.3f64.cos());
    let pose = format!(
        "%time,field.header.seq,field.header.stamp,field.header.frame_id,field.pose.position.x,field.pose.position.y,field.pose.position.z,field.pose.orientation.x,field.pose.orientation.y,field.pose.orientation.z,field.pose.orientation.w\n\
         1700000000101000000,0,1700000000100000000,world,1.5,-2.0,0.0,0.0,0.0,{s},{c}\n\
         1700000000111000000,1,1700000000110000000,world,1.6,-2.0,0.0,0.0,0.0,{s},{c}\n"
    );
    let t = Truth::from_reader(pose.as_bytes(), Path::new("pose.csv")).unwrap();
    assert_eq!(
        t.span(),
        (
            Stamp::from_nanos(1_700_000_000_100_000_000),
            Stamp::from_nanos(1_700_000_000_110_000_000)
        )
    );
    let q = t
        .pose_at(Stamp::from_nanos(1_700_000_000_105_000_000))
        .unwrap();
    assert!(
        (q.x - 1.55).abs() < 1e-12 && (q.y + 2.0).abs() < 1e-12 && (q.theta - 0.6).abs() < 1e-12
    );
    let cmds = "%time,field.header.seq,field.header.stamp,field.header.frame_id,field.vel_left,field.vel_right\n\
                1700000000001000000,0,1700000000000000000,,0.25,0.5\n";
    let rows = duckiebot_io::read_commands(
        cmds.as_bytes(),
        Path::new("cmd.csv"),
        duckiebot_io::CommandInput::Duty,
        TimeUnit::Auto,
    )
    .unwrap();
    assert_eq!(
        rows,
        [(
            Stamp::from_nanos(1_700_000_000_000_000_000),
            duckiebot::Command::Duty(0.25, 0.5)
        )]
    );
    // Header stamps never set: the receive times.
    let ticks = "%time,field.header.seq,field.header.stamp,field.header.frame_id,field.data,field.resolution,field.type\n\
                 1700000000001000000,0,0,,12,135,1\n";
    let mut r = EncoderCsv::from_reader(ticks.as_bytes(), Path::new("left.csv")).unwrap();
    assert_eq!(r.format(), LogFormat::OneWheel);
    assert_eq!(
        r.next_row().unwrap().unwrap().t(),
        Stamp::from_nanos(1_700_000_000_001_000_000)
    );
}

/// UTF-16 (little- or big-endian, with or without its byte-order mark)
/// and UTF-32 text is named as such, for every CSV reader; UTF-8 with a
/// byte-order mark reads as plain UTF-8.
#[test]
fn a_csv_in_utf16_or_utf32_is_named_so_and_utf8_with_a_bom_reads() {
    let text = "t,left,right\n0,0,0\n1,10,10\n";
    let le: Vec<u8> = text.encode_utf16().flat_map(u16::to_le_bytes).collect();
    let be: Vec<u8> = text.encode_utf16().flat_map(u16::to_be_bytes).collect();
    let utf32: Vec<u8> = text
        .chars()
        .flat_map(|c| (c as u32).to_le_bytes())
        .collect();
    for bytes in [
        [&[0xff, 0xfe][..], &le].concat(),
        [&[0xfe, 0xff][..], &be].concat(),
        le,
        utf32,
    ] {
        let Err(e) = EncoderCsv::from_reader(&bytes[..], Path::new("log.csv")) else {
            panic!("read as UTF-8")
        };
        assert_eq!(
            e.to_string(),
            "log.csv:1: the text is UTF-16 or UTF-32 (a byte-order mark or NUL bytes in the header): save it as UTF-8"
        );
        let e = Truth::from_reader(&bytes[..], Path::new("truth.csv")).unwrap_err();
        assert!(e.to_string().contains("UTF-16"), "{e}");
    }
    let with_bom = [&b"\xef\xbb\xbf"[..], text.as_bytes()].concat();
    let rows = {
        let mut r = EncoderCsv::from_reader(&with_bom[..], Path::new("log.csv")).unwrap();
        let mut n = 0;
        while r.next_row().unwrap().is_some() {
            n += 1;
        }
        n
    };
    assert_eq!(rows, 2);
}

/// A reader that hands out its bytes in the pieces given (as a pipe does
/// its writer's writes), then the rest one byte at a time.
struct Pieces<'a> {
    bytes: &'a [u8],
    sizes: Vec<usize>,
}

impl std::io::Read for Pieces<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let want = if self.sizes.is_empty() {
            1
        } else {
            self.sizes.remove(0)
        };
        let n = want.min(buf.len()).min(self.bytes.len());
        buf[..n].copy_from_slice(&self.bytes[..n]);
        self.bytes = &self.bytes[n..];
        Ok(n)
    }
}

/// A byte-order mark that arrives alone, or in pieces, ahead of the text
/// (a pipe whose writer wrote it first) is skipped as in a file, not read
/// as an empty input or as part of the header.
#[test]
fn a_byte_order_mark_arriving_alone_from_a_pipe_is_still_skipped() {
    let text = [&b"\xef\xbb\xbf"[..], b"t,left,right\n0,0,0\n1,10,10\n"].concat();
    for sizes in [vec![3], vec![1, 2], vec![2], vec![1], vec![4]] {
        let input = Pieces {
            bytes: &text,
            sizes: sizes.clone(),
        };
        let mut r = EncoderCsv::from_reader(input, Path::new("-"))
            .unwrap_or_else(|e| panic!("pieces {sizes:?}: {e}"));
        let mut n = 0;
        while r.next_row().unwrap().is_some() {
            n += 1;
        }
        assert_eq!(n, 2, "pieces {sizes:?}");
    }
}

/// A pose recorded twice (its stamp and its pose) is one pose, from a
/// file, from arrays and from a bag's topic alike; two poses at one stamp
/// are refused by each, naming the row or the message.
#[test]
fn a_truth_row_recorded_twice_is_one_row_by_every_reader() {
    let text = "t,x,y,theta\n0,0,0,0\n1,1,0,0.1\n1,1,0,0.1\n2,2,0,0.2\n";
    let csv = Truth::from_reader(text.as_bytes(), Path::new("truth.csv")).unwrap();
    assert_eq!(csv.len(), 3);
    let s = |t: f64| Stamp::from_secs_f64(t).unwrap();
    let stamps = vec![s(0.0), s(1.0), s(1.0), s(2.0)];
    let arrays = Truth::from_columns(
        Path::new("arrays"),
        stamps.clone(),
        vec![0.0, 1.0, 1.0, 2.0],
        vec![0.0; 4],
        Some(vec![0.0, 0.1, 0.1, 0.2]),
    )
    .unwrap();
    let poses: Vec<(Stamp, duckiebot::Pose2)> = stamps
        .iter()
        .zip([0.0, 1.0, 1.0, 2.0])
        .map(|(&t, x)| (t, duckiebot::Pose2::new(x, 0.0, 0.1 * x)))
        .collect();
    let topic = Truth::from_poses(Path::new("run.bag"), poses.clone())
        .unwrap()
        .unwrap();
    assert_eq!(csv.columns(), arrays.columns());
    assert_eq!(topic.len(), 3);
    // Two poses at one stamp.
    let mut other = poses;
    other[2].1.x = 1.5;
    let e = Truth::from_poses(Path::new("run.bag"), other).unwrap_err();
    assert_eq!(
        e.to_string(),
        "run.bag:3: field 't': two poses at the stamp 1.0 (the pose topic repeats a stamp with another pose)"
    );
    let e = Truth::from_columns(
        Path::new("arrays"),
        stamps,
        vec![0.0, 1.0, 1.5, 2.0],
        vec![0.0; 4],
        None,
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "arrays:2: field 't': time 1.0 is the previous row's, with another pose"
    );
}

#[test]
fn a_file_of_old_mac_line_breaks_reads_as_any_other_at_any_length() {
    let mut lf = String::from("t,wheel,ticks\n");
    for k in 0..300_000 {
        let wheel = if k % 2 == 0 { "left" } else { "right" };
        lf += &format!("{}.{:02},{wheel},{}\n", k / 100, k % 100, k / 2);
    }
    // Over 1 MiB with not one '\n' in it.
    let cr = lf.replace('\n', "\r");
    let crlf = lf.replace('\n', "\r\n");
    assert!(cr.len() > 4 << 20);
    let want = rows(&lf).unwrap();
    assert_eq!(want.len(), 300_000);
    assert_eq!(rows(&cr).unwrap(), want);
    assert_eq!(rows(&crlf).unwrap(), want);
}

#[test]
fn a_quoted_field_over_many_lines_is_bounded_as_one_record() {
    // Lines of 11 bytes, 2 MiB of them inside one quoted field: no line is
    // long, the record is.
    let mut text = String::from("t,wheel,ticks\n0.0,\"");
    text += &"xxxxxxxxxx\n".repeat(200_000);
    text += "\",1\n";
    let e = message(rows(&text).unwrap_err());
    assert!(
        e.contains("log.csv: a quoted field from line 2 is longer than 1 MiB"),
        "{e}"
    );
    // A byte-order mark before a quoted header is no way round it.
    let mut bom = String::from("\u{feff}\"t");
    bom += &"xxxxxxxxxx\n".repeat(200_000);
    bom += "\",wheel,ticks\n";
    let e = message(rows(&bom).unwrap_err());
    assert!(
        e.contains("a quoted field from line 1 is longer than 1 MiB"),
        "{e}"
    );
    // Quotes that close keep the count per record: many short quoted
    // fields (with escaped quotes) over 1 MiB in all are fine until a
    // field fails to parse as a number of ticks.
    let mut ok = String::from("t,wheel,ticks\n");
    for k in 0..100_000 {
        ok += &format!("{k},\"left\",{k}\n");
    }
    assert_eq!(rows(&ok).unwrap().len(), 100_000);
    // A quote inside a field opens nothing (as the CSV reader has it): the
    // row is refused for what it is, not the rest of the file as a field.
    let stray = ok.replacen("0,\"left\",0\n", "0,le\"ft,0\n", 1);
    let e = message(rows(&stray).unwrap_err());
    assert!(
        e.contains("log.csv:2") && !e.contains("quoted field"),
        "{e}"
    );
}

#[test]
fn a_truth_orientation_that_is_no_heading_is_refused_by_its_row_in_any_form() {
    let dir = tempfile::tempdir().unwrap();
    for (name, text, field) in [
        (
            "theta.csv",
            "t,x,y,theta\n1,0,0,1e308\n2,0.1,0,0\n",
            "field 'theta': 1e308 rad is not a heading",
        ),
        // A rotation vector of 1e308 rad: its yaw is NaN.
        (
            "rv.csv",
            "t,x,y,rx,ry,rz\n1,0,0,0,0,1e308\n2,0.1,0,0,0,0\n",
            "field 'rz': NaN rad is not a heading",
        ),
    ] {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        let e = message(Truth::read(&p).unwrap_err());
        assert!(e.contains(&format!("{name}:2: {field}")), "{e}");
    }
    // From arrays likewise, by the same rule.
    let t = vec![secs(1.0), secs(2.0)];
    let e = message(
        Truth::from_columns(
            Path::new("arrays"),
            t,
            vec![0.0, 1.0],
            vec![0.0, 0.0],
            Some(vec![0.0, f64::INFINITY]),
        )
        .unwrap_err(),
    );
    assert!(
        e.contains("arrays:1: field 'theta': inf rad is not a heading"),
        "{e}"
    );
}
