//! Paths of the output layer: where a destination really is (through symlinks), the
//! names of the files kept beside it while it is written, and paths shown in messages.

use std::ffi::OsString;
use std::fs;
use std::path::{Component, Path, PathBuf};

/// The tool's mark in the names of its staging, backup, journal and lock files.
pub const TOOL: &str = "mrrcal";

/// What an auxiliary file beside a destination is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Aux {
    /// The new contents, written and fsynced before the commit.
    Stage,
    /// A hard link (or copy) of the old destination, kept until the set is in place.
    Backup,
    /// The list of a set's destinations, present while the set is being renamed in.
    Journal,
    /// A lock file's contents before it is linked into place.
    LockTemp,
}

impl Aux {
    const ALL: [Aux; 4] = [Aux::Stage, Aux::Backup, Aux::Journal, Aux::LockTemp];

    fn word(self) -> &'static str {
        match self {
            Aux::Stage => "stage",
            Aux::Backup => "backup",
            Aux::Journal => "journal",
            Aux::LockTemp => "locktmp",
        }
    }
}

/// `path` with control characters escaped (`\n`, `\t`, `\u{1b}`…), so that a file
/// name cannot break a one-line message or drive the terminal.
pub fn display_path(path: &Path) -> String {
    escape_controls(&path.to_string_lossy())
}

/// `text` with every control character escaped as Rust would write it.
pub fn escape_controls(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_default().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

/// The file `path` names once symlinks are followed (at most 40 links, as Linux
/// does), as an absolute path: its directory canonicalised when it exists, lexically
/// normalised when it does not yet. Writing goes to this path, so a symlinked
/// destination keeps its link and gets new contents in its target.
pub fn resolve(path: &Path) -> PathBuf {
    let mut path = absolute(path);
    for _ in 0..40 {
        match fs::symlink_metadata(&path) {
            Ok(m) if m.file_type().is_symlink() => match fs::read_link(&path) {
                Ok(link) => {
                    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
                    path = normalise(&base.join(link));
                }
                Err(_) => break,
            },
            _ => break,
        }
    }
    match (path.parent(), path.file_name()) {
        (Some(dir), Some(name)) => match fs::canonicalize(dir) {
            Ok(dir) => dir.join(name),
            Err(_) => path.clone(),
        },
        _ => path,
    }
}

/// `path` made absolute against the working directory and lexically normalised.
fn absolute(path: &Path) -> PathBuf {
    let joined = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir().unwrap_or_default().join(path)
    };
    normalise(&joined)
}

/// `.` and `..` removed lexically.
fn normalise(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            other => out.push(other.as_os_str()),
        }
    }
    out
}

/// The directory of an absolute destination.
pub fn dir_of(path: &Path) -> PathBuf {
    path.parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("/"))
}

/// `.NAME.mrrcal-lock` beside `destination`.
pub fn lock_path(destination: &Path) -> PathBuf {
    beside(destination, &format!("{TOOL}-lock"))
}

/// `.NAME.mrrcal-WORD-PID-ID` beside `destination` (for the journal, which belongs to
/// a directory, `.mrrcal-journal-PID-ID` in `destination`'s directory).
pub fn aux_path(destination: &Path, aux: Aux, id: &SetId) -> PathBuf {
    let tail = format!("{TOOL}-{}-{}-{}", aux.word(), id.pid, id.unique);
    match aux {
        Aux::Journal => dir_of(destination).join(format!(".{tail}")),
        _ => beside(destination, &tail),
    }
}

fn beside(destination: &Path, tail: &str) -> PathBuf {
    let mut name = OsString::from(".");
    if let Some(n) = destination.file_name() {
        name.push(n);
        name.push(".");
    }
    name.push(tail);
    dir_of(destination).join(name)
}

/// Which process wrote a staging, backup, journal or lock-temporary file, and for
/// which set: the name's `-PID-ID` tail, for file names this tool makes.
pub fn parse_aux(name: &str) -> Option<(Aux, SetId)> {
    Aux::ALL.into_iter().find_map(|aux| {
        let mark = format!("{TOOL}-{}-", aux.word());
        let at = name.rfind(&mark)?;
        if !name.starts_with('.') || (aux != Aux::Journal && at == 1) {
            return None;
        }
        let (pid, unique) = name[at + mark.len()..].split_once('-')?;
        let id = SetId {
            pid: pid.parse().ok()?,
            unique: unique.to_string(),
        };
        (!id.unique.is_empty() && id.unique.chars().all(|c| c.is_ascii_hexdigit())).then_some((aux, id))
    })
}

/// Whether `name` is a lock file of this tool.
pub fn is_lock(name: &str) -> bool {
    name.starts_with('.') && name.ends_with(&format!(".{TOOL}-lock"))
}

/// One set of outputs: the writing process and a random tag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SetId {
    /// Process id of the writer.
    pub pid: u32,
    /// Random hexadecimal tag, unique among the sets of that process.
    pub unique: String,
}

impl SetId {
    /// A new set of this process.
    pub fn new() -> Self {
        SetId {
            pid: std::process::id(),
            unique: format!("{:016x}", rand::random::<u64>()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_characters_are_escaped() {
        assert_eq!(
            display_path(Path::new("a\nb\u{1b}[31m\tc")),
            "a\\nb\\u{1b}[31m\\tc"
        );
        assert_eq!(display_path(Path::new("plain é.csv")), "plain é.csv");
    }

    #[test]
    fn aux_names_parse_back() {
        let id = SetId::new();
        for aux in Aux::ALL {
            let p = aux_path(Path::new("/d/my-data.v2.csv"), aux, &id);
            let name = p.file_name().unwrap().to_str().unwrap();
            assert_eq!(parse_aux(name), Some((aux, id.clone())), "{name}");
        }
        assert_eq!(parse_aux("data.csv"), None);
        assert_eq!(parse_aux(".x.mrrcal-stage-12-zz"), None);
        assert!(is_lock(
            lock_path(Path::new("/d/x.toml"))
                .file_name()
                .unwrap()
                .to_str()
                .unwrap()
        ));
    }

    #[test]
    fn resolution_is_lexical_for_missing_directories() {
        let p = resolve(Path::new("/nonexistent-dir/./a/../b.toml"));
        assert_eq!(p, PathBuf::from("/nonexistent-dir/b.toml"));
    }
}
