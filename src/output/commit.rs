//! Writing a set of files all-or-nothing, as far as a POSIX file system allows, and
//! repairing the set a dead process left half-renamed (docs/outputs.md).
//!
//! 1. Stage: every file is written to `.NAME.mrrcal-stage-PID-ID` beside its
//!    destination, given the old destination's permissions, and fsynced.
//! 2. Back up: every existing destination is hard-linked (copied where links are not
//!    possible) to `.NAME.mrrcal-backup-PID-ID`; the destination stays in place.
//! 3. Journal: `.mrrcal-journal-PID-ID` in every directory of the set lists the set;
//!    fsynced with its directory. While a journal exists, the set is uncommitted.
//! 4. Rename every staged file over its destination (atomic, one by one).
//! 5. Commit point: fsync the directories, remove the journals (fsync again).
//! 6. Remove the backups.
//!
//! A failure or SIGINT/SIGTERM during 4 rolls back: backups are renamed over the
//! destinations, new destinations that had no old file are removed. A process killed
//! during 4 leaves a journal; the next run that writes in that directory finds the
//! journal of a dead process and rolls the set back the same way.

use super::fault::{self, Fault, Window};
use super::lock;
use super::names::{self, display_path, Aux, SetId};
use crate::error::CliError;
use std::collections::BTreeSet;
use std::ffi::OsString;
use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// A file of the set: where it goes (absolute, symlinks resolved), how it is named
/// in messages, and its contents.
pub struct File<'a> {
    /// Destination.
    pub target: &'a Path,
    /// The path the user gave.
    pub shown: &'a Path,
    /// New contents.
    pub contents: &'a [u8],
}

/// One destination of a set being committed.
struct Entry {
    target: PathBuf,
    staged: PathBuf,
    backup: Option<PathBuf>,
    renamed: bool,
}

/// Write `files` all-or-nothing (steps 1–6 above).
pub fn write_set(files: &[File]) -> Result<(), CliError> {
    let fault = fault::configured()?;
    let id = SetId::new();
    let mut set = Set {
        entries: Vec::new(),
        journals: Vec::new(),
    };
    let result = set.write(files, &id, fault);
    if result.is_err() {
        set.roll_back();
    }
    result
}

struct Set {
    entries: Vec<Entry>,
    journals: Vec<PathBuf>,
}

impl Set {
    fn write(&mut self, files: &[File], id: &SetId, fault: Option<Fault>) -> Result<(), CliError> {
        let failed =
            |f: &File, e: io::Error| CliError::Output(format!("cannot write {}: {e}", display_path(f.shown)));
        for f in files {
            let staged = names::aux_path(f.target, Aux::Stage, id);
            self.entries.push(Entry {
                target: f.target.to_path_buf(),
                staged: staged.clone(),
                backup: None,
                renamed: false,
            });
            stage(f.target, &staged, f.contents).map_err(|e| failed(f, e))?;
        }
        for (f, entry) in files.iter().zip(self.entries.iter_mut()) {
            if entry.target.exists() {
                let backup = names::aux_path(f.target, Aux::Backup, id);
                entry.backup = Some(backup.clone());
                back_up(&entry.target, &backup).map_err(|e| failed(f, e))?;
            }
        }
        let dirs = self.dirs();
        let journal = journal_text(&self.entries);
        for dir in &dirs {
            let path = names::aux_path(&dir.join("x"), Aux::Journal, id);
            self.journals.push(path.clone());
            write_synced(&path, &journal)
                .and_then(|()| sync_dir(dir))
                .map_err(|e| CliError::Output(format!("cannot write in {}: {e}", display_path(dir))))?;
        }
        let window = Window::open()?;
        for (f, i) in files.iter().zip(0..self.entries.len()) {
            if let Some(signal) = window.caught() {
                return Err(CliError::Interrupted {
                    signal,
                    written: false,
                });
            }
            let entry = &mut self.entries[i];
            fault::before_rename(fault)
                .and_then(|()| fs::rename(&entry.staged, &entry.target))
                .map_err(|e| failed(f, e))?;
            entry.renamed = true;
        }
        for dir in &dirs {
            let _ = sync_dir(dir);
        }
        if let Some(signal) = window.caught() {
            return Err(CliError::Interrupted {
                signal,
                written: false,
            });
        }
        // Commit point: from here on the set is new.
        for journal in self.journals.drain(..) {
            let _ = fs::remove_file(journal);
        }
        for dir in &dirs {
            let _ = sync_dir(dir);
        }
        for entry in self.entries.drain(..) {
            if let Some(backup) = entry.backup {
                let _ = fs::remove_file(backup);
            }
        }
        match window.caught() {
            Some(signal) => Err(CliError::Interrupted {
                signal,
                written: true,
            }),
            None => Ok(()),
        }
    }

    fn dirs(&self) -> BTreeSet<PathBuf> {
        self.entries.iter().map(|e| names::dir_of(&e.target)).collect()
    }

    /// Put every destination back as it was and remove every file of the set.
    fn roll_back(&mut self) {
        let dirs = self.dirs();
        for entry in self.entries.iter().rev() {
            restore(entry.renamed, &entry.target, entry.backup.as_deref());
            let _ = fs::remove_file(&entry.staged);
        }
        for dir in &dirs {
            let _ = sync_dir(dir);
        }
        for journal in self.journals.drain(..) {
            let _ = fs::remove_file(journal);
        }
        self.entries.clear();
    }
}

/// Undo one destination: the backup goes back over it (a rename: atomic), or a new
/// destination without an old file is removed (only when it was renamed in).
fn restore(renamed: bool, target: &Path, backup: Option<&Path>) {
    match backup {
        Some(backup) => {
            if renamed {
                let _ = fs::rename(backup, target);
            }
            // Not renamed in: the backup is a second link of the unchanged destination.
            let _ = fs::remove_file(backup);
        }
        None if renamed => {
            let _ = fs::remove_file(target);
        }
        None => {}
    }
}

/// Write `contents` to the new file `staged`, with `target`'s permissions if it
/// exists, and fsync it.
fn stage(target: &Path, staged: &Path, contents: &[u8]) -> io::Result<()> {
    let mut file = fs::OpenOptions::new().write(true).create_new(true).open(staged)?;
    file.write_all(contents)?;
    if let Ok(meta) = fs::metadata(target) {
        file.set_permissions(meta.permissions())?;
    }
    file.sync_all()
}

/// Keep the old `target` as `backup`: a hard link, or a copy where the file system
/// has none.
fn back_up(target: &Path, backup: &Path) -> io::Result<()> {
    if fs::hard_link(target, backup).is_ok() {
        return Ok(());
    }
    fs::copy(target, backup)?;
    fs::File::open(backup)?.sync_all()
}

fn write_synced(path: &Path, contents: &[u8]) -> io::Result<()> {
    let mut file = fs::OpenOptions::new().write(true).create_new(true).open(path)?;
    file.write_all(contents)?;
    file.sync_all()
}

/// fsync a directory, so that the renames in it are on disk.
fn sync_dir(dir: &Path) -> io::Result<()> {
    fs::File::open(dir)?.sync_all()
}

/// One line per destination: `target staged backup-or--`, each path as hex bytes
/// (any byte can be in a file name).
fn journal_text(entries: &[Entry]) -> Vec<u8> {
    let mut text = String::new();
    for e in entries {
        let backup = e.backup.as_deref().map(hex).unwrap_or_else(|| "-".into());
        text.push_str(&format!("{} {} {backup}\n", hex(&e.target), hex(&e.staged)));
    }
    text.into_bytes()
}

fn hex(path: &Path) -> String {
    path.as_os_str()
        .as_encoded_bytes()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn unhex(text: &str) -> Option<PathBuf> {
    let bytes: Option<Vec<u8>> = text
        .as_bytes()
        .chunks(2)
        .map(|pair| u8::from_str_radix(std::str::from_utf8(pair).ok().filter(|p| p.len() == 2)?, 16).ok())
        .collect();
    bytes.map(|b| {
        #[cfg(unix)]
        {
            use std::os::unix::ffi::OsStringExt;
            PathBuf::from(OsString::from_vec(b))
        }
        #[cfg(not(unix))]
        {
            PathBuf::from(String::from_utf8_lossy(&b).into_owned())
        }
    })
}

/// Repair `dir` before writing in it: roll back every set whose journal is there and
/// whose process is dead (it died while renaming the set in), then remove the stale
/// staging, backup and lock files of dead processes.
pub fn recover(dir: &Path) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some((Aux::Journal, id)) = name.to_str().and_then(names::parse_aux) else {
            continue;
        };
        if lock::alive(id.pid) {
            continue;
        }
        let Ok(text) = fs::read_to_string(entry.path()) else {
            continue;
        };
        let mut dirs = BTreeSet::from([dir.to_path_buf()]);
        for line in text.lines() {
            let fields: Vec<&str> = line.split(' ').collect();
            let [target, staged, backup] = fields[..] else {
                continue;
            };
            let (Some(target), Some(staged)) = (unhex(target), unhex(staged)) else {
                continue;
            };
            let backup = if backup == "-" { None } else { unhex(backup) };
            // A destination without an old file was renamed in when its staged file is gone.
            let renamed = !staged.exists();
            restore(backup.is_some() || renamed, &target, backup.as_deref());
            let _ = fs::remove_file(&staged);
            dirs.insert(names::dir_of(&target));
        }
        for d in &dirs {
            let _ = fs::remove_file(names::aux_path(&d.join("x"), Aux::Journal, &id));
            let _ = sync_dir(d);
        }
    }
    lock::remove_stale(dir);
}
