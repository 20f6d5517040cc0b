//! One writer per destination: the lock file `.NAME.mrrcal-lock` beside it holds the
//! writer's process id, and whether that process still lives decides whether a lock,
//! or a staging or backup file, is stale.

use super::names::{self, display_path, Aux, SetId};
use crate::error::CliError;
use std::fs;
use std::io::{ErrorKind, Write};
use std::path::{Path, PathBuf};

/// Whether process `pid` is alive: `/proc/PID` exists and is not a zombie (Linux).
/// Where there is no `/proc`, every process counts as alive, so nothing is removed.
pub fn alive(pid: u32) -> bool {
    if !Path::new("/proc/self").exists() {
        return true;
    }
    match fs::read_to_string(format!("/proc/{pid}/stat")) {
        // The state letter follows the parenthesised command name.
        Ok(stat) => stat
            .rsplit_once(')')
            .map(|(_, rest)| !rest.trim_start().starts_with('Z'))
            .unwrap_or(true),
        Err(e) => e.kind() != ErrorKind::NotFound,
    }
}

/// A held lock; dropping it removes the lock file.
#[derive(Debug)]
pub struct Lock {
    path: PathBuf,
}

impl Drop for Lock {
    fn drop(&mut self) {
        let _ = fs::remove_file(&self.path);
    }
}

/// Take the lock of `destination` (shown as `shown` in messages). The lock is made
/// whole first (pid written into a temporary file) and then hard-linked into place,
/// which fails when a lock exists, so a reader never sees a half-written lock. A lock
/// of a dead process is removed and taken; a live one is an error naming its holder.
/// A directory where the lock cannot be made is not writable: an error too.
pub fn acquire(destination: &Path, shown: &Path) -> Result<Lock, CliError> {
    let path = names::lock_path(destination);
    let temporary = names::aux_path(destination, Aux::LockTemp, &SetId::new());
    let unwritable = |e: std::io::Error| {
        CliError::Output(format!(
            "cannot write {}: directory {} is not writable ({e})",
            display_path(shown),
            display_path(&names::dir_of(destination))
        ))
    };
    fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&temporary)
        .and_then(|mut f| writeln!(f, "{}", std::process::id()))
        .map_err(|e| {
            let _ = fs::remove_file(&temporary);
            unwritable(e)
        })?;
    let result = (|| {
        for _ in 0..2 {
            match fs::hard_link(&temporary, &path) {
                Ok(()) => return Ok(Lock { path: path.clone() }),
                Err(e) if e.kind() == ErrorKind::AlreadyExists => match holder(&path) {
                    Some(pid) if alive(pid) => {
                        return Err(CliError::Output(format!(
                            "{} is being written by process {pid} (lock {})",
                            display_path(shown),
                            display_path(&path)
                        )))
                    }
                    _ => {
                        let _ = fs::remove_file(&path);
                    }
                },
                Err(e) => return Err(unwritable(e)),
            }
        }
        Err(CliError::Output(format!(
            "{} is being written by another process (lock {} keeps reappearing)",
            display_path(shown),
            display_path(&path)
        )))
    })();
    let _ = fs::remove_file(&temporary);
    result
}

/// The process id a lock file holds.
fn holder(lock: &Path) -> Option<u32> {
    fs::read_to_string(lock).ok()?.trim().parse().ok()
}

/// Remove, in `dir`, the staging, backup and lock files of processes of this tool that
/// are no longer alive. Journals (sets a dead process was renaming in) are rolled back
/// first by the caller, since they need the backups.
pub fn remove_stale(dir: &Path) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        let dead = match names::parse_aux(name) {
            Some((Aux::Journal, _)) => false,
            Some((_, id)) => !alive(id.pid),
            None if names::is_lock(name) => holder(&entry.path()).is_none_or(|pid| !alive(pid)),
            None => false,
        };
        if dead {
            let _ = fs::remove_file(entry.path());
        }
    }
}
