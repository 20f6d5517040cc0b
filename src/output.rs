//! Outputs written whole or not at all (SPEC §4): every file of a command is staged
//! as a temporary file beside its destination and renamed into place only when all
//! of them were written; on any failure the staged files are removed.

use crate::error::CliError;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The files a command will write.
#[derive(Default)]
pub struct Outputs {
    files: Vec<(PathBuf, Vec<u8>)>,
}

impl Outputs {
    /// Nothing staged yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Stage `contents` for `path`.
    pub fn add(&mut self, path: impl Into<PathBuf>, contents: impl Into<Vec<u8>>) {
        self.files.push((path.into(), contents.into()));
    }

    /// Write every staged file, or none.
    pub fn commit(self) -> Result<(), CliError> {
        let mut staged: Vec<(PathBuf, PathBuf)> = Vec::new();
        let cleanup = |staged: &[(PathBuf, PathBuf)]| {
            for (temporary, _) in staged {
                let _ = fs::remove_file(temporary);
            }
        };
        for (path, contents) in &self.files {
            match stage(path, contents) {
                Ok(temporary) => staged.push((temporary, path.clone())),
                Err(e) => {
                    cleanup(&staged);
                    return Err(e);
                }
            }
        }
        for (i, (temporary, path)) in staged.iter().enumerate() {
            if let Err(e) = fs::rename(temporary, path) {
                cleanup(&staged[i..]);
                return Err(CliError::Output(format!("cannot write {}: {e}", path.display())));
            }
        }
        Ok(())
    }
}

fn stage(path: &Path, contents: &[u8]) -> Result<PathBuf, CliError> {
    let name = path
        .file_name()
        .ok_or_else(|| CliError::Output(format!("{} is not a file path", path.display())))?;
    if path.is_dir() {
        return Err(CliError::Output(format!(
            "{} is a directory, expected a file path",
            path.display()
        )));
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !parent.is_dir() {
        return Err(CliError::Output(format!(
            "cannot write {}: directory {} does not exist",
            path.display(),
            parent.display()
        )));
    }
    let temporary = parent.join(format!(
        ".{}.mrrcal-partial-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = fs::File::create(&temporary).and_then(|mut f| {
        f.write_all(contents)?;
        f.sync_all()
    });
    match result {
        Ok(()) => Ok(temporary),
        Err(e) => {
            let _ = fs::remove_file(&temporary);
            Err(CliError::Output(format!("cannot write {}: {e}", path.display())))
        }
    }
}

/// Create output directory `dir` (and parents) if missing; an error names it.
pub fn ensure_dir(dir: &Path) -> Result<(), CliError> {
    if dir.exists() && !dir.is_dir() {
        return Err(CliError::Output(format!(
            "{} exists and is not a directory",
            dir.display()
        )));
    }
    fs::create_dir_all(dir)
        .map_err(|e| CliError::Output(format!("cannot create directory {}: {e}", dir.display())))
}
