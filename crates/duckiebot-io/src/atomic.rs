//! Output files that appear whole or not at all.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use tempfile::NamedTempFile;

/// A file written under a temporary name in the target's folder and renamed
/// over the target by [`AtomicFile::commit`]. Dropped without a commit, the
/// temporary file is removed and the target is untouched, so a failed run
/// never leaves half a result in place of a user's file.
pub struct AtomicFile {
    target: PathBuf,
    writer: BufWriter<NamedTempFile>,
}

impl AtomicFile {
    /// Starts writing what will become `target`.
    pub fn create(target: &Path) -> io::Result<Self> {
        Ok(Self {
            target: target.to_owned(),
            writer: BufWriter::with_capacity(1 << 16, temp_beside(target)?),
        })
    }

    /// Flushes and renames the file over the target. (No fsync: the rename
    /// protects against a failed or killed run, which is the promise here;
    /// syncing would double the time of a large output.)
    pub fn commit(self) -> io::Result<()> {
        let tmp = self.writer.into_inner().map_err(|e| e.into_error())?;
        tmp.persist(&self.target).map_err(|e| e.error)?;
        Ok(())
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.writer.write(buf)
    }
    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.writer.write_all(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.writer.flush()
    }
}

/// A temporary file in `target`'s folder, to be renamed over it: an
/// ordinary file (rw-r--r--), or with the permissions of the file it will
/// replace.
pub fn temp_beside(target: &Path) -> io::Result<NamedTempFile> {
    let dir = match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let mut builder = tempfile::Builder::new();
    builder.prefix(".duckiebot-").suffix(".part");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(target).map_or(0o644, |m| m.permissions().mode() & 0o7777);
        builder.permissions(std::fs::Permissions::from_mode(mode));
    }
    builder.tempfile_in(dir)
}

/// Writes `contents` to `target` atomically.
pub fn write_atomic(target: &Path, contents: &[u8]) -> io::Result<()> {
    let mut f = AtomicFile::create(target)?;
    f.write_all(contents)?;
    f.commit()
}

/// Opens a file for reading, naming it in the error.
pub fn open(path: &Path) -> Result<File, crate::InputError> {
    File::open(path).map_err(|e| crate::InputError::io(path, e))
}

/// A writer that hands its bytes to a thread of its own, so that the
/// system's write calls overlap the work that produces the bytes (the
/// machine has two cores; the odometry job uses one). Each `write` is one
/// message: give it large blocks ([`crate::CsvOut`] writes 64 KiB at a time).
/// At most eight blocks wait, so memory stays bounded.
pub struct BackgroundWriter<W: Write + Send + 'static> {
    tx: Option<std::sync::mpsc::SyncSender<Vec<u8>>>,
    worker: Option<std::thread::JoinHandle<io::Result<W>>>,
}

impl<W: Write + Send + 'static> BackgroundWriter<W> {
    /// Starts the thread that writes into `inner`.
    pub fn new(mut inner: W) -> Self {
        let (tx, rx) = std::sync::mpsc::sync_channel::<Vec<u8>>(8);
        let worker = std::thread::spawn(move || {
            for block in rx {
                inner.write_all(&block)?;
            }
            inner.flush()?;
            Ok(inner)
        });
        Self {
            tx: Some(tx),
            worker: Some(worker),
        }
    }

    /// Waits for every byte to be written; returns the inner writer or the
    /// first write error.
    pub fn finish(mut self) -> io::Result<W> {
        self.stop()
    }

    fn stop(&mut self) -> io::Result<W> {
        drop(self.tx.take());
        match self.worker.take().map(|w| w.join()) {
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(io::Error::other("the writer thread panicked")),
            None => Err(io::Error::other("the writer was already finished")),
        }
    }
}

impl<W: Write + Send + 'static> Write for BackgroundWriter<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let sent = self.tx.as_ref().map(|tx| tx.send(buf.to_vec()));
        match sent {
            Some(Ok(())) => Ok(buf.len()),
            // The thread stopped: it failed; report its error.
            _ => Err(self
                .stop()
                .err()
                .unwrap_or_else(|| io::Error::other("the writer thread stopped"))),
        }
    }

    /// Does not wait for the thread (see [`BackgroundWriter::finish`]).
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl<W: Write + Send + 'static> Drop for BackgroundWriter<W> {
    fn drop(&mut self) {
        if self.worker.is_some() {
            let _ = self.stop();
        }
    }
}
