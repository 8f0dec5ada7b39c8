//! The output discipline of every command that writes: plan all outputs, check them before anything
//! is written, write each to a temporary beside its target, and rename them all into place at the end.
//!
//! * [`OutputPlan`] collects a command's inputs and outputs; [`OutputPlan::prepare`] refuses, before
//!   anything is written, an output that is also an input (same canonical path or same device and
//!   inode; for a directory output also an input inside it), two outputs that are the same path (or
//!   one inside a directory output), a file output whose extension is not one of the command's, a
//!   file output that is a directory and a directory output that is a file or holds entries the
//!   command did not write. Missing parent directories are created (the one policy of all commands)
//!   and removed again if the command fails. Stale temporaries of dead processes for the same
//!   output names are removed.
//! * [`Outputs`] hands out the temporary of each output: a file `.NAME.PID.tmp`, or for a
//!   directory output (a dataset, a model) a directory of the same form, created empty.
//!   [`Outputs::commit`] renames them into place in plan order; a directory replaces an existing
//!   one through `renameat2(RENAME_EXCHANGE)`, so there is never a moment with a mix of old and new
//!   files or with no directory, and the old one is then removed. Dropping `Outputs` without
//!   committing (an error) removes every temporary.
//! * Live temporaries are registered; SIGINT and SIGTERM remove them (after stopping child
//!   processes such as ffmpeg) and exit with 130 / 143. After SIGKILL a temporary stays behind and
//!   the next run writing the same output name removes it.
//!
//! Writers given a temporary path write in place: [`is_own_temp`] tells them (`atomic_write` and
//! the `pmc-render` writers follow it).

use crate::error::{Error, Result};
use std::ffi::OsStr;
use std::path::{Component, Path, PathBuf};
use std::sync::Mutex;

/// What a directory output may replace: an existing directory whose every entry passes `may_hold`
/// (by file name; subdirectories never do, except stale temporaries).
#[derive(Clone, Copy)]
pub struct DirKind {
    /// Words for messages: "RepCount dataset", "model directory".
    pub what: &'static str,
    pub may_hold: fn(&str) -> bool,
    /// Whether the existing directory's files that the command did not write are carried into the
    /// new one (hard links, else copies) before the swap: a model directory keeps its
    /// `PROVENANCE.md` and `concepts.json`. A dataset is replaced whole (false).
    pub carry_others: bool,
}

/// A model directory (`config.json` + `model.safetensors`); its other files are kept.
pub const MODEL_DIR: DirKind = DirKind { what: "model directory", may_hold: |_| true, carry_others: true };

/// The RepCount layout (`pmc_io::write_repcount`).
pub const REPCOUNT_DIR: DirKind = DirKind {
    what: "RepCount dataset",
    may_hold: |n| matches!(n, "index.csv" | "keypoints_xy_u16.npy" | "detected_u8.npy"),
    carry_others: false,
};

/// One sequence file per item (`pmc_io::write_dataset_files`).
pub const SEQUENCE_FILES_DIR: DirKind = DirKind {
    what: "directory of sequence files",
    may_hold: |n| crate::OutputKind::from_path(Path::new(n)).is_some(),
    carry_others: false,
};

#[derive(Clone)]
enum Target {
    File(&'static [&'static str]),
    Dir(DirKind),
}

/// A command's inputs and outputs, checked together by [`OutputPlan::prepare`].
#[derive(Default)]
pub struct OutputPlan {
    inputs: Vec<PathBuf>,
    outputs: Vec<(PathBuf, Target)>,
}

impl OutputPlan {
    pub fn new() -> OutputPlan {
        OutputPlan::default()
    }

    /// A path the command reads (a file or a directory); absent paths are ignored.
    pub fn input(mut self, path: &Path) -> OutputPlan {
        self.inputs.push(path.to_path_buf());
        self
    }

    /// Optional inputs.
    pub fn inputs<'a>(mut self, paths: impl IntoIterator<Item = &'a Path>) -> OutputPlan {
        self.inputs.extend(paths.into_iter().map(Path::to_path_buf));
        self
    }

    /// A file output whose extension must be one of `exts` (lower case, without the dot).
    pub fn file(mut self, path: &Path, exts: &'static [&'static str]) -> OutputPlan {
        self.outputs.push((path.to_path_buf(), Target::File(exts)));
        self
    }

    /// A directory output, built in a temporary directory and swapped in whole.
    pub fn dir(mut self, path: &Path, kind: DirKind) -> OutputPlan {
        self.outputs.push((path.to_path_buf(), Target::Dir(kind)));
        self
    }

    /// Checks every output, creates missing parents, removes stale temporaries and registers the
    /// temporaries; nothing is written when it fails.
    pub fn prepare(self) -> Result<Outputs> {
        install_signal_cleanup();
        let mut keys = Vec::with_capacity(self.outputs.len());
        for (path, target) in &self.outputs {
            check_target(path, target)?;
            let key = normalise(path)?;
            for (other, okey, otarget) in &keys {
                let (other, okey, otarget): (&PathBuf, &PathBuf, &Target) = (other, okey, otarget);
                if &key == okey {
                    return Err(Error::new(path, format!("is given twice as an output (also as {})", other.display())));
                }
                if matches!(otarget, Target::Dir(_)) && key.starts_with(okey) {
                    return Err(Error::new(path, format!("lies inside the output directory {}, which is replaced whole", other.display())));
                }
                if matches!(target, Target::Dir(_)) && okey.starts_with(&key) {
                    return Err(Error::new(other, format!("lies inside the output directory {}, which is replaced whole", path.display())));
                }
            }
            for input in &self.inputs {
                check_not_input(path, &key, target, input)?;
            }
            keys.push((path.clone(), key, target.clone()));
        }
        let mut out = Outputs { items: Vec::new(), created_dirs: Vec::new(), committed: false };
        for (path, target) in &self.outputs {
            let parent = parent_of(path);
            out.create_parents(parent)?;
            let name = path.file_name().ok_or_else(|| Error::new(path, "not a file or directory name"))?;
            remove_stale_temps(parent, name);
            let temp = parent.join(temp_name(name, std::process::id()));
            let is_dir = matches!(target, Target::Dir(_));
            let carry_others = matches!(target, Target::Dir(k) if k.carry_others);
            register(&temp);
            out.items.push(Pending { path: path.clone(), temp: temp.clone(), is_dir, carry_others });
            if is_dir {
                std::fs::create_dir(&temp).map_err(|e| Error::new(path, format!("cannot create a temporary directory beside it: {e}")))?;
            }
        }
        Ok(out)
    }
}

struct Pending {
    path: PathBuf,
    temp: PathBuf,
    is_dir: bool,
    carry_others: bool,
}

/// The prepared outputs of a command: write each to [`Outputs::temp`], then [`Outputs::commit`].
pub struct Outputs {
    items: Vec<Pending>,
    created_dirs: Vec<PathBuf>,
    committed: bool,
}

impl Outputs {
    /// The temporary to write `path` to (a planned output; panics on an unplanned path, a bug).
    pub fn temp(&self, path: &Path) -> &Path {
        match self.items.iter().find(|p| p.path == path) {
            Some(p) => &p.temp,
            None => panic!("{} is not a planned output", path.display()),
        }
    }

    /// `e`'s message with every temporary's path replaced by its output's, for errors of writers
    /// that were given the temporary.
    pub fn message(&self, e: impl std::fmt::Display) -> String {
        let mut m = e.to_string();
        for p in &self.items {
            m = m.replace(&p.temp.display().to_string(), &p.path.display().to_string());
        }
        m
    }

    /// Renames every temporary into place, in plan order; a directory replaces an existing one by
    /// an atomic exchange, and the old one is then removed.
    pub fn commit(mut self) -> Result<()> {
        for p in &self.items {
            let meta = std::fs::symlink_metadata(&p.temp).map_err(|e| Error::new(&p.path, format!("was not written ({e})")))?;
            if meta.is_dir() != p.is_dir {
                return Err(Error::new(&p.path, "was not written as expected"));
            }
            if p.carry_others {
                carry_files(&p.path, &p.temp)?;
            }
            if p.is_dir {
                sync_dir(&p.temp);
            }
        }
        for p in &self.items {
            if p.is_dir && std::fs::symlink_metadata(&p.path).map(|m| m.is_dir()).unwrap_or(false) {
                exchange(&p.temp, &p.path).map_err(|e| Error::new(&p.path, format!("cannot replace the directory: {e}")))?;
                // The temporary now holds the old directory; a kill here leaves it as a stale
                // temporary, which the next run removes.
                let _ = std::fs::remove_dir_all(&p.temp);
            } else {
                std::fs::rename(&p.temp, &p.path).map_err(|e| Error::new(&p.path, format!("cannot write: {e}")))?;
            }
            unregister(&p.temp);
            sync_dir(parent_of(&p.path));
        }
        self.committed = true;
        Ok(())
    }

    fn create_parents(&mut self, parent: &Path) -> Result<()> {
        let mut missing = Vec::new();
        let mut d = parent;
        while !d.as_os_str().is_empty() && std::fs::symlink_metadata(d).is_err() {
            missing.push(d.to_path_buf());
            match d.parent() {
                Some(p) => d = p,
                None => break,
            }
        }
        if !d.as_os_str().is_empty() && !d.is_dir() {
            return Err(Error::new(parent, format!("cannot create the directory: {} is not a directory", d.display())));
        }
        for m in missing.into_iter().rev() {
            std::fs::create_dir(&m).map_err(|e| Error::new(&m, format!("cannot create the directory: {e}")))?;
            self.created_dirs.push(m);
        }
        Ok(())
    }
}

impl Drop for Outputs {
    fn drop(&mut self) {
        if self.committed {
            return;
        }
        for p in &self.items {
            remove_any(&p.temp);
            unregister(&p.temp);
        }
        for d in self.created_dirs.iter().rev() {
            let _ = std::fs::remove_dir(d);
        }
    }
}

/// The directory a path lives in (`.` for a bare name).
fn parent_of(path: &Path) -> &Path {
    path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."))
}

/// `.NAME.PID.tmp`.
fn temp_name(name: &OsStr, pid: u32) -> String {
    format!(".{}.{pid}.tmp", name.to_string_lossy())
}

/// Whether `path` is a temporary of this process (`.NAME.PID.tmp` with this process's id): writers
/// given one write in place instead of through a temporary of their own.
pub fn is_own_temp(path: &Path) -> bool {
    let Some(name) = path.file_name().and_then(OsStr::to_str) else { return false };
    let suffix = format!(".{}.tmp", std::process::id());
    name.starts_with('.') && name.len() > suffix.len() + 1 && name.ends_with(&suffix)
}

/// The PID of a temporary named `.NAME.PID.tmp` for `name`.
fn temp_pid(entry: &str, name: &str) -> Option<u32> {
    let rest = entry.strip_prefix('.')?.strip_prefix(name)?.strip_prefix('.')?.strip_suffix(".tmp")?;
    if rest.is_empty() || !rest.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    rest.parse().ok()
}

fn process_is_gone(pid: u32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else { return false };
    if pid <= 0 {
        return false;
    }
    // SAFETY: signal 0 only checks for the process's existence; no signal is sent.
    let r = unsafe { libc::kill(pid, 0) };
    r == -1 && std::io::Error::last_os_error().raw_os_error() == Some(libc::ESRCH)
}

/// Removes `.NAME.PID.tmp` files and directories in `dir` whose process no longer exists.
fn remove_stale_temps(dir: &Path, name: &OsStr) {
    let Some(name) = name.to_str() else { return };
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let entry = e.file_name();
        let Some(entry) = entry.to_str() else { continue };
        if let Some(pid) = temp_pid(entry, name) {
            if pid != std::process::id() && process_is_gone(pid) {
                remove_any(&dir.join(entry));
            }
        }
    }
}

/// Links (or copies) the regular files of `from` that `to` lacks into `to`.
fn carry_files(from: &Path, to: &Path) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(from) else { return Ok(()) };
    for e in entries.flatten() {
        let name = e.file_name();
        let is_temp = name.to_str().is_some_and(|n| n.starts_with('.') && n.ends_with(".tmp"));
        if is_temp || !e.file_type().map(|t| t.is_file()).unwrap_or(false) || to.join(&name).exists() {
            continue;
        }
        let (src, dst) = (e.path(), to.join(&name));
        if std::fs::hard_link(&src, &dst).is_err() {
            std::fs::copy(&src, &dst).map_err(|err| Error::new(&src, format!("cannot carry it into the new directory: {err}")))?;
        }
    }
    Ok(())
}

fn remove_any(path: &Path) {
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

fn check_target(path: &Path, target: &Target) -> Result<()> {
    let meta = std::fs::symlink_metadata(path).ok();
    match target {
        Target::File(exts) => {
            let ext = path.extension().and_then(OsStr::to_str).map(str::to_ascii_lowercase);
            if !exts.is_empty() && !ext.as_deref().is_some_and(|e| exts.contains(&e)) {
                let known: Vec<String> = exts.iter().map(|e| format!(".{e}")).collect();
                let what = match &ext {
                    Some(e) => format!("unknown output extension '.{e}'"),
                    None => "output has no extension".to_string(),
                };
                return Err(Error::new(path, format!("{what} (known: {})", known.join(", "))));
            }
            if path.is_dir() {
                return Err(Error::new(path, "is a directory, expected an output file"));
            }
        }
        Target::Dir(kind) => {
            if let Some(m) = &meta {
                if !path.is_dir() {
                    return Err(Error::new(path, format!("exists and is not a directory (expected a {} directory)", kind.what)));
                }
                if m.file_type().is_symlink() {
                    return Err(Error::new(path, "is a symbolic link; give the directory itself"));
                }
                let entries = std::fs::read_dir(path).map_err(|e| Error::new(path, format!("cannot read: {e}")))?;
                for e in entries {
                    let e = e.map_err(|e| Error::new(path, format!("cannot read: {e}")))?;
                    let n = e.file_name();
                    let n = n.to_string_lossy();
                    let is_temp = n.starts_with('.') && n.ends_with(".tmp");
                    let is_file = e.file_type().map(|t| t.is_file()).unwrap_or(false);
                    if !is_temp && !(is_file && (kind.may_hold)(&n)) {
                        return Err(Error::new(
                            path,
                            format!("exists and holds '{n}', which is not part of a {}; refusing to replace it (give a new or empty directory)", kind.what),
                        ));
                    }
                }
            }
        }
    }
    Ok(())
}

/// An absolute path with `.` and `..` resolved: canonical where the path (or its parent) exists.
fn normalise(path: &Path) -> Result<PathBuf> {
    if let Ok(c) = path.canonicalize() {
        return Ok(c);
    }
    let abs = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir().map_err(|e| Error::new(path, format!("cannot resolve the path: {e}")))?.join(path)
    };
    // The deepest existing ancestor, canonical, then the rest lexically.
    let mut out = PathBuf::new();
    for c in abs.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            c => {
                out.push(c);
                if let Ok(can) = out.canonicalize() {
                    out = can;
                }
            }
        }
    }
    Ok(out)
}

fn check_not_input(path: &Path, key: &Path, target: &Target, input: &Path) -> Result<()> {
    let Ok(imeta) = std::fs::metadata(input) else { return Ok(()) };
    let refuse = || Error::new(path, format!("is also an input ({}); refusing to overwrite it", input.display()));
    if let Ok(ikey) = input.canonicalize() {
        if ikey == key {
            return Err(refuse());
        }
        if matches!(target, Target::Dir(_)) && ikey.starts_with(key) {
            return Err(Error::new(
                path,
                format!("holds the input {}; the output directory is replaced whole, give another", input.display()),
            ));
        }
    }
    if let Ok(ometa) = std::fs::metadata(path) {
        use std::os::unix::fs::MetadataExt;
        if ometa.dev() == imeta.dev() && ometa.ino() == imeta.ino() {
            return Err(refuse());
        }
    }
    Ok(())
}

fn sync_dir(dir: &Path) {
    if let Ok(f) = std::fs::File::open(dir) {
        let _ = f.sync_all();
    }
}

/// Swaps two directory entries atomically (Linux `renameat2(RENAME_EXCHANGE)`).
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    use std::os::unix::ffi::OsStrExt;
    let ca = std::ffi::CString::new(a.as_os_str().as_bytes())?;
    let cb = std::ffi::CString::new(b.as_os_str().as_bytes())?;
    // SAFETY: both are valid NUL-terminated paths that outlive the call.
    let r = unsafe { libc::renameat2(libc::AT_FDCWD, ca.as_ptr(), libc::AT_FDCWD, cb.as_ptr(), libc::RENAME_EXCHANGE) };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

// ---- The registry of live temporaries and its cleanup on SIGINT / SIGTERM. ----

static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn register(p: &Path) {
    LIVE.lock().unwrap_or_else(|e| e.into_inner()).push(p.to_path_buf());
}

fn unregister(p: &Path) {
    LIVE.lock().unwrap_or_else(|e| e.into_inner()).retain(|q| q != p);
}

static SIGNAL_FD: std::sync::atomic::AtomicI32 = std::sync::atomic::AtomicI32::new(-1);

extern "C" fn on_signal(sig: libc::c_int) {
    let fd = SIGNAL_FD.load(std::sync::atomic::Ordering::Relaxed);
    let b = sig as u8;
    // SAFETY: write(2) is async-signal-safe; the buffer is a local byte.
    unsafe {
        libc::write(fd, (&b as *const u8).cast(), 1);
    }
}

/// Installs (once) handlers for SIGINT and SIGTERM that wake a thread, which stops this process's
/// children, removes every live temporary and exits with 128 + the signal.
fn install_signal_cleanup() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let mut fds = [0 as libc::c_int; 2];
        // SAFETY: `fds` has room for the two descriptors pipe2 writes.
        if unsafe { libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC) } != 0 {
            return;
        }
        SIGNAL_FD.store(fds[1], std::sync::atomic::Ordering::Relaxed);
        let read_fd = fds[0];
        let spawned = std::thread::Builder::new().name("pmc-signal-cleanup".into()).spawn(move || {
            let mut b = 0u8;
            loop {
                // SAFETY: reads one byte into a local from a descriptor this thread owns.
                let n = unsafe { libc::read(read_fd, (&mut b as *mut u8).cast(), 1) };
                if n == 1 {
                    break;
                }
                if n == 0 || std::io::Error::last_os_error().kind() != std::io::ErrorKind::Interrupted {
                    return;
                }
            }
            stop_children();
            let live = std::mem::take(&mut *LIVE.lock().unwrap_or_else(|e| e.into_inner()));
            for p in &live {
                remove_any(p);
            }
            // SAFETY: _exit ends the process at once, without running destructors of other threads.
            unsafe { libc::_exit(128 + b as libc::c_int) }
        });
        if spawned.is_err() {
            return;
        }
        for sig in [libc::SIGINT, libc::SIGTERM] {
            // SAFETY: a zeroed sigaction with a handler that only calls write(2) on a pipe.
            unsafe {
                let mut sa: libc::sigaction = std::mem::zeroed();
                sa.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as usize;
                sa.sa_flags = libc::SA_RESTART;
                libc::sigemptyset(&mut sa.sa_mask);
                libc::sigaction(sig, &sa, std::ptr::null_mut());
            }
        }
    });
}

/// Sends SIGTERM to this process's children (an ffmpeg writing a temporary) and waits briefly for them.
fn stop_children() {
    let mut pids = Vec::new();
    if let Ok(tasks) = std::fs::read_dir("/proc/self/task") {
        for t in tasks.flatten() {
            if let Ok(s) = std::fs::read_to_string(t.path().join("children")) {
                pids.extend(s.split_whitespace().filter_map(|p| p.parse::<libc::pid_t>().ok()));
            }
        }
    }
    for &p in &pids {
        // SAFETY: signals a child process of ours by id.
        unsafe {
            libc::kill(p, libc::SIGTERM);
        }
    }
    let deadline = std::time::Instant::now() + std::time::Duration::from_millis(500);
    for &p in &pids {
        while std::time::Instant::now() < deadline {
            // SAFETY: reaps a child of ours without blocking.
            let r = unsafe { libc::waitpid(p, std::ptr::null_mut(), libc::WNOHANG) };
            if r != 0 {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }
}

/// Classifies an output that may be a file or a directory (`pmc convert`, `pmc simulate`): a path
/// with one of `exts` is a file; an existing directory, a name without an extension or a path
/// ending in `/` is a directory; any other extension is refused, naming the known ones.
pub fn is_file_output(path: &Path, exts: &[&str]) -> Result<bool> {
    let ext = path.extension().and_then(OsStr::to_str).map(str::to_ascii_lowercase);
    if let Some(e) = &ext {
        if exts.contains(&e.as_str()) {
            return Ok(true);
        }
    }
    let slash = path.as_os_str().to_string_lossy().ends_with('/');
    if path.is_dir() || slash || ext.is_none() {
        return Ok(false);
    }
    let known: Vec<String> = exts.iter().map(|e| format!(".{e}")).collect();
    Err(Error::new(
        path,
        format!(
            "unknown output extension '.{}' (known: {}, or a directory name without an extension)",
            ext.unwrap_or_default(),
            known.join(", ")
        ),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temp_names_parse_back() {
        assert_eq!(temp_pid(".a.gif.123.tmp", "a.gif"), Some(123));
        assert_eq!(temp_pid(".a.gif.12x.tmp", "a.gif"), None);
        assert_eq!(temp_pid(".b.gif.123.tmp", "a.gif"), None);
        assert_eq!(temp_pid(".a.gif..tmp", "a.gif"), None);
        assert!(is_own_temp(Path::new(&format!("d/.x.json.{}.tmp", std::process::id()))));
        assert!(!is_own_temp(Path::new("d/x.json")));
    }

    #[test]
    fn a_failed_command_leaves_nothing() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("new/sub/a.json");
        let plan = OutputPlan::new().file(&out, &["json"]).prepare().unwrap();
        std::fs::write(plan.temp(&out), b"x").unwrap();
        drop(plan);
        assert!(!d.path().join("new").exists());
    }

    #[test]
    fn a_directory_is_swapped_in_whole() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("ds");
        std::fs::create_dir(&out).unwrap();
        std::fs::write(out.join("a.json"), b"old").unwrap();
        std::fs::write(out.join("b.json"), b"old").unwrap();
        let kind = DirKind { what: "test", may_hold: |n| n.ends_with(".json"), carry_others: false };
        let plan = OutputPlan::new().dir(&out, kind).prepare().unwrap();
        std::fs::write(plan.temp(&out).join("a.json"), b"new").unwrap();
        plan.commit().unwrap();
        assert_eq!(std::fs::read(out.join("a.json")).unwrap(), b"new");
        assert!(!out.join("b.json").exists());
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 1);
        std::fs::write(out.join("foreign.txt"), b"").unwrap();
        assert!(OutputPlan::new().dir(&out, kind).prepare().is_err());
    }

    #[test]
    fn same_paths_are_refused() {
        let d = tempfile::tempdir().unwrap();
        let a = d.path().join("a.json");
        std::fs::write(&a, b"x").unwrap();
        let dotted = d.path().join(".").join("a.json");
        assert!(OutputPlan::new().input(&a).file(&dotted, &["json"]).prepare().is_err());
        let b = d.path().join("b.json");
        assert!(OutputPlan::new().file(&b, &["json"]).file(&d.path().join("x/../b.json"), &["json"]).prepare().is_err());
        assert!(OutputPlan::new().file(&d.path().join("b.gif"), &["json"]).prepare().is_err());
    }
}
