use duckiebot_io::{AtomicFile, BackgroundWriter, CsvOut, write_atomic};
use std::io::{self, Write};

#[test]
fn an_uncommitted_file_leaves_the_target_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("out.csv");
    std::fs::write(&target, "precious\n").unwrap();
    {
        let mut f = AtomicFile::create(&target).unwrap();
        f.write_all(b"half a resu").unwrap();
        // Dropped: a failed run.
    }
    assert_eq!(std::fs::read_to_string(&target).unwrap(), "precious\n");
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        1,
        "no temporary file left behind"
    );
    write_atomic(&target, b"whole\n").unwrap();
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
    // The first block is accepted; the thread's failure shows up by the
    // time the writer is finished at the latest.
    let mut result = Ok(());
    for _ in 0..100 {
        result = result.and(w.write_all(&[0u8; 1024]));
    }
    let finished = w.finish();
    assert!(result.is_err() || finished.is_err());
    let e = result.err().or(finished.err()).unwrap();
    assert!(e.to_string().contains("disk full"), "{e}");
    let mut ok = BackgroundWriter::new(Vec::new());
    ok.write_all(b"abc").unwrap();
    ok.write_all(b"def").unwrap();
    assert_eq!(ok.finish().unwrap(), b"abcdef");
}
