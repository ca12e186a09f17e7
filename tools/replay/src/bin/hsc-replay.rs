//! `hsc-replay`: see the `hsc_replay` library.

fn main() -> std::process::ExitCode {
    hsc_cli::main_with(hsc_replay::cli::run)
}
