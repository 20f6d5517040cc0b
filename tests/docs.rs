//! The documentation keeps up with the command line: every option that a command's
//! `--help` shows is described in docs/cli.md.

mod common;

use common::mrrcal;

const COMMANDS: &[&str] = &[
    "fk",
    "show",
    "simulate",
    "calibrate",
    "evaluate",
    "analyze",
    "compare",
    "solvers",
    "import-urdf",
    "export-urdf",
    "export-offsets",
];

#[test]
fn every_option_of_every_command_is_documented() {
    let docs = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/cli.md")).unwrap();
    let mut missing = Vec::new();
    for command in COMMANDS {
        let o = mrrcal(&[command, "--help"]);
        assert!(o.status.success(), "{command} --help");
        let help = String::from_utf8_lossy(&o.stdout).into_owned();
        assert!(
            docs.contains(&format!("mrrcal {command}")),
            "docs/cli.md has no section for {command}"
        );
        for word in help.split(|c: char| !(c.is_ascii_alphanumeric() || c == '-')) {
            if let Some(name) = word.strip_prefix("--") {
                if !name.is_empty() && name != "help" && !docs.contains(&format!("--{name}")) {
                    missing.push(format!("{command} --{name}"));
                }
            }
        }
    }
    missing.sort();
    missing.dedup();
    assert!(missing.is_empty(), "undocumented options: {missing:?}");
}
