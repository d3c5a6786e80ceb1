//! A folder of outputs written as one set (`logs export`, `report`,
//! `simulate`, `demo`): all of it, or nothing.
//!
//! Every member is written under a temporary name beside its place first.
//! Only when all are complete does [`FileSet::commit`], holding a lock on
//! the folder (so that two runs into one folder commit one after the
//! other), rename them into place, and remove what an earlier run of the
//! tool wrote there that this run has nothing for.
//!
//! What the tool wrote is recorded in the folder, in `.duckiebot-files.json`:
//! each file's name with its inode, size and modification time. A file is
//! the tool's to replace or remove only while the record names it and it is
//! still the same file; anything else in the folder — a user's own
//! `truth.csv`, a file the tool wrote and someone changed since, a link, a
//! device — is never replaced nor removed. A name the set would write that
//! is taken by such a file refuses the run before anything is written.
//!
//! Each file is recorded with the kind of set that wrote it (`export`,
//! `report`, …): a set replaces an earlier one of its own kind, and leaves
//! another command's files in the folder (a report written into a
//! simulation's folder does not remove the simulation's files).
//!
//! Before the renames, the record is rewritten to name both the old and
//! the new files, so that a run killed halfway through them (SIGKILL: a
//! signal the tool handles waits for the renames) leaves a folder the next
//! run can still replace. (Nothing is synced to the disk: a power cut may
//! leave a renamed file empty, which the next run then refuses to replace,
//! as the record does not name it so.)

use crate::output::{OutputError, prepare_dir, registry};
use crate::{CsvOut, Output};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, Write};
use std::path::{Component, Path, PathBuf};
use tempfile::TempPath;

/// The record's name, in the folder.
pub const RECORD: &str = ".duckiebot-files.json";

/// The largest record read: 4 MiB (a set of ten thousand files).
const MAX_RECORD: u64 = 4 << 20;

/// What makes a file the one the tool wrote: it has not been replaced
/// (inode), nor written since (size, modification time).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
struct FileId {
    #[serde(default)]
    ino: u64,
    size: u64,
    mtime_ns: u64,
}

impl FileId {
    fn of(meta: &std::fs::Metadata) -> Self {
        #[cfg(unix)]
        let ino = std::os::unix::fs::MetadataExt::ino(meta);
        #[cfg(not(unix))]
        let ino = 0;
        let mtime_ns = meta
            .modified()
            .ok()
            .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
            .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
        FileId {
            ino,
            size: meta.len(),
            mtime_ns,
        }
    }
}

/// One file of the record: which kind of set wrote it, and what it may be
/// (one identity, or two while a commit is under way).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct Entry {
    by: String,
    ids: Vec<FileId>,
}

/// The folder's record of what the tool wrote there.
#[derive(Debug, Default, Serialize, Deserialize)]
struct Record {
    written_by: String,
    /// Each file, by its name relative to the folder.
    files: BTreeMap<String, Entry>,
    /// Sub-folders the tool made, removed once empty and not needed.
    #[serde(default)]
    folders: Vec<String>,
}

impl Record {
    /// The record of `dir`: empty if there is none; an unreadable one is
    /// refused (nothing in the folder could be told the tool's).
    fn read(dir: &Path) -> Result<Self, OutputError> {
        let path = dir.join(RECORD);
        let refuse = |why: String| OutputError::Refused {
            path: path.clone(),
            why,
        };
        match std::fs::symlink_metadata(&path) {
            Ok(m) if !m.is_file() => {
                return Err(refuse(
                    "is not a regular file: it cannot be the folder's record of what this tool wrote; remove it, or choose another folder".into(),
                ));
            }
            Ok(m) if m.len() > MAX_RECORD => {
                return Err(refuse(format!(
                    "has {} bytes, more than a record of this tool's ({MAX_RECORD} at most); remove it, or choose another folder",
                    m.len()
                )));
            }
            _ => {}
        }
        match std::fs::read(&path) {
            Ok(bytes) => serde_json::from_slice(&bytes)
                .map(|mut r: Record| {
                    r.files.retain(|name, _| plain(name));
                    r.folders.retain(|name| plain(name));
                    r
                })
                .map_err(|e| OutputError::Refused {
                path: path.clone(),
                why: format!(
                    "is not a record this tool can read ({e}): which files in the folder it wrote cannot be told; remove the record, or choose another folder"
                ),
            }),
            Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(Record::default()),
            Err(e) => Err(OutputError::io(&path, e)),
        }
    }

    /// Writes the record under a temporary name beside its place, to be
    /// renamed there (no registration: the caller holds the registry).
    fn stage(&self, dir: &Path) -> Result<tempfile::NamedTempFile, OutputError> {
        let path = dir.join(RECORD);
        let failed = |e| OutputError::io(&path, e);
        let mut builder = tempfile::Builder::new();
        builder.prefix(".duckiebot-files.").suffix(".part");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            builder.permissions(std::fs::Permissions::from_mode(0o644));
        }
        let mut tmp = builder.tempfile_in(dir).map_err(failed)?;
        let mut json = serde_json::to_vec_pretty(self).expect("a record serialises");
        json.push(b'\n');
        tmp.write_all(&json).map_err(failed)?;
        Ok(tmp)
    }

    /// Whether `path` (the file named `name`) is one the record says the
    /// tool wrote, unchanged since.
    fn owns(&self, name: &str, meta: &std::fs::Metadata) -> bool {
        meta.is_file()
            && self
                .files
                .get(name)
                .is_some_and(|e| e.ids.contains(&FileId::of(meta)))
    }
}

/// Whether `name` is a plain relative path inside the folder (no `..`, no
/// root, not the record): what a member may be called, and all a record
/// may name (a record edited to name `../x` cannot reach outside).
fn plain(name: &str) -> bool {
    // In its one spelling too: `a//b`, `a/./b` or `a/b/` name the file
    // `a/b` does, and two names of one file would have a set remove what
    // it just wrote.
    let parts: Vec<&str> = name.split('/').collect();
    !name.is_empty()
        && parts
            .iter()
            .all(|p| !p.is_empty() && *p != "." && *p != "..")
        && Path::new(name)
            .components()
            .all(|c| matches!(c, Component::Normal(_)))
        && Path::new(name).file_name().is_some_and(|n| n != RECORD)
}

/// The sub-folders on the way to `name` (`a/b/c.csv`: `a/b`, `a`).
fn folders(name: &str) -> impl Iterator<Item = &Path> {
    Path::new(name)
        .ancestors()
        .skip(1)
        .filter(|a| !a.as_os_str().is_empty())
}

/// The first of the [`folders`] on the way from `dir` to its `name` that
/// is not a folder there (a link, which would lead out of it; a file).
fn not_folder<'a>(dir: &Path, name: &'a str) -> Option<&'a Path> {
    folders(name).find(|a| std::fs::symlink_metadata(dir.join(a)).is_ok_and(|m| !m.is_dir()))
}

/// Whether every folder on the way from `dir` to its `name` is a folder
/// there.
fn inside(dir: &Path, name: &str) -> bool {
    folders(name).all(|a| std::fs::symlink_metadata(dir.join(a)).is_ok_and(|m| m.is_dir()))
}

/// A name beside `target` to move it to (an empty file made to hold the
/// name; renaming over it replaces it), removed when dropped.
fn aside(target: &Path) -> io::Result<TempPath> {
    let name = target
        .file_name()
        .map_or_else(|| "file".into(), |n| n.to_string_lossy().into_owned());
    let mut cut = name.len().min(200);
    while !name.is_char_boundary(cut) {
        cut -= 1;
    }
    let folder = target.parent().unwrap_or(Path::new("."));
    Ok(tempfile::Builder::new()
        .prefix(&format!(".{}.duckiebot-old-", &name[..cut]))
        .suffix(".part")
        .tempfile_in(folder)?
        .into_temp_path())
}

/// A step of a commit, undone (in reverse) if a later one fails.
enum Step {
    /// A file moved aside to `.1` (restored over `.0`).
    Aside(PathBuf, TempPath),
    /// A member put in place (removed).
    Placed(PathBuf),
}

/// A member written out, waiting for the commit.
struct Staged {
    name: String,
    tmp: TempPath,
}

/// A set of files for one folder: plan it ([`FileSet::new`]), write each
/// member ([`FileSet::create`] and [`FileSet::stage`], or [`FileSet::add`],
/// [`FileSet::csv`]), then [`FileSet::commit`]. Dropped uncommitted, it
/// leaves the folder as it was.
pub struct FileSet {
    dir: PathBuf,
    /// What writes it (`report`, `export`, …): an earlier set of the same
    /// kind is what this one replaces; another kind's files stay.
    kind: String,
    staged: Vec<Staged>,
    /// Sub-folders the members are in, and those of them this set made.
    used: Vec<String>,
    made: Vec<String>,
    /// Every member started so far.
    created: BTreeMap<String, bool>,
    /// Whether the folder itself was made by this set, and whether the set
    /// was committed (else its folders go again, while empty).
    made_dir: bool,
    committed: bool,
}

/// What a commit did besides writing the set.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Committed {
    /// Files an earlier run wrote that this one has nothing for: removed.
    pub removed: Vec<PathBuf>,
    /// Files an earlier run wrote, changed since (or inputs of this run),
    /// that this one has nothing for: left as they are.
    pub kept: Vec<PathBuf>,
}

impl FileSet {
    /// Plans writing the files `names` (relative to `dir`, sub-folders
    /// allowed) into the folder `dir`, made if missing: refused before any
    /// work if `dir` cannot be a folder, or if a name is taken by a file the
    /// tool may not replace (see the module's rule) or by an input. More
    /// names may be created later; each is checked again at the commit.
    pub fn new<S: AsRef<str>>(
        dir: &Path,
        kind: &str,
        names: impl IntoIterator<Item = S>,
    ) -> Result<Self, OutputError> {
        crate::output::check_dir(dir)?;
        let set = FileSet {
            dir: dir.to_owned(),
            kind: kind.to_owned(),
            staged: Vec::new(),
            used: Vec::new(),
            made: Vec::new(),
            created: BTreeMap::new(),
            made_dir: false,
            committed: false,
        };
        let names: Vec<S> = names.into_iter().collect();
        set.checked(|set, record| {
            names
                .iter()
                .try_for_each(|n| set.check_name(n.as_ref(), record).map(|_| ()))
        })?;
        Ok(set)
    }

    /// `check(self, the folder's record)`, under a shared lock on the
    /// folder: a commit under way (which holds it exclusively) is seen
    /// whole or not at all. No folder yet: an empty record.
    fn checked<T>(
        &self,
        check: impl FnOnce(&Self, &Record) -> Result<T, OutputError>,
    ) -> Result<T, OutputError> {
        if !self.dir.is_dir() {
            return check(self, &Record::default());
        }
        let lock = File::open(&self.dir).map_err(|e| OutputError::io(&self.dir, e))?;
        lock.lock_shared()
            .map_err(|e| OutputError::io(&self.dir, e))?;
        check(self, &Record::read(&self.dir)?)
    }

    /// Refuses a name that is not a plain relative path, or whose place is
    /// taken by what the tool may not replace.
    fn check_name(&self, name: &str, record: &Record) -> Result<PathBuf, OutputError> {
        let path = self.dir.join(name);
        if !plain(name) {
            return Err(OutputError::Refused {
                path,
                why: "is not a plain name inside the folder".into(),
            });
        }
        if let Some(input) = registry().input_at(&path) {
            return Err(OutputError::Refused {
                path: path.clone(),
                why: format!(
                    "is one of this run's inputs ({}): it would be overwritten; choose another folder",
                    input.display()
                ),
            });
        }
        // A sub-folder on the way must be a folder, not a link out.
        if let Some(sub) = not_folder(&self.dir, name) {
            return Err(OutputError::Refused {
                path: self.dir.join(sub),
                why: "is not a folder (a link, a file): this run would write into it, so nothing was written; move it, or choose another folder".into(),
            });
        }
        match std::fs::symlink_metadata(&path) {
            Err(_) => Ok(path),
            Ok(meta) if record.owns(name, &meta) => Ok(path),
            Ok(meta) => {
                let what = if meta.is_file() {
                    format!(
                        "is not a file this tool wrote there (the folder's {RECORD} does not name it as it is now)"
                    )
                } else if meta.is_dir() {
                    "is a folder".into()
                } else if meta.file_type().is_symlink() {
                    "is a symbolic link".into()
                } else {
                    "is a device, FIFO or socket".into()
                };
                Err(OutputError::Refused {
                    path,
                    why: format!(
                        "{what}: this run would replace it, so nothing was written; move it, or choose another folder"
                    ),
                })
            }
        }
    }

    /// Starts writing the member `name`: an [`Output`] to fill and hand to
    /// [`FileSet::stage`]. Makes the folder (and a sub-folder) if need be.
    pub fn create(&mut self, name: &str) -> Result<Output, OutputError> {
        let path = self.checked(|set, record| set.check_name(name, record))?;
        if std::mem::replace(self.created.entry(name.to_owned()).or_default(), true) {
            return Err(OutputError::Refused {
                path,
                why: "is written twice in one set".into(),
            });
        }
        let subs: Vec<String> = folders(name)
            .map(|a| a.to_string_lossy().into_owned())
            .collect();
        let missing: Vec<String> = subs
            .iter()
            .filter(|a| !self.dir.join(a).is_dir())
            .cloned()
            .collect();
        self.made_dir |= !self.dir.is_dir();
        prepare_dir(path.parent().unwrap_or(&self.dir))?;
        for (list, names) in [(&mut self.used, subs), (&mut self.made, missing)] {
            for n in names {
                if !list.contains(&n) {
                    list.push(n);
                }
            }
        }
        Output::temp_for(&path)
    }

    /// Takes a member written out: it waits, complete, for the commit.
    pub fn stage(&mut self, out: Output) -> Result<(), OutputError> {
        let name = out
            .path()
            .strip_prefix(&self.dir)
            .expect("a member of this set")
            .to_string_lossy()
            .into_owned();
        match out.into_temp()? {
            Some(tmp) => {
                self.staged.push(Staged { name, tmp });
                Ok(())
            }
            None => unreachable!("a set's member is a temporary file"),
        }
    }

    /// Writes the member `name` with `contents`.
    pub fn add(&mut self, name: &str, contents: &[u8]) -> Result<(), OutputError> {
        let mut out = self.create(name)?;
        out.write_all(contents)
            .map_err(|e| OutputError::io(out.path(), e))?;
        self.stage(out)
    }

    /// Writes the member `name`: a CSV file headed `header`, its rows by
    /// `rows`.
    pub fn csv(
        &mut self,
        name: &str,
        header: &str,
        rows: impl FnOnce(&mut CsvOut<Output>) -> io::Result<()>,
    ) -> Result<(), OutputError> {
        let out = self.create(name)?;
        let path = out.path().to_owned();
        let failed = |e| OutputError::io(&path, e);
        let mut csv = CsvOut::new(out, header).map_err(failed)?;
        rows(&mut csv).map_err(failed)?;
        self.stage(csv.finish().map_err(failed)?)
    }

    /// Puts the set in place, under the folder's lock: every member
    /// renamed into place, then what an earlier run wrote that this one has
    /// nothing for removed. Refused, with the folder as it was, if a
    /// member's place has been taken meanwhile by what the tool may not
    /// replace.
    pub fn commit(mut self) -> Result<Committed, OutputError> {
        prepare_dir(&self.dir)?;
        let dir = self.dir.clone();
        let lock = File::open(&dir).map_err(|e| OutputError::io(&dir, e))?;
        lock.lock().map_err(|e| OutputError::io(&dir, e))?;
        let old = Record::read(&dir)?;
        for s in &self.staged {
            self.check_name(&s.name, &old)?;
        }
        let mut done = Committed::default();
        let mut stale = Vec::new();
        let mut new = Record {
            written_by: format!("duckiebot {}", env!("CARGO_PKG_VERSION")),
            ..Record::default()
        };
        for (name, entry) in old.files.iter().filter(|(n, _)| !self.has(n)) {
            // Another command's files are not this one's to replace: they
            // stay, and stay recorded.
            if entry.by != self.kind {
                new.files.insert(name.clone(), entry.clone());
                continue;
            }
            let path = dir.join(name);
            // Behind a link, a file is not the folder's: left alone.
            if !inside(&dir, name) {
                done.kept.push(path);
                continue;
            }
            match std::fs::symlink_metadata(&path) {
                Err(_) => {}
                Ok(meta) if old.owns(name, &meta) => {
                    if registry().input_at(&path).is_none() {
                        stale.push(path);
                    } else {
                        // An input of this run: kept, and still the tool's.
                        new.files.insert(name.clone(), entry.clone());
                        done.kept.push(path);
                    }
                }
                Ok(_) => done.kept.push(path),
            }
        }
        for s in &self.staged {
            let meta =
                std::fs::metadata(&s.tmp).map_err(|e| OutputError::io(&dir.join(&s.name), e))?;
            new.files.insert(
                s.name.clone(),
                Entry {
                    by: self.kind.clone(),
                    ids: vec![FileId::of(&meta)],
                },
            );
        }
        // The folders the tool made: now, or before and still in use (by
        // this set, or by files of another kind it kept).
        new.folders = self.made.clone();
        let holds = |f: &String| {
            self.used.contains(f)
                || new
                    .files
                    .keys()
                    .any(|n| folders(n).any(|a| a == Path::new(f)))
        };
        for f in old.folders.iter().filter(|f| holds(f)) {
            if !new.folders.contains(f) {
                new.folders.push(f.clone());
            }
        }
        // The journal: old and new alike are the tool's, until the end.
        let mut journal = Record {
            written_by: new.written_by.clone(),
            files: old.files.clone(),
            folders: old.folders.clone(),
        };
        for (name, e) in &new.files {
            let j = journal.files.entry(name.clone()).or_default();
            j.by = e.by.clone();
            for id in &e.ids {
                if !j.ids.contains(id) {
                    j.ids.push(*id);
                }
            }
        }
        for f in &new.folders {
            if !journal.folders.contains(f) {
                journal.folders.push(f.clone());
            }
        }
        // A signal waits for the commit (its handler needs the registry).
        let mut r = registry();
        // Both records are written out before anything moves: the last
        // step is a rename, which needs no room on the disk.
        let record = dir.join(RECORD);
        let (journal, last) = (journal.stage(&dir)?, new.stage(&dir)?);
        journal
            .persist(&record)
            .map_err(|e| OutputError::io(&record, e.error))?;
        let mut steps: Vec<Step> = Vec::new();
        let apply = |steps: &mut Vec<Step>| -> Result<(), OutputError> {
            let failed = |p: &Path| {
                let p = p.to_owned();
                move |e: io::Error| OutputError::io(&p, e)
            };
            for s in self.staged.drain(..) {
                let target = dir.join(&s.name);
                if std::fs::symlink_metadata(&target).is_ok() {
                    let old = aside(&target).map_err(failed(&target))?;
                    std::fs::rename(&target, &old).map_err(failed(&target))?;
                    steps.push(Step::Aside(target.clone(), old));
                }
                let name = s.tmp.to_path_buf();
                s.tmp
                    .persist(&target)
                    .map_err(|e| OutputError::io(&target, e.error))?;
                r.temps.retain(|t| *t != name);
                steps.push(Step::Placed(target));
            }
            for path in &stale {
                let old = aside(path).map_err(failed(path))?;
                std::fs::rename(path, &old).map_err(failed(path))?;
                steps.push(Step::Aside(path.clone(), old));
            }
            last.persist(&record)
                .map_err(|e| OutputError::io(&record, e.error))?;
            Ok(())
        };
        if let Err(e) = apply(&mut steps) {
            // Undone in reverse: the folder as it was (the journal stays,
            // naming the old files and the new).
            for step in steps.into_iter().rev() {
                match step {
                    Step::Placed(target) => {
                        let _ = std::fs::remove_file(target);
                    }
                    Step::Aside(target, old) => {
                        if std::fs::rename(&old, &target).is_err() {
                            // Never lost: left under its temporary name.
                            let _ = old.keep();
                        }
                    }
                }
            }
            return Err(e);
        }
        // Done: what was moved aside goes (its names drop).
        drop(steps);
        done.removed = stale;
        // Folders the tool made that nothing needs now, innermost first,
        // if empty and still folders of this one.
        let mut gone: Vec<&String> = old
            .folders
            .iter()
            .filter(|f| {
                !new.folders.contains(f)
                    && inside(&dir, f)
                    && std::fs::symlink_metadata(dir.join(f)).is_ok_and(|m| m.is_dir())
            })
            .collect();
        gone.sort_by_key(|f| std::cmp::Reverse(f.len()));
        for f in gone {
            let _ = std::fs::remove_dir(dir.join(f));
        }
        drop(r);
        self.committed = true;
        Ok(done)
    }

    fn has(&self, name: &str) -> bool {
        self.staged.iter().any(|s| s.name == name)
    }
}

impl Drop for FileSet {
    fn drop(&mut self) {
        // The temporary files remove themselves; forget them.
        let mut r = registry();
        for s in self.staged.drain(..) {
            let name = s.tmp.to_path_buf();
            r.temps.retain(|t| *t != name);
            drop(s);
        }
        drop(r);
        if self.committed {
            return;
        }
        // Uncommitted: the folders it made go again, innermost first, while
        // empty (the command's signal handler does the same; Python has
        // none).
        let mut made = self.made.clone();
        made.sort_by_key(|f| std::cmp::Reverse(f.len()));
        for f in made {
            let _ = std::fs::remove_dir(self.dir.join(f));
        }
        if self.made_dir {
            let _ = std::fs::remove_dir(&self.dir);
        }
    }
}
