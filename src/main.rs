//! The `mrrcal` binary.

fn main() {
    std::process::exit(mrrcal::cli::main());
}
