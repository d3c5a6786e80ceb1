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

/// The names in `dir` (not the record), sorted.
fn names_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != duckiebot_io::set::RECORD)
        .collect();
    v.sort();
    v
}

#[test]
fn a_set_appears_whole_at_its_commit_and_not_at_all_if_dropped() {
    use duckiebot_io::FileSet;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("out");
    let mut set = FileSet::new(&d, "test", ["a.csv", "sub/b.svg"]).unwrap();
    set.add("a.csv", b"one\n").unwrap();
    set.add("sub/b.svg", b"<svg/>").unwrap();
    // Written out, not yet in place.
    assert!(!d.join("a.csv").exists());
    set.commit().unwrap();
    assert_eq!(std::fs::read(d.join("a.csv")).unwrap(), b"one\n");
    assert_eq!(std::fs::read(d.join("sub/b.svg")).unwrap(), b"<svg/>");
    // A second set, dropped before its commit: nothing changes.
    let mut set = FileSet::new(&d, "test", ["a.csv"]).unwrap();
    set.add("a.csv", b"two\n").unwrap();
    drop(set);
    assert_eq!(std::fs::read(d.join("a.csv")).unwrap(), b"one\n");
    assert_eq!(names_in(&d), ["a.csv", "sub"]);
    // A set without the sub-folder's file removes it, and the folder.
    let mut set = FileSet::new(&d, "test", ["a.csv"]).unwrap();
    set.add("a.csv", b"three\n").unwrap();
    let done = set.commit().unwrap();
    assert_eq!(done.removed, [d.join("sub/b.svg")]);
    assert_eq!(names_in(&d), ["a.csv"]);
}

#[test]
fn a_set_never_replaces_nor_removes_what_it_did_not_write() {
    use duckiebot_io::FileSet;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Files the tool never wrote: refused by name, before any work.
    std::fs::write(d.join("mine.csv"), "t,x,y,theta\n").unwrap();
    #[cfg(unix)]
    std::os::unix::fs::symlink(d.join("mine.csv"), d.join("link.csv")).unwrap();
    std::fs::create_dir(d.join("folder.csv")).unwrap();
    let refused = |name: &str, why: &str| {
        let e = FileSet::new(d, "test", [name])
            .err()
            .expect(name)
            .to_string();
        assert!(e.contains(why), "{name}: {e}");
    };
    refused("mine.csv", "is not a file this tool wrote");
    #[cfg(unix)]
    refused("link.csv", "is a symbolic link");
    refused("folder.csv", "is a folder");
    refused("../escape.csv", "not a plain name");
    // Other spellings of one file's name.
    for alias in ["a//b.csv", "a/./b.csv", "a/b.csv/", "./b.csv"] {
        refused(alias, "not a plain name");
    }
    refused(".duckiebot-files.json", "not a plain name");
    // The tool's own file, changed since, is the user's now: not removed
    // by a set without it, and a set with it is refused.
    let mut set = FileSet::new(d, "test", ["ours.csv", "gone.csv"]).unwrap();
    set.add("ours.csv", b"1\n").unwrap();
    set.add("gone.csv", b"2\n").unwrap();
    set.commit().unwrap();
    std::fs::write(d.join("ours.csv"), "edited by hand\n").unwrap();
    let mut set = FileSet::new(d, "test", ["other.csv"]).unwrap();
    set.add("other.csv", b"3\n").unwrap();
    let done = set.commit().unwrap();
    assert_eq!(done.kept, [d.join("ours.csv")]);
    assert_eq!(done.removed, [d.join("gone.csv")]);
    assert_eq!(
        std::fs::read_to_string(d.join("ours.csv")).unwrap(),
        "edited by hand\n"
    );
    refused("ours.csv", "is not a file this tool wrote");
    // A member whose place is taken between the plan and the commit: the
    // commit is refused and the folder keeps what it had.
    let mut set = FileSet::new(d, "test", ["late.csv"]).unwrap();
    set.add("late.csv", b"4\n").unwrap();
    std::fs::write(d.join("late.csv"), "the user's, meanwhile\n").unwrap();
    let e = set.commit().unwrap_err().to_string();
    assert!(e.contains("late.csv: is not a file this tool wrote"), "{e}");
    assert_eq!(
        std::fs::read_to_string(d.join("late.csv")).unwrap(),
        "the user's, meanwhile\n"
    );
    assert!(names_in(d).iter().all(|n| !n.ends_with(".part")));
    // A record that cannot be read: nothing can be told the tool's.
    std::fs::write(d.join(duckiebot_io::set::RECORD), "{ not json").unwrap();
    refused("other.csv", "is not a record this tool can read");
    std::fs::remove_file(d.join(duckiebot_io::set::RECORD)).unwrap();
    #[cfg(unix)]
    {
        // A record that is a FIFO is not read (it would never end).
        let fifo = d.join(duckiebot_io::set::RECORD);
        assert!(
            std::process::Command::new("mkfifo")
                .arg(&fifo)
                .status()
                .unwrap()
                .success()
        );
        refused("other.csv", "is not a regular file");
        std::fs::remove_file(&fifo).unwrap();
        // A sub-folder that is a link out of the folder.
        let outside = tempfile::tempdir().unwrap();
        std::os::unix::fs::symlink(outside.path(), d.join("sub")).unwrap();
        refused("sub/x.svg", "is not a folder");
    }
}

#[cfg(unix)]
#[test]
fn a_record_edited_to_name_a_file_outside_the_folder_cannot_remove_it() {
    use duckiebot_io::FileSet;
    use std::os::unix::fs::MetadataExt;
    let dir = tempfile::tempdir().unwrap();
    let (d, victim) = (dir.path().join("out"), dir.path().join("victim.csv"));
    std::fs::write(&victim, "precious\n").unwrap();
    let mut set = FileSet::new(&d, "test", ["a.csv"]).unwrap();
    set.add("a.csv", b"a\n").unwrap();
    set.commit().unwrap();
    // The victim's exact identity, under a name that leads out.
    let m = std::fs::metadata(&victim).unwrap();
    let id = serde_json::json!({"by": "test", "ids": [{
        "ino": m.ino(), "size": m.len(),
        "mtime_ns": m.modified().unwrap().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64,
    }]});
    let record = d.join(duckiebot_io::set::RECORD);
    let mut r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&record).unwrap()).unwrap();
    r["files"]["../victim.csv"] = id.clone();
    r["files"][victim.to_str().unwrap()] = id;
    r["folders"] = serde_json::json!([".."]);
    std::fs::write(&record, r.to_string()).unwrap();
    let mut set = FileSet::new(&d, "test", ["b.csv"]).unwrap();
    set.add("b.csv", b"b\n").unwrap();
    set.commit().unwrap();
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious\n");
    assert!(!d.join("a.csv").exists() && d.join("b.csv").exists());
}

#[test]
#[cfg(unix)]
fn a_set_interrupted_among_its_renames_can_be_replaced_by_the_next() {
    use duckiebot_io::FileSet;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut set = FileSet::new(d, "test", ["a.csv", "b.csv"]).unwrap();
    set.add("a.csv", b"old a\n").unwrap();
    set.add("b.csv", b"old b\n").unwrap();
    set.commit().unwrap();
    // What a power cut among the renames leaves: the record naming the old
    // and the new files, a.csv new, b.csv old. (The journal is the
    // record a commit writes before its renames; rebuilt here by hand.)
    let record: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join(duckiebot_io::set::RECORD)).unwrap()).unwrap();
    let old_a = record["files"]["a.csv"]["ids"][0].clone();
    std::fs::write(d.join("new-a"), "new a\n").unwrap();
    std::fs::rename(d.join("new-a"), d.join("a.csv")).unwrap();
    let meta = std::fs::metadata(d.join("a.csv")).unwrap();
    use std::os::unix::fs::MetadataExt;
    let new_a = serde_json::json!({
        "ino": meta.ino(), "size": meta.len(),
        "mtime_ns": meta.modified().unwrap().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64,
    });
    let mut journal = record.clone();
    journal["files"]["a.csv"]["ids"] = serde_json::json!([old_a, new_a]);
    std::fs::write(d.join(duckiebot_io::set::RECORD), journal.to_string()).unwrap();
    let mut set = FileSet::new(d, "test", ["a.csv", "b.csv"]).unwrap();
    set.add("a.csv", b"next a\n").unwrap();
    set.add("b.csv", b"next b\n").unwrap();
    set.commit().unwrap();
    assert_eq!(std::fs::read(d.join("a.csv")).unwrap(), b"next a\n");
    assert_eq!(std::fs::read(d.join("b.csv")).unwrap(), b"next b\n");
}

#[cfg(unix)]
#[test]
fn a_stale_file_behind_a_link_and_a_folder_the_user_made_are_left_alone() {
    use duckiebot_io::FileSet;
    let dir = tempfile::tempdir().unwrap();
    let (d, outside) = (dir.path().join("out"), dir.path().join("outside"));
    std::fs::create_dir_all(d.join("mine")).unwrap();
    let mut set = FileSet::new(&d, "test", ["sub/a.csv", "mine/b.csv"]).unwrap();
    set.add("sub/a.csv", b"a\n").unwrap();
    set.add("mine/b.csv", b"b\n").unwrap();
    set.commit().unwrap();
    // The user moves the tool's sub-folder away and links to it.
    std::fs::rename(d.join("sub"), &outside).unwrap();
    std::os::unix::fs::symlink(&outside, d.join("sub")).unwrap();
    let mut set = FileSet::new(&d, "test", ["c.csv"]).unwrap();
    set.add("c.csv", b"c\n").unwrap();
    let done = set.commit().unwrap();
    assert_eq!(std::fs::read(outside.join("a.csv")).unwrap(), b"a\n");
    assert_eq!(done.kept, [d.join("sub/a.csv")]);
    // The tool's file in the user's folder went; the folder stays.
    assert_eq!(done.removed, [d.join("mine/b.csv")]);
    assert!(d.join("mine").is_dir());
}

/// A commit that fails half way (a file it must move that cannot be
/// moved: immutable, as `chattr +i` makes it) is undone: the folder as
/// it was.
#[cfg(target_os = "linux")]
#[test]
fn a_commit_that_fails_half_way_is_undone() {
    use duckiebot_io::FileSet;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut set = FileSet::new(d, "test", ["a.csv", "b.csv", "z.csv"]).unwrap();
    for name in ["a.csv", "b.csv", "z.csv"] {
        set.add(name, format!("old {name}\n").as_bytes()).unwrap();
    }
    set.commit().unwrap();
    let chattr = |flag: &str| {
        std::process::Command::new("chattr")
            .args([flag, d.join("z.csv").to_str().unwrap()])
            .status()
            .is_ok_and(|s| s.success())
    };
    if !chattr("+i") {
        eprintln!("chattr +i is not allowed here: the failure cannot be made");
        return;
    }
    let before: Vec<(String, Vec<u8>)> = names_in(d)
        .into_iter()
        .map(|n| (n.clone(), std::fs::read(d.join(&n)).unwrap()))
        .collect();
    // a.csv and b.csv replaced, z.csv (stale) cannot be moved.
    let mut set = FileSet::new(d, "test", ["a.csv", "b.csv"]).unwrap();
    set.add("a.csv", b"new a\n").unwrap();
    set.add("b.csv", b"new b\n").unwrap();
    let e = set.commit().unwrap_err().to_string();
    chattr("-i");
    assert!(e.contains("z.csv"), "{e}");
    let after: Vec<(String, Vec<u8>)> = names_in(d)
        .into_iter()
        .map(|n| (n.clone(), std::fs::read(d.join(&n)).unwrap()))
        .collect();
    assert_eq!(after, before);
    // And the next run replaces all of it.
    let mut set = FileSet::new(d, "test", ["a.csv"]).unwrap();
    set.add("a.csv", b"next a\n").unwrap();
    set.commit().unwrap();
    assert_eq!(names_in(d), ["a.csv"]);
}

#[test]
fn a_set_leaves_another_command_s_files_and_a_dropped_one_its_folders() {
    use duckiebot_io::FileSet;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("run");
    // A simulation's set, then a report's into the same folder.
    let mut sim = FileSet::new(&d, "simulate", ["truth.csv", "speed.svg"]).unwrap();
    sim.add("truth.csv", b"t,x,y\n").unwrap();
    sim.add("speed.svg", b"<svg/>").unwrap();
    sim.commit().unwrap();
    let mut report = FileSet::new(&d, "report", ["report.html"]).unwrap();
    report.add("report.html", b"<html/>").unwrap();
    let done = report.commit().unwrap();
    assert!(done.removed.is_empty(), "{done:?}");
    assert_eq!(names_in(&d), ["report.html", "speed.svg", "truth.csv"]);
    // The simulation again: its files replaced, the report's left.
    let mut sim = FileSet::new(&d, "simulate", ["truth.csv"]).unwrap();
    sim.add("truth.csv", b"t,x,y\n1,0,0\n").unwrap();
    let done = sim.commit().unwrap();
    assert_eq!(done.removed, [d.join("speed.svg")]);
    assert_eq!(names_in(&d), ["report.html", "truth.csv"]);
    // A set dropped uncommitted takes the folders it made with it.
    let fresh = dir.path().join("new/deep");
    let mut set = FileSet::new(&fresh, "test", ["sub/a.csv"]).unwrap();
    set.add("sub/a.csv", b"a").unwrap();
    assert!(fresh.join("sub").is_dir());
    drop(set);
    assert!(!fresh.exists());
    // A name started twice in one set is refused.
    let mut set = FileSet::new(&d, "test", ["x.csv"]).unwrap();
    let first = set.create("x.csv").unwrap();
    let e = set.create("x.csv").err().unwrap().to_string();
    assert!(e.contains("written twice"), "{e}");
    drop(first);
}
