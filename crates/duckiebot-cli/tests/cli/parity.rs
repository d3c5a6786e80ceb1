//! The parity table (`tests/parity.json`) through the command: each row's
//! option given as its flag, accepted or refused with the same words as
//! the Python package and the ROS node use, the option spelled `--flag`.

use super::{duckiebot, fixture, text};

/// The table's rows for the command.
fn rows() -> Vec<serde_json::Value> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/parity.json");
    let table: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("the table")).expect("JSON");
    let jobs = &table["jobs"];
    table["rows"]
        .as_array()
        .expect("rows")
        .iter()
        .filter(|r| {
            let fronts = r.get("fronts").unwrap_or(&jobs[r["job"].as_str().unwrap()]);
            fronts.as_array().unwrap().iter().any(|f| f == "cli")
        })
        .cloned()
        .collect()
}

use std::path::Path;

fn flag(key: &str) -> String {
    format!("--{}", key.replace('_', "-"))
}

/// The command line of a row's job, in `dir`.
fn command(job: &str, dir: &Path) -> Vec<String> {
    let f = |n: &str| fixture(n).display().to_string();
    let out = |n: &str| dir.join(n).display().to_string();
    let v: Vec<String> = match job {
        "odometry" => vec![
            "odometry".into(),
            f("duckie-encoders.csv"),
            "--out".into(),
            out("poses.csv"),
        ],
        "gyro_odometry" => vec![
            "odometry".into(),
            f("duckie-encoders.csv"),
            "--imu".into(),
            f("duckie-imu.csv"),
            "--out".into(),
            out("fused.csv"),
        ],
        "simulate" | "robot_geometry" => vec![
            "simulate".into(),
            "--scenario".into(),
            "circle".into(),
            "--duration".into(),
            "1".into(),
            "--out".into(),
            out("sim"),
        ],
        "least_squares" => vec![
            "calibrate".into(),
            "least-squares".into(),
            "--encoders".into(),
            f("duckie-encoders.csv"),
            "--truth".into(),
            f("duckie-truth.csv"),
        ],
        "report" => vec![
            "report".into(),
            f("duckie-encoders.csv"),
            "--truth".into(),
            f("duckie-truth.csv"),
            "--out".into(),
            out("report"),
        ],
        other => panic!("no command for the job '{other}'"),
    };
    v
}

#[test]
fn every_option_of_the_parity_table_is_accepted_or_refused_as_it_says() {
    let rows = rows();
    assert!(rows.len() >= 40, "{} rows", rows.len());
    for (i, row) in rows.iter().enumerate() {
        let dir = tempfile::tempdir().unwrap();
        let job = row["job"].as_str().unwrap();
        let option = row["option"].as_str().unwrap();
        let mut args = command(job, dir.path());
        // A duration given for the row replaces the job's own.
        if option == "duration"
            && let Some(at) = args.iter().position(|a| a == "--duration")
        {
            args.drain(at..at + 2);
        }
        for (k, v) in row
            .get("with")
            .and_then(|w| w.as_object())
            .into_iter()
            .flatten()
        {
            args.extend([flag(k), v.as_str().unwrap().to_owned()]);
        }
        args.push(format!(
            "{}={}",
            flag(option),
            row["value"].as_str().unwrap()
        ));
        let argv: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = duckiebot(&argv, dir.path());
        let err = text(&out.stderr);
        if row["accepted"].as_bool().unwrap() {
            assert!(out.status.success(), "row {i} {row}: {err}");
        } else {
            let expect = row["expect"]
                .as_str()
                .unwrap()
                .replace("{name}", &flag(option));
            assert_eq!(out.status.code(), Some(2), "row {i} {row}: {err}");
            assert!(
                err.contains(&expect),
                "row {i} {row}: '{expect}' not in {err}"
            );
        }
    }
}
