//! The output rule, end to end: standard output and error that fail,
//! devices and FIFOs, interrupted runs, stale files.

use super::{assert_exit, duckiebot, fixture, refused, text};
use std::path::Path;
use std::process::{Command, Stdio};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_duckiebot"))
}

/// Every command that prints on standard output, with inputs made in `d`.
fn printing_commands(d: &Path) -> Vec<Vec<String>> {
    let bag = fixture("duckie.bag").display().to_string();
    let enc = fixture("duckie-encoders.csv").display().to_string();
    std::fs::write(
        d.join("errors.csv"),
        "direction,x,y\ncw,0.12,0.05\ncw,0.11,0.06\nccw,-0.1,0.02\nccw,-0.09,0.03\n",
    )
    .unwrap();
    let v = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    vec![
        v(&["params"]),
        v(&["kinematics", "inverse", "--v", "0.3", "--omega", "1"]),
        v(&[
            "kinematics",
            "forward",
            "--left",
            "0.3",
            "--right",
            "0.4",
            "--json",
        ]),
        v(&["logs", "info", &bag]),
        v(&[
            "calibrate",
            "umbmark",
            "--errors",
            "errors.csv",
            "--side",
            "4",
        ]),
        v(&[
            "calibrate",
            "umbmark",
            "--errors",
            "errors.csv",
            "--side",
            "4",
            "--json",
        ]),
        v(&[
            "calibrate",
            "umbmark",
            "--errors",
            "errors.csv",
            "--side",
            "4",
            "--out",
            "-",
        ]),
        v(&["bench", "--samples", "1000", "--runs", "1"]),
        v(&["odometry", &enc]),
        v(&["demo", "--out", "demo"]),
    ]
}

#[test]
fn a_closed_pipe_ends_every_command_quietly() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for args in printing_commands(d) {
        // The reading end is closed before the command starts: its first
        // write fails.
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let out = bin()
            .args(&args)
            .current_dir(d)
            .stdin(Stdio::null())
            .stdout(writer)
            .stderr(Stdio::piped())
            .output()
            .unwrap();
        assert_eq!(
            out.status.code(),
            Some(0),
            "{args:?}: {}",
            text(&out.stderr)
        );
        let err = text(&out.stderr);
        assert!(
            !err.contains("panicked") && !err.contains("Broken pipe"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn a_full_disk_is_exit_1_with_a_message() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let full = || {
        std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap()
    };
    for args in printing_commands(d) {
        let out = bin()
            .args(&args)
            .current_dir(d)
            .stdin(Stdio::null())
            .stdout(full())
            .stderr(Stdio::piped())
            .output()
            .unwrap();
        assert_exit(&args, &out, 1, "standard output: No space left on device");
    }
    // Standard error full: the summary cannot be written; exit 1, no panic.
    let enc = fixture("duckie-encoders.csv");
    let out = bin()
        .arg("odometry")
        .arg(&enc)
        .args(["--out", "o.csv"])
        .current_dir(d)
        .stderr(full())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
}

#[cfg(unix)]
#[test]
fn devices_fifos_and_links_are_written_into() {
    use std::os::unix::fs::FileTypeExt;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let enc = fixture("duckie-encoders.csv");
    let enc = enc.to_str().unwrap();
    // A character device like /dev/null, made here (never the real /dev).
    let made = Command::new("mknod")
        .arg(d.join("null"))
        .args(["c", "1", "3"])
        .status()
        .is_ok_and(|s| s.success());
    if made {
        std::os::unix::fs::symlink(d.join("null"), d.join("null-link")).unwrap();
        for out in ["null", "null-link"] {
            let o = duckiebot(&["odometry", enc, "--out", out], d);
            assert!(o.status.success(), "{out}: {}", text(&o.stderr));
        }
        let o = duckiebot(
            &[
                "calibrate",
                "gain-trim",
                "--speed",
                "0.3",
                "--duration",
                "5",
                "--x",
                "1.5",
                "--y",
                "0",
                "--out",
                "null",
                "--duckietown",
                "null-link",
            ],
            d,
        );
        assert!(o.status.success(), "{}", text(&o.stderr));
        assert!(
            std::fs::metadata(d.join("null"))
                .unwrap()
                .file_type()
                .is_char_device()
        );
        assert!(
            std::fs::symlink_metadata(d.join("null-link"))
                .unwrap()
                .file_type()
                .is_symlink()
        );
    } else {
        eprintln!("mknod not permitted: the device case is skipped");
    }
    // A FIFO with a reader, as `--out >(gzip > o.gz)` gives.
    let fifo = d.join("pipe");
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let reader = std::thread::spawn(move || std::fs::read_to_string(&fifo).unwrap());
    let o = duckiebot(&["odometry", enc, "--out", "pipe"], d);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let got = reader.join().unwrap();
    assert!(
        got.starts_with("t,x,y,theta\n1700000000.0,0.0,0.0,0.0\n") && got.lines().count() == 301
    );
    assert!(
        std::fs::metadata(d.join("pipe"))
            .unwrap()
            .file_type()
            .is_fifo()
    );
    let names: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert!(
        names
            .iter()
            .all(|n| !n.to_string_lossy().ends_with(".part")),
        "{names:?}"
    );
}

/// Waits until `dir` holds a temporary file; false after 20 s.
fn wait_for_part(dir: &Path) -> bool {
    for _ in 0..400 {
        if let Ok(rd) = std::fs::read_dir(dir)
            && rd
                .filter_map(Result::ok)
                .any(|e| e.file_name().to_string_lossy().ends_with(".part"))
        {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    false
}

#[cfg(unix)]
#[test]
fn an_interrupted_run_leaves_nothing_behind() {
    for (signal, code) in [("INT", 130), ("TERM", 143), ("HUP", 129)] {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let mut child = bin()
            .args([
                "simulate",
                "--scenario",
                "circle",
                "--duration",
                "80000",
                "--out",
                "runs/deep",
            ])
            .current_dir(d)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        assert!(
            wait_for_part(&d.join("runs/deep")),
            "{signal}: no temporary file appeared"
        );
        let killed = Command::new("kill")
            .args([format!("-{signal}"), child.id().to_string()])
            .status()
            .unwrap();
        assert!(killed.success());
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(code), "{signal}");
        // The temporary files and the folders the run made are gone.
        let left: Vec<_> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        assert!(left.is_empty(), "{signal}: {left:?}");
    }
}

#[test]
fn an_export_leaves_no_stale_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bag = fixture("duckie.bag");
    let bag = bag.to_str().unwrap();
    assert!(
        duckiebot(&["logs", "export", bag, "--out", "x"], d)
            .status
            .success()
    );
    for f in ["encoders.csv", "commands.csv", "truth.csv"] {
        assert!(d.join("x").join(f).exists(), "{f}");
    }
    // A log with ticks only (odometry's MCAP output: poses are not truth).
    let made = duckiebot(&["odometry", bag, "--out", "o.mcap"], d);
    assert!(made.status.success());
    // The user's own file of that name, not an export's, is kept.
    std::fs::write(d.join("x/commands.csv"), "my notes\n").unwrap();
    let out = duckiebot(&["logs", "export", "o.mcap", "--out", "x"], d);
    let err = text(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(d.join("x/encoders.csv").exists());
    assert!(
        !d.join("x/truth.csv").exists(),
        "the old truth.csv was left"
    );
    assert!(err.contains("removed x/truth.csv"), "{err}");
    let notes = std::fs::read_to_string(d.join("x/commands.csv")).unwrap();
    assert_eq!(notes, "my notes\n");
    assert!(err.contains("left x/commands.csv as it is"), "{err}");
}

/// A copy of the fixture encoder log as `d/in.csv`.
fn an_input(d: &Path) {
    std::fs::copy(fixture("duckie-encoders.csv"), d.join("in.csv")).unwrap();
}

#[test]
fn standard_output_onto_an_input_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    an_input(d);
    let before = std::fs::read(d.join("in.csv")).unwrap();
    // `duckiebot odometry in.csv >> in.csv`
    let appending = std::fs::OpenOptions::new()
        .append(true)
        .open(d.join("in.csv"))
        .unwrap();
    let out = bin()
        .args(["odometry", "in.csv"])
        .current_dir(d)
        .stdout(appending)
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    assert_exit(
        "odometry in.csv >> in.csv",
        &out,
        2,
        "is this run's standard output too",
    );
    assert_eq!(std::fs::read(d.join("in.csv")).unwrap(), before);
}

#[test]
fn two_outputs_that_are_one_file_by_a_hard_link_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Two outputs that are one file by a hard link.
    std::fs::write(d.join("h1.toml"), "old\n").unwrap();
    std::fs::hard_link(d.join("h1.toml"), d.join("h2.yaml")).unwrap();
    let args = [
        "calibrate",
        "gain-trim",
        "--speed",
        "0.3",
        "--duration",
        "5",
        "--x",
        "1.5",
        "--y",
        "0",
        "--out",
        "h1.toml",
        "--duckietown",
        "h2.yaml",
    ];
    refused(&args, d, "is also the output");
}

#[test]
fn a_long_but_legal_output_name_gets_a_temporary_name_that_fits() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    an_input(d);
    // A long but legal name: the temporary name is cut to fit.
    let long = format!("{}.csv", "a".repeat(240));
    let out = duckiebot(&["odometry", "in.csv", "--out", &long], d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(d.join(&long).exists());
}

#[test]
fn a_log_on_standard_input_is_read_whole() {
    // The format is told by content, but a pipe is not read ahead: its
    // first bytes would be lost to the CSV reader.
    let enc = fixture("duckie-encoders.csv");
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args(["odometry", "/dev/stdin"])
        .current_dir(dir.path())
        .stdin(std::fs::File::open(&enc).unwrap())
        .output()
        .unwrap();
    // (A file on standard input is a file; a pipe is the case that matters.)
    assert!(out.status.success(), "{}", text(&out.stderr));
    let mut child = bin()
        .args(["odometry", "/dev/stdin"])
        .current_dir(dir.path())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let bytes = std::fs::read(&enc).unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let feeder = std::thread::spawn(move || {
        use std::io::Write;
        stdin.write_all(&bytes).unwrap();
    });
    let out = child.wait_with_output().unwrap();
    feeder.join().unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(text(&out.stdout).lines().count(), 301);
}

/// Every file under `dir` (the folder's record of what the tool wrote
/// apart: it holds inode numbers), by name.
fn files(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in rd {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if !p.ends_with(duckiebot_io::set::RECORD) {
                let rel = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

#[test]
fn a_users_own_file_in_an_export_folder_is_never_removed_nor_replaced() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bag = fixture("duckie.bag");
    let bag = bag.to_str().unwrap();
    assert!(
        duckiebot(&["odometry", bag, "--out", "o.mcap"], d)
            .status
            .success()
    );
    // A motion-capture file headed as an export's truth would be.
    std::fs::create_dir(d.join("x")).unwrap();
    let mine = "t,x,y,theta\n0.0,1.0,2.0,0.5\n";
    std::fs::write(d.join("x/truth.csv"), mine).unwrap();
    // A log without truth: the user's truth.csv stays.
    let out = duckiebot(&["logs", "export", "o.mcap", "--out", "x"], d);
    assert_exit("ticks only", &out, 0, "wrote");
    assert_eq!(
        std::fs::read_to_string(d.join("x/truth.csv")).unwrap(),
        mine
    );
    assert!(d.join("x/encoders.csv").exists());
    // A log with truth would replace it: refused, the folder as it was.
    let before = files(d);
    let out = duckiebot(&["logs", "export", bag, "--out", "x"], d);
    assert_exit(
        "with truth",
        &out,
        2,
        "x/truth.csv: is not a file this tool wrote",
    );
    assert_eq!(files(d), before);
    let left: Vec<_> = std::fs::read_dir(d.join("x"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".part"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn a_report_without_truth_after_one_with_leaves_only_its_own_pictures() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (log, truth) = (fixture("duckie-encoders.csv"), fixture("duckie-truth.csv"));
    let (log, truth) = (log.to_str().unwrap(), truth.to_str().unwrap());
    let out = duckiebot(&["report", log, "--truth", truth, "--out", "r"], d);
    assert_exit("with truth", &out, 0, "6 pictures");
    assert!(d.join("r/error.svg").exists());
    let out = duckiebot(&["report", log, "--out", "r"], d);
    assert_exit("without", &out, 0, "4 pictures");
    let names: Vec<String> = files(&d.join("r")).into_keys().collect();
    assert_eq!(
        names,
        [
            "heading.svg",
            "report.html",
            "timing.svg",
            "trajectory.svg",
            "wheels.svg"
        ]
    );
    // The same run into a fresh folder gives the same files, byte for byte.
    let out = duckiebot(&["report", log, "--out", "fresh"], d);
    assert_exit("fresh", &out, 0, "4 pictures");
    assert_eq!(files(&d.join("r")), files(&d.join("fresh")));
}

#[cfg(unix)]
#[test]
fn a_set_cut_short_by_a_full_disk_leaves_the_folder_as_it_was() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sim = |duration: &str, limit_kb: Option<u32>| {
        // A file size limit (`ulimit -f`, its signal ignored) makes a
        // write fail as a full disk does, once the set is part written.
        let limit = limit_kb.map_or(String::new(), |k| format!("trap '' XFSZ; ulimit -f {k}; "));
        Command::new("bash")
            .arg("-c")
            .arg(format!(
                "{limit}exec \"$0\" simulate --scenario circle --model kinematic --duration {duration} --out s"
            ))
            .arg(env!("CARGO_BIN_EXE_duckiebot"))
            .current_dir(d)
            .output()
            .unwrap()
    };
    assert_exit("first", &sim("2", None), 0, "wrote");
    let before = files(d);
    let out = sim("60", Some(64));
    assert_exit("cut short", &out, 1, "s: File too large");
    assert_eq!(files(d), before, "{}", text(&out.stderr));
    let names: Vec<String> = std::fs::read_dir(d.join("s"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".part"))
        .collect();
    assert!(names.is_empty(), "{names:?}");
}

/// Two runs into one folder at once, `pairs` times: each time the folder
/// ends with exactly one run's set, whole (the sets as the runs give them
/// alone into fresh folders).
fn concurrently(name: &str, pairs: usize, a: &[&str], b: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let run = |args: &[&str], out: &str| {
        let mut all: Vec<&str> = args.to_vec();
        all.extend(["--out", out]);
        let mut c = bin();
        c.args(&all)
            .current_dir(d)
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        c
    };
    let alone = |args: &[&str], out: &str| {
        let o = run(args, out).output().unwrap();
        assert!(o.status.success(), "{name}: {}", text(&o.stderr));
        files(&d.join(out))
    };
    let (set_a, set_b) = (alone(a, "alone-a"), alone(b, "alone-b"));
    assert_ne!(set_a, set_b, "{name}: the two runs must differ");
    let (mut ends_a, mut ends_b) = (0, 0);
    for i in 0..pairs {
        let (mut first, mut second) = if i % 2 == 0 { (a, b) } else { (b, a) };
        if i % 4 >= 2 {
            std::mem::swap(&mut first, &mut second);
        }
        let p = run(first, "shared").spawn().unwrap();
        let q = run(second, "shared").spawn().unwrap();
        for c in [p, q] {
            let o = c.wait_with_output().unwrap();
            assert!(o.status.success(), "{name} pair {i}: {}", text(&o.stderr));
        }
        let now = files(&d.join("shared"));
        if now == set_a {
            ends_a += 1;
        } else if now == set_b {
            ends_b += 1;
        } else {
            let names: Vec<&String> = now.keys().collect();
            panic!("{name} pair {i}: a mixed folder: {names:?}");
        }
    }
    eprintln!("{name}: {pairs} pairs, {ends_a} ended with A's set, {ends_b} with B's");
}

#[test]
fn simultaneous_runs_into_one_folder_end_with_one_whole_set() {
    let (log, truth) = (fixture("duckie-encoders.csv"), fixture("duckie-truth.csv"));
    let (log, truth) = (log.to_str().unwrap(), truth.to_str().unwrap());
    let bag = fixture("duckie.bag");
    let bag = bag.to_str().unwrap();
    // The same ticks without truth, commands or IMU.
    let ticks = tempfile::tempdir().unwrap();
    let made = duckiebot(&["odometry", bag, "--out", "o.mcap"], ticks.path());
    assert!(made.status.success());
    let ticks_mcap = ticks.path().join("o.mcap");
    let ticks_mcap = ticks_mcap.to_str().unwrap();
    concurrently(
        "report",
        34,
        &["report", log, "--truth", truth],
        &["report", log],
    );
    concurrently(
        "export",
        33,
        &["logs", "export", bag],
        &["logs", "export", ticks_mcap],
    );
    let sim = |scenario: &'static str| {
        [
            "simulate",
            "--scenario",
            scenario,
            "--model",
            "kinematic",
            "--duration",
            "3",
        ]
    };
    concurrently("simulate", 33, &sim("circle"), &sim("spin"));
}

#[cfg(unix)]
#[test]
fn a_demo_whose_reader_goes_away_still_writes_its_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new("bash")
        .arg("-c")
        .arg("\"$0\" demo --out p | head -n 1; echo \"exit ${PIPESTATUS[0]}\"")
        .arg(env!("CARGO_BIN_EXE_duckiebot"))
        .current_dir(dir.path())
        .output()
        .unwrap();
    let said = text(&out.stdout);
    assert!(
        said.starts_with("duckiebot demo:") && said.ends_with("exit 0\n"),
        "{said}"
    );
    assert!(dir.path().join("p/report.html").is_file());
    assert!(dir.path().join("p/circle/encoders.csv").is_file());
}
