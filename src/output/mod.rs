//! Outputs as a set (docs/cli.md: "outputs are written whole or not at all"; issue 15;
//! docs/outputs.md says what is and is not guaranteed).
//!
//! A command names its inputs and every file it will write, derived names included,
//! before any work, and calls [`Outputs::check`]: the same path twice, an output that
//! is an input, an input robot without `--force`, an unwritable directory and a
//! destination another process is writing are refused then, and missing directories
//! are made. After the work it adds the contents and calls [`Outputs::commit`], which
//! writes the set all-or-nothing (`commit.rs`).
//!
//! ```no_run
//! # fn main() -> Result<(), mrrcal::error::CliError> {
//! use mrrcal::output::Outputs;
//! let mut outputs = Outputs::new();
//! outputs.input("data.csv").replaceable_input("robot.toml").force(false);
//! outputs.output("out/calibrated.toml").output("out/run.json");
//! outputs.check()?; // before the solve
//! outputs.add("out/calibrated.toml", "…");
//! outputs.add("out/run.json", "{}");
//! outputs.commit()?;
//! # Ok(()) }
//! ```

mod commit;
mod date;
mod fault;
mod lock;
mod names;

pub use date::today;
pub use fault::FAULT_VAR;
pub use names::{display_path, escape_controls};

use crate::error::CliError;
use std::fs;
use std::path::{Path, PathBuf};

/// A file the command reads.
struct Input {
    shown: PathBuf,
    target: PathBuf,
    /// `--force` lets an output replace it (the robot a calibration refines).
    replaceable: bool,
}

/// A file the command will write.
struct Destination {
    shown: PathBuf,
    /// Absolute, symlinks followed: where the contents go.
    target: PathBuf,
    contents: Option<Vec<u8>>,
}

/// The inputs and outputs of one command.
#[derive(Default)]
pub struct Outputs {
    inputs: Vec<Input>,
    destinations: Vec<Destination>,
    force: bool,
    /// Locks taken by `check`, one per destination, released on drop.
    locks: Vec<lock::Lock>,
    /// Destinations `check` has passed (a prefix of `destinations`).
    checked: usize,
}

impl Outputs {
    /// No inputs or outputs yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Let outputs replace inputs named with [`Outputs::replaceable_input`] (`--force`).
    pub fn force(&mut self, force: bool) -> &mut Self {
        self.force = force;
        self
    }

    /// An input file of the command: no output may be written over it. Paths that are
    /// not files (a built-in robot's name) are ignored.
    pub fn input(&mut self, path: impl AsRef<Path>) -> &mut Self {
        self.push_input(path.as_ref(), false)
    }

    /// An input that an output may replace only with [`Outputs::force`] (the nominal
    /// robot that `calibrate --out` would overwrite).
    pub fn replaceable_input(&mut self, path: impl AsRef<Path>) -> &mut Self {
        self.push_input(path.as_ref(), true)
    }

    fn push_input(&mut self, path: &Path, replaceable: bool) -> &mut Self {
        if path.is_file() {
            self.inputs.push(Input {
                shown: path.to_path_buf(),
                target: names::resolve(path),
                replaceable,
            });
        }
        self
    }

    /// A file the command will write, named before any work so that [`Outputs::check`]
    /// can refuse it early. Name every one, derived names included.
    pub fn output(&mut self, path: impl AsRef<Path>) -> &mut Self {
        let path = path.as_ref();
        self.destinations.push(Destination {
            shown: path.to_path_buf(),
            target: names::resolve(path),
            contents: None,
        });
        self
    }

    /// The contents of output `path`. A path not named with [`Outputs::output`] is
    /// named now (and checked at the latest by [`Outputs::commit`]); naming a path a
    /// second time, or giving it contents twice, is refused there.
    pub fn add(&mut self, path: impl AsRef<Path>, contents: impl Into<Vec<u8>>) {
        let path = path.as_ref();
        let target = names::resolve(path);
        let open = self
            .destinations
            .iter_mut()
            .find(|d| d.contents.is_none() && (d.shown == path || d.target == target));
        match open {
            Some(d) => d.contents = Some(contents.into()),
            None => self.destinations.push(Destination {
                shown: path.to_path_buf(),
                target,
                contents: Some(contents.into()),
            }),
        }
    }

    /// Refuse, before any work: a path named twice, an output that is an input (or a
    /// replaceable input without `--force`), a destination that is a directory, a
    /// directory that cannot be made or written, a destination another live process
    /// is writing. Missing directories are made; stale files of dead processes of this
    /// tool in those directories are cleaned up (a half-renamed set rolled back). The
    /// destinations stay locked until the commit or until `self` is dropped.
    pub fn check(&mut self) -> Result<(), CliError> {
        for i in self.checked..self.destinations.len() {
            let d = &self.destinations[i];
            let refused = |m: String| Err(CliError::Output(m));
            if let Some(other) = self.destinations[..i].iter().find(|o| o.target == d.target) {
                return refused(format!(
                    "{} is named twice as an output (also as {})",
                    display_path(&d.shown),
                    display_path(&other.shown)
                ));
            }
            if let Some(input) = self.inputs.iter().find(|x| same_file(&x.target, &d.target)) {
                if !input.replaceable {
                    return refused(format!(
                        "refusing to write {}: it is an input of this command ({})",
                        display_path(&d.shown),
                        display_path(&input.shown)
                    ));
                }
                if !self.force {
                    return refused(format!(
                        "refusing to overwrite input {} with an output; give --force to replace it",
                        display_path(&input.shown)
                    ));
                }
            }
            if d.target.is_dir() {
                return refused(format!(
                    "{} is a directory, expected a file path",
                    display_path(&d.shown)
                ));
            }
            let dir = names::dir_of(&d.target);
            if let Some(file) = dir.ancestors().find(|a| a.exists()).filter(|a| !a.is_dir()) {
                return refused(format!(
                    "cannot write {}: {} is not a directory",
                    display_path(&d.shown),
                    display_path(file)
                ));
            }
            fs::create_dir_all(&dir).map_err(|e| {
                CliError::Output(format!(
                    "cannot write {}: cannot create directory {}: {e}",
                    display_path(&d.shown),
                    display_path(&dir)
                ))
            })?;
            commit::recover(&dir);
        }
        // Locks are taken in one order (by path), so that of writers racing for the
        // same set one wins and the others fail at their first lock.
        let mut order: Vec<&Destination> = self.destinations[self.checked..].iter().collect();
        order.sort_by(|a, b| a.target.cmp(&b.target));
        for d in order {
            self.locks.push(lock::acquire(&d.target, &d.shown)?);
        }
        self.checked = self.destinations.len();
        Ok(())
    }

    /// Write every destination that was given contents, all-or-nothing (after
    /// [`Outputs::check`] of any not yet checked). SIGINT or SIGTERM during the commit
    /// rolls the set back (or, past the commit point, lets it finish) and is reported as
    /// [`CliError::Interrupted`] (exit 130 or 143).
    pub fn commit(mut self) -> Result<(), CliError> {
        self.check()?;
        let files: Vec<commit::File> = self
            .destinations
            .iter()
            .filter_map(|d| {
                d.contents.as_deref().map(|contents| commit::File {
                    target: &d.target,
                    shown: &d.shown,
                    contents,
                })
            })
            .collect();
        commit::write_set(&files)
    }
}

/// Whether two resolved paths are one file: equal, or one inode (hard links).
fn same_file(a: &Path, b: &Path) -> bool {
    if a == b {
        return true;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (fs::metadata(a), fs::metadata(b)) {
            return x.dev() == y.dev() && x.ino() == y.ino();
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::Outputs;
    use std::fs;

    fn message(r: Result<(), crate::error::CliError>) -> String {
        r.err().map(|e| e.to_string()).unwrap_or_default()
    }

    #[test]
    fn a_replaceable_input_needs_force() {
        let dir = tempfile::tempdir().unwrap();
        let robot = dir.path().join("robot.toml");
        fs::write(&robot, "old").unwrap();
        let mut refused = Outputs::new();
        refused.replaceable_input(&robot).output(&robot);
        assert!(message(refused.check()).contains("give --force"));
        drop(refused);
        let mut forced = Outputs::new();
        forced.replaceable_input(&robot).force(true).output(&robot);
        forced.check().unwrap();
        forced.add(&robot, "new");
        forced.commit().unwrap();
        assert_eq!(fs::read_to_string(&robot).unwrap(), "new");
    }

    #[test]
    fn an_input_is_refused_under_another_name() {
        let dir = tempfile::tempdir().unwrap();
        let data = dir.path().join("data.csv");
        fs::write(&data, "q1\n").unwrap();
        let alias = dir.path().join("alias.csv");
        fs::hard_link(&data, &alias).unwrap();
        let mut outputs = Outputs::new();
        outputs.input(&data).force(true);
        outputs.add(&alias, "overwritten");
        assert!(message(outputs.commit()).contains("it is an input of this command"));
        assert_eq!(fs::read_to_string(&data).unwrap(), "q1\n");
    }

    #[test]
    fn contents_given_twice_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("o.toml");
        let mut outputs = Outputs::new();
        outputs.add(&out, "a");
        outputs.add(dir.path().join(".").join("o.toml"), "b");
        assert!(message(outputs.commit()).contains("named twice"));
        assert!(!out.exists());
        // Nothing is left behind: no lock, no staging file.
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
