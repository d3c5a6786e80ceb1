//! `FileSet` against a folder the fuzzer arranges: the input is a small
//! program over a fresh folder `work/` (files, links, sub-folders, the
//! record `.duckiebot-files.json` as any bytes or naming real files)
//! interleaved with sets planned, written and committed there, with names
//! from a small alphabet (`..`, `a/b`, `a//b`, links, the record, …).
//!
//! Beside `work/` lie a sentinel file and a folder `outside/`, and links
//! in `work/` point at them. Checked at every step of a set:
//! - nothing beside `work/` changes (the sentinel keeps its bytes);
//! - planning a set changes nothing; writing a member only adds its
//!   temporary file and folders; a set dropped uncommitted leaves none of
//!   its temporary files;
//! - a commit that succeeds leaves every member holding exactly its bytes
//!   and the record naming them as this kind's (and nothing the old
//!   record did not); every other file is as it was, except one the old
//!   record named as it was, written by a set of this kind (that one may
//!   go), and only folders are added;
//! - a commit that fails leaves every file as it was (the record aside),
//!   and only folders are added (the set's own folders may go again).
//!
//! `FOLDER_SET_TRACE=1` prints the folder and each operation.
//! `FOLDER_SET_ALLOW_ALIAS=1` skips the check that a set refuses two
//! members naming one file (`a/b` and `a//b`), to look past that finding.
#![no_main]
use duckiebot_io::FileSet;
use libfuzzer_sys::fuzz_target;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Component, Path, PathBuf};

const RECORD: &str = ".duckiebot-files.json";

/// The names the program and the sets use; `None` stands for the
/// sentinel's absolute path.
const NAMES: &[Option<&str>] = &[
    Some("a"),
    Some("b"),
    Some("c"),
    Some("a/b"),
    Some("a/c"),
    Some("a//b"),
    Some("a/./b"),
    Some("a/"),
    Some("b/a"),
    Some("d/e/f"),
    Some("a/b/c"),
    Some(".."),
    Some("../sentinel"),
    Some("."),
    Some(""),
    Some("./a"),
    Some(RECORD),
    Some("a/.duckiebot-files.json"),
    Some("l"),
    Some("l/x"),
    Some("m"),
    Some("m/f"),
    Some("m/../sentinel"),
    None,
];

/// Bytes read off the input, zeros past its end.
struct Input<'a>(&'a [u8]);

impl Input<'_> {
    fn u8(&mut self) -> u8 {
        match self.0.split_first() {
            Some((&b, rest)) => {
                self.0 = rest;
                b
            }
            None => 0,
        }
    }

    fn bytes(&mut self, max: usize) -> Vec<u8> {
        let n = (usize::from(self.u8()) % (max + 1)).min(self.0.len());
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        a.to_vec()
    }

    fn name(&mut self, sentinel: &Path) -> String {
        match NAMES[usize::from(self.u8()) % NAMES.len()] {
            Some(n) => n.to_owned(),
            None => sentinel.to_string_lossy().into_owned(),
        }
    }
}

/// What is at a path (links not followed).
#[derive(Debug, Clone, PartialEq)]
enum Entry {
    File { bytes: Vec<u8>, id: (u64, u64, u64) },
    Dir,
    Link(PathBuf),
    Other,
}

impl Entry {
    /// Equal but for the identity (a file renamed away and back).
    fn same(&self, other: &Entry) -> bool {
        match (self, other) {
            (Entry::File { bytes: a, .. }, Entry::File { bytes: b, .. }) => a == b,
            _ => self == other,
        }
    }
}

type Snapshot = BTreeMap<PathBuf, Entry>;

/// Everything under `root`, by path relative to it; `skip` (relative) not
/// entered.
fn snapshot(root: &Path, skip: Option<&Path>) -> Snapshot {
    fn walk(root: &Path, rel: &Path, skip: Option<&Path>, out: &mut Snapshot) {
        let Ok(entries) = std::fs::read_dir(root.join(rel)) else { return };
        for e in entries.flatten() {
            let rel = rel.join(e.file_name());
            if Some(rel.as_path()) == skip {
                continue;
            }
            let path = root.join(&rel);
            let Ok(meta) = std::fs::symlink_metadata(&path) else { continue };
            let entry = if meta.file_type().is_symlink() {
                Entry::Link(std::fs::read_link(&path).unwrap_or_default())
            } else if meta.is_dir() {
                walk(root, &rel, skip, out);
                Entry::Dir
            } else if meta.is_file() {
                Entry::File {
                    bytes: std::fs::read(&path).unwrap_or_default(),
                    id: file_id(&meta),
                }
            } else {
                Entry::Other
            };
            out.insert(rel, entry);
        }
    }
    let mut out = Snapshot::new();
    walk(root, Path::new(""), skip, &mut out);
    out
}

/// The set's own notion of a file's identity: inode, size, mtime in ns.
fn file_id(meta: &std::fs::Metadata) -> (u64, u64, u64) {
    use std::os::unix::fs::MetadataExt;
    let mtime = meta
        .modified()
        .ok()
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
    (meta.ino(), meta.len(), mtime)
}

/// A plain relative name (the set's rule), as the path it reaches.
fn plain(name: &str) -> Option<PathBuf> {
    let p = Path::new(name);
    (!name.is_empty()
        && p.components().all(|c| matches!(c, Component::Normal(_)))
        && p.file_name().is_some_and(|n| n != RECORD))
    .then(|| p.components().collect())
}

/// The kinds of set (`FileSet::new`'s `kind`): a set replaces only the
/// files of an earlier set of its own kind.
const KINDS: &[&str] = &["export", "report"];

/// A record's file: for each name reaching it (`a/b`, `a//b`), the kind
/// of set that wrote it and its identities.
type Recorded = Vec<(String, Vec<(u64, u64, u64)>)>;

/// What the record at `work` names: each file with the kind of set that
/// wrote it and its identities, and the folders (leniently: a superset of
/// what the set may read there).
fn record_of(work: &Path) -> (BTreeMap<PathBuf, Recorded>, BTreeSet<PathBuf>) {
    let mut files = BTreeMap::new();
    let mut folders = BTreeSet::new();
    let Ok(bytes) = std::fs::read(work.join(RECORD)) else {
        return (files, folders);
    };
    let Ok(v) = serde_json::from_slice::<serde_json::Value>(&bytes) else {
        return (files, folders);
    };
    if let Some(map) = v.get("files").and_then(|f| f.as_object()) {
        for (name, ids) in map {
            let Some(p) = plain(name) else { continue };
            let by = ids.get("by").and_then(|b| b.as_str()).unwrap_or_default().to_owned();
            let ids = ids.get("ids").and_then(|i| i.as_array()).into_iter().flatten().filter_map(|id| {
                let n = |k: &str| id.get(k).and_then(|x| x.as_u64());
                Some((n("ino").unwrap_or(0), n("size")?, n("mtime_ns")?))
            });
            files.entry(p).or_insert_with(Vec::new).push((by, ids.collect()));
        }
    }
    for f in v.get("folders").and_then(|f| f.as_array()).into_iter().flatten() {
        if let Some(p) = f.as_str().and_then(plain) {
            folders.insert(p);
        }
    }
    (files, folders)
}

/// The path of `name` in `work` for the program's own changes: a plain
/// name with no link or file on the way (so that the program itself never
/// reaches outside), its folders made.
fn own_path(work: &Path, name: &str) -> Option<PathBuf> {
    if name.is_empty() || !Path::new(name).components().all(|c| matches!(c, Component::Normal(_))) {
        return None;
    }
    // Normalised: no trailing `/` (through which `lstat` follows a link).
    let rel: PathBuf = Path::new(name).components().collect();
    let rel = rel.as_path();
    for a in rel.ancestors().skip(1).filter(|a| !a.as_os_str().is_empty()) {
        if let Ok(m) = std::fs::symlink_metadata(work.join(a))
            && !m.is_dir()
        {
            return None;
        }
    }
    let path = work.join(rel);
    std::fs::create_dir_all(path.parent()?).ok()?;
    Some(path)
}

/// Removes what is at `path` (a folder with its content, links not
/// followed).
fn remove(path: &Path) {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.is_dir() => {
            let _ = std::fs::remove_dir_all(path);
        }
        Ok(_) => {
            let _ = std::fs::remove_file(path);
        }
        Err(_) => {}
    }
}

/// Whether `FOLDER_SET_TRACE` is set.
fn tracing() -> bool {
    static TRACE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *TRACE.get_or_init(|| std::env::var_os("FOLDER_SET_TRACE").is_some())
}

struct World {
    root: PathBuf,
    work: PathBuf,
    sentinel: PathBuf,
    outside: Snapshot,
    allow_alias: bool,
}

impl World {
    fn check_outside(&self, when: &str) {
        let now = snapshot(&self.root, Some(Path::new("work")));
        assert!(
            now == self.outside,
            "{when}: something beside the folder changed:\nbefore {:?}\nafter  {:?}",
            self.outside,
            now
        );
        assert_eq!(std::fs::read(&self.sentinel).ok().as_deref(), Some(&b"sentinel"[..]));
    }
}

/// A set under way: its members so far, and the temporary files and the
/// folders its writes added.
struct Open {
    set: FileSet,
    kind: &'static str,
    members: Vec<(String, Vec<u8>)>,
    temps: BTreeSet<PathBuf>,
    dirs: BTreeSet<PathBuf>,
}

fn drop_set(w: &World, open: Open) {
    drop(open.set);
    let after = snapshot(&w.work, None);
    for t in &open.temps {
        assert!(!after.contains_key(t), "a set dropped uncommitted left {t:?}");
    }
    w.check_outside("after a set was dropped");
}

fn add(w: &World, open: &mut Open, name: &str, bytes: &[u8]) {
    let before = snapshot(&w.work, None);
    let alias = plain(name).and_then(|p| {
        open.members
            .iter()
            .find(|(m, _)| m != name && plain(m).as_ref() == Some(&p))
    });
    let result = open.set.add(name, bytes);
    if tracing() {
        eprintln!("add({name:?}, {bytes:?}): {result:?}");
    }
    let after = snapshot(&w.work, None);
    for (p, e) in &before {
        let now = after.get(p);
        assert!(
            now.is_some_and(|n| n.same(e)),
            "add({name:?}) changed {p:?}: {e:?} -> {now:?} ({result:?})"
        );
    }
    for (p, e) in &after {
        if !before.contains_key(p) {
            match e {
                Entry::Dir => {
                    open.dirs.insert(p.clone());
                }
                Entry::File { .. } => {
                    open.temps.insert(p.clone());
                }
                other => panic!("add({name:?}) made {p:?}: {other:?}"),
            }
        }
    }
    w.check_outside("after add");
    if result.is_ok() {
        if let Some((m, _)) = alias
            && !w.allow_alias
        {
            panic!("the set took {name:?} and {m:?}, one file under two names");
        }
        open.members.push((name.to_owned(), bytes.to_vec()));
    }
}

fn commit(w: &World, open: Open) {
    let before = snapshot(&w.work, None);
    let (old_files, old_folders) = record_of(&w.work);
    let result = open.set.commit();
    if tracing() {
        eprintln!("commit {:?}: {result:?}", open.members);
    }
    let after = snapshot(&w.work, None);
    w.check_outside("after commit");
    let record = Path::new(RECORD);
    // Each member's path and the bytes last given for it.
    let mut members: BTreeMap<PathBuf, &[u8]> = BTreeMap::new();
    for (name, bytes) in &open.members {
        members.insert(plain(name).expect("a member is a plain name"), bytes);
    }
    for t in &open.temps {
        assert!(!after.contains_key(t), "the commit ({result:?}) left the temporary {t:?}");
    }
    match &result {
        Ok(_) => {
            for (p, bytes) in &members {
                match after.get(p) {
                    Some(Entry::File { bytes: b, .. }) if b == bytes => {}
                    other => panic!(
                        "committed, but member {p:?} holds {other:?}, not {:?} (members {:?})",
                        String::from_utf8_lossy(bytes),
                        open.members
                    ),
                }
            }
            // The record names every member as this kind's, and nothing
            // else but what the old record named (another kind's files, an
            // input kept).
            let (files, _) = record_of(&w.work);
            for p in members.keys() {
                assert!(
                    files.get(p).is_some_and(|e| e.iter().any(|(by, _)| by == open.kind)),
                    "the record does not name member {p:?} as {}'s: {files:?}",
                    open.kind
                );
            }
            for p in files.keys() {
                assert!(
                    members.contains_key(p) || old_files.contains_key(p),
                    "the record names {p:?}, neither a member nor in the old record"
                );
            }
            for (p, e) in &before {
                if members.contains_key(p) || p == record || open.temps.contains(p) {
                    continue;
                }
                let now = after.get(p);
                if now.is_some_and(|n| n.same(e)) {
                    continue;
                }
                let owned = match e {
                    Entry::File { id, .. } => old_files
                        .get(p)
                        .is_some_and(|e| e.iter().any(|(by, ids)| by == open.kind && ids.contains(id))),
                    Entry::Dir => old_folders.contains(p),
                    _ => false,
                };
                assert!(
                    owned && now.is_none(),
                    "the commit changed {p:?}, which the record did not name as it was: {e:?} -> {now:?} (members {:?})",
                    open.members
                );
            }
        }
        Err(err) => {
            for (p, e) in &before {
                if p == record || open.temps.contains(p) {
                    continue;
                }
                // Uncommitted, the set removes the folders it made (empty).
                if open.dirs.contains(p) && !after.contains_key(p) {
                    continue;
                }
                let now = after.get(p);
                assert!(
                    now.is_some_and(|n| n.same(e)),
                    "a failed commit ({err}) changed {p:?}: {e:?} -> {now:?}"
                );
            }
        }
    }
    for (p, e) in &after {
        if !before.contains_key(p) && p != record && !members.contains_key(p) {
            assert!(
                matches!(e, Entry::Dir),
                "the commit ({result:?}) made {p:?}: {e:?}"
            );
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let base = if Path::new("/dev/shm").is_dir() {
        tempfile::tempdir_in("/dev/shm")
    } else {
        tempfile::tempdir()
    }
    .expect("temporary folder");
    let root = base.path().to_owned();
    let work = root.join("work");
    let sentinel = root.join("sentinel");
    std::fs::write(&sentinel, b"sentinel").unwrap();
    std::fs::create_dir(root.join("outside")).unwrap();
    std::fs::write(root.join("outside/f"), b"outside").unwrap();
    std::fs::create_dir(&work).unwrap();
    let targets: Vec<PathBuf> = vec![
        sentinel.clone(),
        root.clone(),
        root.join("outside"),
        "a".into(),
        "missing".into(),
        work.clone(),
        "../sentinel".into(),
        "../outside".into(),
    ];
    std::os::unix::fs::symlink(&sentinel, work.join("l")).unwrap();
    std::os::unix::fs::symlink(root.join("outside"), work.join("m")).unwrap();
    let w = World {
        outside: snapshot(&root, Some(Path::new("work"))),
        root,
        work,
        sentinel,
        allow_alias: std::env::var_os("FOLDER_SET_ALLOW_ALIAS").is_some(),
    };

    let mut input = Input(data);
    let mut open: Option<Open> = None;
    let trace = tracing();
    for _ in 0..48 {
        if input.0.is_empty() {
            break;
        }
        if trace {
            eprintln!("folder: {:?}", snapshot(&w.work, None).into_iter().collect::<Vec<_>>());
            eprintln!("op {} (then {:?})", input.0[0] % 10, &input.0[1..input.0.len().min(6)]);
        }
        match input.u8() % 10 {
            // A file of the program's own, over whatever is there (not a folder).
            0 => {
                let name = input.name(&w.sentinel);
                let bytes = input.bytes(8);
                if let Some(p) = own_path(&w.work, &name)
                    && !p.is_dir()
                {
                    remove(&p);
                    let _ = std::fs::write(&p, bytes);
                }
            }
            1 => {
                let name = input.name(&w.sentinel);
                if let Some(p) = own_path(&w.work, &name) {
                    remove(&p);
                }
            }
            2 => {
                let name = input.name(&w.sentinel);
                if let Some(p) = own_path(&w.work, &name) {
                    let _ = std::fs::create_dir(&p);
                }
            }
            3 => {
                let name = input.name(&w.sentinel);
                let target = &targets[usize::from(input.u8()) % targets.len()];
                if let Some(p) = own_path(&w.work, &name)
                    && !p.is_dir()
                {
                    remove(&p);
                    let _ = std::os::unix::fs::symlink(target, &p);
                }
            }
            // The record, as any bytes.
            4 => {
                let bytes = input.bytes(48);
                let p = w.work.join(RECORD);
                if !p.is_dir() {
                    remove(&p);
                    let _ = std::fs::write(&p, bytes);
                }
            }
            // The record naming files, with their identities as they are
            // (or made up), and folders.
            5 => {
                let mut files = serde_json::Map::new();
                for _ in 0..1 + input.u8() % 3 {
                    let name = input.name(&w.sentinel);
                    let how = input.u8();
                    let id = match std::fs::symlink_metadata(w.work.join(&name)) {
                        Ok(m) if how % 4 != 0 => file_id(&m),
                        _ => (u64::from(how), 1, 2),
                    };
                    let id = serde_json::json!({"ino": id.0, "size": id.1, "mtime_ns": id.2});
                    let by = KINDS[usize::from(how / 4) % KINDS.len()];
                    files.insert(name, serde_json::json!({"by": by, "ids": [id]}));
                }
                let folders: Vec<String> =
                    (0..input.u8() % 3).map(|_| input.name(&w.sentinel)).collect();
                let json = serde_json::json!({
                    "written_by": "fuzz",
                    "files": files,
                    "folders": folders,
                });
                let p = w.work.join(RECORD);
                if tracing() {
                    eprintln!("record: {json}");
                }
                if !p.is_dir() {
                    remove(&p);
                    let _ = std::fs::write(&p, serde_json::to_vec(&json).unwrap());
                }
            }
            // A new set (the one under way dropped).
            6 => {
                if let Some(o) = open.take() {
                    drop_set(&w, o);
                }
                let how = input.u8();
                let kind = KINDS[usize::from(how / 4) % KINDS.len()];
                let names: Vec<String> =
                    (0..how % 4).map(|_| input.name(&w.sentinel)).collect();
                let before = snapshot(&w.work, None);
                let set = FileSet::new(&w.work, kind, &names);
                if tracing() {
                    eprintln!("FileSet::new({kind}, {names:?}): {:?}", set.as_ref().map(|_| ()));
                }
                assert!(snapshot(&w.work, None) == before, "planning {names:?} changed the folder");
                w.check_outside("after FileSet::new");
                if let Ok(set) = set {
                    open = Some(Open {
                        set,
                        kind,
                        members: Vec::new(),
                        temps: BTreeSet::new(),
                        dirs: BTreeSet::new(),
                    });
                }
            }
            7 | 8 => {
                let name = input.name(&w.sentinel);
                let bytes = input.bytes(8);
                if let Some(o) = open.as_mut() {
                    add(&w, o, &name, &bytes);
                }
            }
            _ => {
                if let Some(o) = open.take() {
                    commit(&w, o);
                }
            }
        }
    }
    if let Some(o) = open.take() {
        commit(&w, o);
    }
    w.check_outside("at the end");
    drop(w);
    drop(base);
    // The registry of made folders and temporary files: nothing is left
    // to clean, but it must not grow run after run.
    duckiebot_io::output::clean_up();
});
