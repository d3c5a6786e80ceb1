//! Every path the tool writes, by one rule.
//!
//! | what `--out` names | what happens |
//! |---|---|
//! | `-` | standard output |
//! | a regular file, or nothing yet | written under a temporary name beside it, `.NAME.duckiebot-XXXXXX.part`, and renamed over it when complete: a failed or interrupted run leaves the old file as it was |
//! | a symbolic link to a regular file | the same for the file it points to; the link stays |
//! | a character device or a FIFO (`/dev/null`, `>(gzip > o.gz)`), or a link to one | written into, never replaced |
//! | a directory, a block device, a socket | refused |
//! | one of the run's inputs (same device and inode: links, hard links and `x/../in.csv` included) | refused |
//!
//! Missing parent folders are created (as `mkdir -p` does) and removed
//! again if the run fails or is interrupted while they are still empty.
//!
//! The temporary files and created folders of a run are registered here,
//! so that a signal handler can remove them ([`clean_up`]) before the
//! process exits: an interrupted run leaves nothing behind.

use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};
use tempfile::TempPath;

/// Why an output could not be written: refused before anything was
/// written (bad usage, exit code 2), or a failed write (exit code 1).
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The path cannot be an output (a directory, an input, …).
    #[error("{}", crate::error::escaped(&format!("{}: {why}", path.display())))]
    Refused {
        /// The path as given.
        path: PathBuf,
        /// Why.
        why: String,
    },
    /// Creating, writing or renaming failed.
    #[error("{}", crate::error::escaped(&format!("{}: {error}", path.display())))]
    Io {
        /// The path as given.
        path: PathBuf,
        /// The system's error.
        error: io::Error,
    },
}

impl OutputError {
    fn refused(path: &Path, why: impl Into<String>) -> Self {
        OutputError::Refused {
            path: path.to_owned(),
            why: why.into(),
        }
    }

    /// A failed write of `path` (`-`: named "standard output").
    pub fn io(path: &Path, error: io::Error) -> Self {
        OutputError::Io {
            path: if is_stdout(path) {
                PathBuf::from("standard output")
            } else {
                path.to_owned()
            },
            error,
        }
    }

    /// Whether this is a closed pipe (the reader went away): not an error.
    pub fn is_broken_pipe(&self) -> bool {
        matches!(self, OutputError::Io { error, .. } if error.kind() == io::ErrorKind::BrokenPipe)
    }

    /// Whether the output refused what it was given to write (a time its
    /// format cannot hold): the input's fault, not the disk's.
    pub fn is_refused_input(&self) -> bool {
        matches!(self, OutputError::Io { error, .. } if error.kind() == io::ErrorKind::InvalidInput)
    }
}

/// What a file's identity is: device and inode (Unix), or the canonical
/// path elsewhere.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Identity {
    #[cfg(unix)]
    dev_ino: (u64, u64),
    #[cfg(not(unix))]
    path: PathBuf,
}

/// The identity of the file `path` names, following links; `None` if it
/// does not exist or is not a regular file (devices and FIFOs are written
/// into, never overwritten, so they cannot be destroyed).
fn regular_identity(path: &Path) -> Option<Identity> {
    let meta = std::fs::metadata(path).ok()?;
    if !meta.is_file() {
        return None;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        Some(Identity {
            dev_ino: (meta.dev(), meta.ino()),
        })
    }
    #[cfg(not(unix))]
    {
        Some(Identity {
            path: path.canonicalize().ok()?,
        })
    }
}

/// The identity of the regular file standard output is, if it is one
/// (`> file`, `1<> file`, `>> file`).
fn stdout_identity() -> Option<Identity> {
    #[cfg(unix)]
    {
        use std::os::fd::AsFd;
        use std::os::unix::fs::MetadataExt;
        let fd = io::stdout().as_fd().try_clone_to_owned().ok()?;
        let meta = File::from(fd).metadata().ok()?;
        meta.is_file().then(|| Identity {
            dev_ino: (meta.dev(), meta.ino()),
        })
    }
    #[cfg(not(unix))]
    {
        None
    }
}

/// Refuses a run whose standard output is one of its inputs (`>> in.csv`,
/// `1<> in.csv`): what it prints would overwrite what it reads.
pub fn check_stdout() -> Result<(), OutputError> {
    let Some(id) = stdout_identity() else {
        return Ok(());
    };
    let r = registry();
    match r.inputs.iter().find(|(i, _)| *i == id) {
        Some((_, input)) => Err(OutputError::refused(
            input,
            "is this run's standard output too: what it prints would overwrite what it reads",
        )),
        None => Ok(()),
    }
}

/// What the process has made and not yet committed, and what it reads.
#[derive(Default)]
pub(crate) struct Registry {
    /// Temporary files not yet renamed.
    pub(crate) temps: Vec<PathBuf>,
    /// Folders created for outputs, outermost first.
    dirs: Vec<PathBuf>,
    /// The inputs of the run.
    inputs: Vec<(Identity, PathBuf)>,
}

impl Registry {
    /// The declared input that `path` is (links followed), if any.
    pub(crate) fn input_at(&self, path: &Path) -> Option<&Path> {
        let id = regular_identity(path)?;
        self.inputs
            .iter()
            .find(|(i, _)| *i == id)
            .map(|(_, p)| p.as_path())
    }
}

static REGISTRY: Mutex<Registry> = Mutex::new(Registry {
    temps: Vec::new(),
    dirs: Vec::new(),
    inputs: Vec::new(),
});

pub(crate) fn registry() -> MutexGuard<'static, Registry> {
    // A panic elsewhere must not stop the clean-up.
    REGISTRY.lock().unwrap_or_else(|e| e.into_inner())
}

/// Declares the run's input files: no output may be one of them. Paths
/// that do not exist (yet) are skipped; reading them will fail on its own.
pub fn declare_inputs<'a>(paths: impl IntoIterator<Item = &'a Path>) {
    let mut r = registry();
    for p in paths {
        if let Some(id) = regular_identity(p) {
            r.inputs.push((id, p.to_owned()));
        }
    }
}

/// Removes every temporary file not yet committed and every created folder
/// left empty. After a failed run.
pub fn clean_up() {
    clean(&mut registry());
}

/// For a signal handler: [`clean_up`], then the process exits with `code`
/// while still holding the registry, so that no thread makes another
/// temporary file in between (and a commit under way ends first).
pub fn clean_up_and_exit(code: i32) -> ! {
    let mut r = registry();
    clean(&mut r);
    std::process::exit(code)
}

fn clean(r: &mut Registry) {
    for t in r.temps.drain(..) {
        let _ = std::fs::remove_file(t);
    }
    // Innermost first; a folder that now holds something stays.
    for d in r.dirs.drain(..).rev() {
        let _ = std::fs::remove_dir(d);
    }
}

/// How an output path will be written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Kind {
    /// `-`: standard output.
    Stdout,
    /// A regular file or nothing yet: temporary file beside `target` (links
    /// resolved), renamed over it.
    Replace {
        /// The file that will be replaced or created.
        target: PathBuf,
    },
    /// A character device or FIFO: opened and written into.
    Into,
}

/// Whether `path` means standard output.
pub fn is_stdout(path: &Path) -> bool {
    path.as_os_str() == "-"
}

/// Where `path` will lead once its missing folders exist: its deepest
/// existing ancestor resolved (links followed), the rest normalised by
/// name (`new/../in.csv` is `in.csv` once `new` is made: no link can hide
/// in a folder that does not exist yet).
fn resolve(path: &Path) -> PathBuf {
    use std::path::Component;
    let absolute = if path.is_absolute() {
        path.to_owned()
    } else {
        Path::new(".").join(path)
    };
    let mut rest: Vec<Component<'_>> = Vec::new();
    let mut base = absolute.as_path();
    let mut prefix = loop {
        if let Ok(c) = base.canonicalize() {
            break c;
        }
        let mut comps = base.components();
        match comps.next_back() {
            Some(last) => {
                rest.push(last);
                base = comps.as_path();
            }
            None => break PathBuf::from("/"),
        }
    };
    for c in rest.into_iter().rev() {
        match c {
            Component::ParentDir => {
                prefix.pop();
            }
            Component::CurDir => {}
            other => prefix.push(other.as_os_str()),
        }
    }
    prefix
}

/// How `path` would be written, or why it cannot be an output file.
/// Checks it against the declared inputs.
pub fn classify(path: &Path) -> Result<Kind, OutputError> {
    if is_stdout(path) {
        return Ok(Kind::Stdout);
    }
    if path.as_os_str().is_empty() {
        return Err(OutputError::refused(
            path,
            "an empty path is not a file name",
        ));
    }
    if path.as_os_str().as_encoded_bytes().ends_with(b"/") {
        return Err(OutputError::refused(
            path,
            "ends with '/', which names a folder: expected a file name",
        ));
    }
    let link = std::fs::symlink_metadata(path);
    if link.is_ok_and(|m| m.file_type().is_symlink()) && std::fs::metadata(path).is_err() {
        return Err(OutputError::refused(
            path,
            "is a symbolic link to nothing: remove it or name another output",
        ));
    }
    // Everything below is about where the path leads.
    let target = resolve(path);
    if let Some((_, input)) = {
        let id = regular_identity(&target);
        let r = registry();
        id.and_then(|id| r.inputs.iter().find(|(i, _)| *i == id).cloned())
    } {
        let same = if input == path {
            String::new()
        } else {
            format!(" ({})", input.display())
        };
        return Err(OutputError::refused(
            path,
            format!(
                "is one of this run's inputs{same}: it would be overwritten; choose another output"
            ),
        ));
    }
    let meta = match std::fs::metadata(&target) {
        Ok(m) => m,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Kind::Replace { target }),
        Err(e) if e.kind() == io::ErrorKind::NotADirectory => {
            let file = path
                .ancestors()
                .skip(1)
                .find(|a| a.is_file())
                .unwrap_or(path);
            return Err(OutputError::refused(
                path,
                format!("{} is a file, not a folder", file.display()),
            ));
        }
        Err(e) => return Err(OutputError::io(path, e)),
    };
    let ft = meta.file_type();
    if ft.is_file() {
        return Ok(Kind::Replace { target });
    }
    if ft.is_dir() {
        return Err(OutputError::refused(
            path,
            "is a folder, expected a file name",
        ));
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if ft.is_char_device() || ft.is_fifo() {
            return Ok(Kind::Into);
        }
        if ft.is_block_device() {
            return Err(OutputError::refused(
                path,
                "is a block device (a disk): the tool writes files, not disks",
            ));
        }
    }
    Err(OutputError::refused(
        path,
        "is neither a file, a character device nor a FIFO",
    ))
}

/// What makes two planned outputs the same.
#[derive(PartialEq)]
enum Key {
    Stdout,
    File(Identity),
    New(PathBuf),
}

/// Checks a run's planned output files before any work starts: each can be
/// written (see [`classify`]), none is an input, no two are the same file,
/// and at most one is standard output.
pub fn check_planned<'a>(outputs: impl IntoIterator<Item = &'a Path>) -> Result<(), OutputError> {
    let mut seen: Vec<(Key, &Path)> = Vec::new();
    for path in outputs {
        let kind = classify(path)?;
        let key = match kind {
            Kind::Stdout => Key::Stdout,
            // An existing file by its identity (hard links meet), a new
            // one by where it will be.
            Kind::Replace { target } => match regular_identity(&target) {
                Some(id) => Key::File(id),
                None => Key::New(target),
            },
            // Two outputs into /dev/null are fine.
            Kind::Into => continue,
        };
        if let Some((_, first)) = seen.iter().find(|(k, _)| *k == key) {
            let why = if key == Key::Stdout {
                format!(
                    "standard output is already taken by another output ({}); name a file for one of them",
                    first.display()
                )
            } else {
                format!(
                    "is also the output {}: name two different files",
                    first.display()
                )
            };
            return Err(OutputError::refused(path, why));
        }
        seen.push((key, path));
    }
    Ok(())
}

/// Whether `dir` can be an output folder: one already, or a name for a new
/// one. A file, a link to nothing or `-` (standard output cannot hold
/// several files) is refused.
pub fn check_dir(dir: &Path) -> Result<(), OutputError> {
    if is_stdout(dir) {
        return Err(OutputError::refused(
            dir,
            "names a folder here: standard output cannot hold several files",
        ));
    }
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => Ok(()),
        Ok(m) if m.is_file() => Err(OutputError::refused(
            dir,
            "is a file, expected a folder (or a name for a new one)",
        )),
        Ok(_) => Err(OutputError::refused(
            dir,
            "is a device or a FIFO, expected a folder (or a name for a new one)",
        )),
        // A link to nothing (not a folder another run just made).
        Err(_)
            if std::fs::symlink_metadata(dir).is_ok_and(|m| m.file_type().is_symlink())
                && std::fs::metadata(dir).is_err() =>
        {
            Err(OutputError::refused(
                dir,
                "is a symbolic link to nothing, expected a folder",
            ))
        }
        Err(_) if dir.is_dir() => Ok(()),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(e) if e.kind() == io::ErrorKind::NotADirectory => Err(OutputError::refused(
            dir,
            "lies inside a file, not a folder",
        )),
        Err(e) => Err(OutputError::io(dir, e)),
    }
}

/// Makes sure `dir` is a folder, creating it and any missing parent
/// (registered, so that a failed run removes them while empty); refuses
/// what [`check_dir`] refuses.
pub fn prepare_dir(dir: &Path) -> Result<(), OutputError> {
    check_dir(dir)?;
    if dir.is_dir() {
        return Ok(());
    }
    if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        prepare_dir(parent)?;
    }
    let mut r = registry();
    match std::fs::create_dir(dir) {
        Ok(()) => {
            r.dirs.push(dir.to_owned());
            Ok(())
        }
        Err(e) if e.kind() == io::ErrorKind::AlreadyExists && dir.is_dir() => Ok(()),
        Err(e) => Err(OutputError::io(dir, e)),
    }
}

/// The folder a file will be written in ("." for a bare name).
fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// An output being written: standard output, a temporary file to be
/// renamed, or a device or FIFO written into. Dropped without
/// [`Output::commit`], a temporary file is removed and the target is
/// untouched.
pub struct Output {
    /// The path as the user gave it, for messages.
    path: PathBuf,
    inner: Inner,
}

enum Inner {
    Stdout(BufWriter<io::Stdout>),
    Temp {
        writer: BufWriter<File>,
        tmp: Option<TempPath>,
        target: PathBuf,
    },
    Into(BufWriter<File>),
}

impl Output {
    /// Starts writing `path` (`-` for standard output) by the module's rule.
    pub fn create(path: &Path) -> Result<Self, OutputError> {
        let inner = match classify(path)? {
            Kind::Stdout => Inner::Stdout(BufWriter::with_capacity(1 << 16, io::stdout())),
            Kind::Into => {
                let file = OpenOptions::new()
                    .write(true)
                    .open(path)
                    .map_err(|e| OutputError::io(path, e))?;
                Inner::Into(BufWriter::with_capacity(1 << 16, file))
            }
            Kind::Replace { target } => {
                let dir = folder_of(&target);
                match std::fs::metadata(dir) {
                    Ok(m) if !m.is_dir() => {
                        return Err(OutputError::refused(
                            path,
                            format!("{} is a file, not a folder", dir.display()),
                        ));
                    }
                    Ok(_) => {}
                    Err(_) => prepare_dir(dir)?,
                }
                let (file, tmp) = temp_beside(&target).map_err(|e| OutputError::io(path, e))?;
                Inner::Temp {
                    writer: BufWriter::with_capacity(1 << 16, file),
                    tmp: Some(tmp),
                    target,
                }
            }
        };
        Ok(Self {
            path: path.to_owned(),
            inner,
        })
    }

    /// Starts writing `path` as [`Output::create`] does, for a format that
    /// goes back to patch its start (a ROS 1 bag's header): standard
    /// output, a FIFO and a device that cannot seek are refused before
    /// anything is written (`what` names the format in the message).
    pub fn create_seekable(path: &Path, what: &str) -> Result<Self, OutputError> {
        let refuse = |why: &str| {
            OutputError::refused(
                path,
                format!(
                    "{why}: {what} is finished by going back to its start, so it needs a regular file"
                ),
            )
        };
        match classify(path)? {
            Kind::Stdout => return Err(refuse("is standard output")),
            Kind::Into => {
                #[cfg(unix)]
                {
                    use std::os::unix::fs::FileTypeExt;
                    if std::fs::metadata(path).is_ok_and(|m| m.file_type().is_fifo()) {
                        return Err(refuse("is a FIFO"));
                    }
                }
            }
            Kind::Replace { .. } => {}
        }
        let mut out = Self::create(path)?;
        if out.stream_position().is_err() {
            return Err(refuse("cannot seek"));
        }
        Ok(out)
    }

    /// A temporary file beside `target` (whose folder exists), for a
    /// member of a [`crate::output::FileSet`]: no link is followed, the set
    /// renames it.
    pub(crate) fn temp_for(target: &Path) -> Result<Self, OutputError> {
        let (file, tmp) = temp_beside(target).map_err(|e| OutputError::io(target, e))?;
        Ok(Self {
            path: target.to_owned(),
            inner: Inner::Temp {
                writer: BufWriter::with_capacity(1 << 16, file),
                tmp: Some(tmp),
                target: target.to_owned(),
            },
        })
    }

    /// Flushes a temporary file and hands it over, not yet renamed (still
    /// registered for [`clean_up`]); `None` for standard output or a device.
    pub(crate) fn into_temp(mut self) -> Result<Option<TempPath>, OutputError> {
        let path = self.path.clone();
        self.writer()
            .flush()
            .map_err(|e| OutputError::io(&path, e))?;
        Ok(match &mut self.inner {
            Inner::Temp { tmp, .. } => tmp.take(),
            _ => None,
        })
    }

    /// The path as given.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether this is standard output.
    pub fn is_stdout(&self) -> bool {
        matches!(self.inner, Inner::Stdout(_))
    }

    /// Flushes, and renames a temporary file over its target. (No fsync:
    /// the promise is that a failed or killed run leaves no half file, not
    /// durability across a power cut; syncing doubled the time of a large
    /// output.)
    pub fn commit(mut self) -> Result<(), OutputError> {
        let path = self.path.clone();
        let failed = |e| OutputError::io(&path, e);
        self.writer().flush().map_err(failed)?;
        if let Inner::Temp { tmp, target, .. } = &mut self.inner {
            let tmp = tmp.take().expect("committed once");
            let mut r = registry();
            let name = tmp.to_path_buf();
            tmp.persist(&*target).map_err(|e| failed(e.error))?;
            r.temps.retain(|t| *t != name);
        }
        Ok(())
    }

    /// Where the bytes go.
    fn writer(&mut self) -> &mut dyn Write {
        match &mut self.inner {
            Inner::Stdout(w) => w,
            Inner::Temp { writer, .. } => writer,
            Inner::Into(w) => w,
        }
    }
}

impl Drop for Output {
    fn drop(&mut self) {
        if let Inner::Temp { tmp: Some(tmp), .. } = &self.inner {
            let name = tmp.to_path_buf();
            registry().temps.retain(|t| *t != name);
        }
        // The TempPath removes the file itself.
    }
}

impl Write for Output {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.writer().write(buf)
    }
    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.writer().write_all(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.writer().flush()
    }
}

impl Seek for Output {
    /// Flushes and moves in a file or device; standard output cannot.
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        match &mut self.inner {
            Inner::Temp { writer, .. } | Inner::Into(writer) => writer.seek(pos),
            Inner::Stdout(_) => Err(io::Error::new(
                io::ErrorKind::Unsupported,
                "standard output cannot seek",
            )),
        }
    }
}

/// A temporary file in `target`'s folder, named after it
/// (`.NAME.duckiebot-XXXXXX.part`, so that one found after a power cut says
/// what it was), registered for [`clean_up`]: an ordinary file
/// (rw-r--r--), or with the permissions of the file it will replace.
fn temp_beside(target: &Path) -> io::Result<(File, TempPath)> {
    let name = target
        .file_name()
        .map_or_else(|| "output".into(), |n| n.to_string_lossy().into_owned());
    // A file name may have 255 bytes: the temporary one adds 25, so a long
    // name is cut (at a character) to leave room.
    let mut cut = name.len().min(200);
    while !name.is_char_boundary(cut) {
        cut -= 1;
    }
    let prefix = format!(".{}.duckiebot-", &name[..cut]);
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".part").rand_bytes(6);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(target).map_or(0o644, |m| m.permissions().mode() & 0o7777);
        builder.permissions(std::fs::Permissions::from_mode(mode));
    }
    // Created and registered under the lock, so that a signal handler
    // running clean_up never misses one.
    let mut r = registry();
    let (file, tmp) = builder.tempfile_in(folder_of(target))?.into_parts();
    r.temps.push(tmp.to_path_buf());
    Ok((file, tmp))
}

/// Writes `contents` to `path` by the module's rule.
pub fn write_file(path: &Path, contents: &[u8]) -> Result<(), OutputError> {
    let mut out = Output::create(path)?;
    out.write_all(contents)
        .map_err(|e| OutputError::io(path, e))?;
    out.commit()
}

/// A thread that takes blocks of `T` from a bounded channel and ends with
/// an `R` or the first error: what [`BackgroundWriter`] and the pose
/// writer (`poseout`, which imports this one) hand their work to. Dropped unfinished,
/// it waits for the thread.
pub(crate) struct Worker<T: Send + 'static, R: Send + 'static> {
    tx: Option<std::sync::mpsc::SyncSender<T>>,
    handle: Option<std::thread::JoinHandle<io::Result<R>>>,
}

impl<T: Send + 'static, R: Send + 'static> Worker<T, R> {
    /// Starts `work` on the blocks sent, at most `depth` of them waiting.
    pub(crate) fn spawn(
        depth: usize,
        work: impl FnOnce(std::sync::mpsc::Receiver<T>) -> io::Result<R> + Send + 'static,
    ) -> Self {
        let (tx, rx) = std::sync::mpsc::sync_channel::<T>(depth);
        Self {
            tx: Some(tx),
            handle: Some(std::thread::spawn(move || work(rx))),
        }
    }

    /// Hands `block` over; if the thread has stopped, its error.
    pub(crate) fn send(&mut self, block: T) -> io::Result<()> {
        match self.tx.as_ref().map(|tx| tx.send(block)) {
            Some(Ok(())) => Ok(()),
            // The thread stopped: it failed; report its error.
            _ => Err(self
                .finish()
                .err()
                .unwrap_or_else(|| io::Error::other("the writer thread stopped"))),
        }
    }

    /// Ends the channel and waits for the thread's result.
    pub(crate) fn finish(&mut self) -> io::Result<R> {
        drop(self.tx.take());
        match self.handle.take().map(|h| h.join()) {
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(io::Error::other("the writer thread panicked")),
            None => Err(io::Error::other("the writer was already finished")),
        }
    }
}

impl<T: Send + 'static, R: Send + 'static> Drop for Worker<T, R> {
    fn drop(&mut self) {
        if self.handle.is_some() {
            let _ = self.finish();
        }
    }
}

/// A writer that hands its bytes to a thread of its own, so that the
/// system's write calls overlap the work that produces the bytes (the
/// machine has two cores; the odometry job uses one). Each `write` is one
/// message: give it large blocks ([`crate::CsvOut`] writes 64 KiB at a time).
/// At most eight blocks wait, so memory stays bounded.
pub struct BackgroundWriter<W: Write + Send + 'static>(Worker<Vec<u8>, W>);

impl<W: Write + Send + 'static> BackgroundWriter<W> {
    /// Starts the thread that writes into `inner`.
    pub fn new(mut inner: W) -> Self {
        Self(Worker::spawn(
            8,
            move |rx: std::sync::mpsc::Receiver<Vec<u8>>| {
                for block in rx {
                    inner.write_all(&block)?;
                }
                inner.flush()?;
                Ok(inner)
            },
        ))
    }

    /// Waits for every byte to be written; returns the inner writer or the
    /// first write error.
    pub fn finish(mut self) -> io::Result<W> {
        self.0.finish()
    }
}

impl<W: Write + Send + 'static> Write for BackgroundWriter<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.0.send(buf.to_vec())?;
        Ok(buf.len())
    }

    /// Does not wait for the thread (see [`BackgroundWriter::finish`]).
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}
