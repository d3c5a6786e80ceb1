use duckiebot_io::output::{Kind, check_planned, classify, declare_inputs, prepare_dir};
use duckiebot_io::{BackgroundWriter, CsvOut, Output, OutputError, write_file};
use std::io::{self, Write};
use std::path::Path;

#[test]
fn an_uncommitted_file_leaves_the_target_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("out.csv");
    std::fs::write(&target, "precious\n").unwrap();
    {
        let mut f = Output::create(&target).unwrap();
        f.write_all(b"half a resu").unwrap();
        // Dropped: a failed run.
    }
    assert_eq!(std::fs::read_to_string(&target).unwrap(), "precious\n");
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        1,
        "no temporary file left behind"
    );
    write_file(&target, b"whole\n").unwrap();
    assert_eq!(std::fs::read_to_string(&target).unwrap(), "whole\n");
}

#[test]
fn csv_out_writes_shortest_round_trip_numbers() {
    let mut out = CsvOut::new(Vec::new(), "a,b,c").unwrap();
    out.float(0.1).int(-3).text("left").end().unwrap();
    out.float(1.0 / 3.0)
        .float(1e-300)
        .float(-0.0)
        .end()
        .unwrap();
    let text = String::from_utf8(out.finish().unwrap()).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "a,b,c");
    assert_eq!(lines[1], "0.1,-3,left");
    let v: Vec<f64> = lines[2].split(',').map(|f| f.parse().unwrap()).collect();
    assert_eq!(v, [1.0 / 3.0, 1e-300, -0.0]);
}

struct Failing;
impl Write for Failing {
    fn write(&mut self, _: &[u8]) -> io::Result<usize> {
        Err(io::Error::other("disk full"))
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

#[test]
fn background_writer_reports_the_inner_error() {
    let mut w = BackgroundWriter::new(Failing);
    // The first block is accepted; at most eight wait, so long before the
    // hundredth write one waits for the thread, which failed on the first:
    // the writes report its error, and finishing fails too.
    let mut result = Ok(());
    for _ in 0..100 {
        result = result.and(w.write_all(&[0u8; 1024]));
    }
    let finished = w.finish();
    let e = result.unwrap_err();
    assert!(e.to_string().contains("disk full"), "{e}");
    assert!(finished.is_err());
    let mut ok = BackgroundWriter::new(Vec::new());
    ok.write_all(b"abc").unwrap();
    ok.write_all(b"def").unwrap();
    assert_eq!(ok.finish().unwrap(), b"abcdef");
}

/// The names in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn a_temporary_file_is_named_after_its_target() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("truth.csv");
    let mut f = Output::create(&target).unwrap();
    f.write_all(b"t,x,y\n").unwrap();
    let names = listing(dir.path());
    assert_eq!(names.len(), 1, "{names:?}");
    assert!(
        names[0].starts_with(".truth.csv.duckiebot-") && names[0].ends_with(".part"),
        "{names:?}"
    );
    f.commit().unwrap();
    assert_eq!(listing(dir.path()), ["truth.csv"]);
}

#[cfg(unix)]
#[test]
fn devices_and_fifos_are_written_into_never_replaced() {
    use std::os::unix::fs::FileTypeExt;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A character device like /dev/null (major 1, minor 3), made here: never the real /dev.
    let null = d.join("null");
    let made = std::process::Command::new("mknod")
        .arg(&null)
        .args(["c", "1", "3"])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if made {
        assert_eq!(classify(&null).unwrap(), Kind::Into);
        write_file(&null, b"poses\n").unwrap();
        assert!(
            std::fs::metadata(&null)
                .unwrap()
                .file_type()
                .is_char_device()
        );
        // Through a symbolic link too.
        let link = d.join("null-link");
        std::os::unix::fs::symlink(&null, &link).unwrap();
        write_file(&link, b"poses\n").unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert!(
            std::fs::metadata(&null)
                .unwrap()
                .file_type()
                .is_char_device()
        );
        // A block device is refused.
        let disk = d.join("disk");
        assert!(
            std::process::Command::new("mknod")
                .arg(&disk)
                .args(["b", "7", "200"])
                .status()
                .unwrap()
                .success()
        );
        let e = write_file(&disk, b"x").unwrap_err();
        assert!(
            matches!(e, OutputError::Refused { .. }) && e.to_string().contains("block device"),
            "{e}"
        );
    } else {
        eprintln!("mknod not permitted here: device case skipped");
    }
    // A FIFO with a reader: written into, still a FIFO afterwards.
    let fifo = d.join("fifo");
    assert!(
        std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read(&fifo).unwrap())
    };
    write_file(&fifo, b"through the pipe\n").unwrap();
    assert_eq!(reader.join().unwrap(), b"through the pipe\n");
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
    assert_eq!(
        listing(d).iter().filter(|n| n.ends_with(".part")).count(),
        0
    );
}

#[test]
fn a_link_to_a_file_keeps_the_link_and_replaces_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("real.csv"), "old\n").unwrap();
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(d.join("real.csv"), d.join("link.csv")).unwrap();
        write_file(&d.join("link.csv"), b"new\n").unwrap();
        assert!(
            std::fs::symlink_metadata(d.join("link.csv"))
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(
            std::fs::read_to_string(d.join("real.csv")).unwrap(),
            "new\n"
        );
        // A link to nothing is refused.
        std::os::unix::fs::symlink(d.join("gone"), d.join("dangling")).unwrap();
        assert!(matches!(
            classify(&d.join("dangling")),
            Err(OutputError::Refused { .. })
        ));
    }
}

#[test]
fn folders_and_files_where_the_other_is_expected_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let e = write_file(d, b"x").unwrap_err();
    assert!(
        matches!(e, OutputError::Refused { .. }) && e.to_string().contains("is a folder"),
        "{e}"
    );
    std::fs::write(d.join("plain"), "x").unwrap();
    let e = prepare_dir(&d.join("plain")).unwrap_err();
    assert!(
        e.to_string().contains("is a file, expected a folder"),
        "{e}"
    );
    let e = write_file(&d.join("plain/inside.csv"), b"x").unwrap_err();
    assert!(e.to_string().contains("is a file, not a folder"), "{e}");
}

#[test]
fn missing_parent_folders_are_created() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Missing parents are created.
    write_file(&d.join("a/b/c.csv"), b"x\n").unwrap();
    assert_eq!(std::fs::read_to_string(d.join("a/b/c.csv")).unwrap(), "x\n");
}

#[test]
fn no_output_is_an_input_by_any_name() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("x")).unwrap();
    std::fs::write(d.join("in.csv"), "t,left,right\n").unwrap();
    std::fs::hard_link(d.join("in.csv"), d.join("hard.csv")).unwrap();
    #[cfg(unix)]
    std::os::unix::fs::symlink(d.join("in.csv"), d.join("soft.csv")).unwrap();
    declare_inputs([d.join("in.csv").as_path()]);
    let mut names = vec![d.join("in.csv"), d.join("x/../in.csv"), d.join("hard.csv")];
    if cfg!(unix) {
        names.push(d.join("soft.csv"));
    }
    for name in &names {
        let e = Output::create(name)
            .err()
            .unwrap_or_else(|| panic!("{}", name.display()));
        assert!(e.to_string().contains("is one of this run's inputs"), "{e}");
        let e = check_planned([name.as_path()]).unwrap_err();
        assert!(matches!(e, OutputError::Refused { .. }), "{e}");
    }
    assert_eq!(
        std::fs::read_to_string(d.join("in.csv")).unwrap(),
        "t,left,right\n"
    );
}

#[test]
fn two_outputs_naming_one_file_or_both_standard_output_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("x")).unwrap();
    // Two outputs naming one file, or two on standard output.
    let e =
        check_planned([d.join("o.toml").as_path(), d.join("x/../o.toml").as_path()]).unwrap_err();
    assert!(e.to_string().contains("is also the output"), "{e}");
    let e = check_planned([Path::new("-"), Path::new("-")]).unwrap_err();
    assert!(
        e.to_string().contains("standard output is already taken"),
        "{e}"
    );
}
