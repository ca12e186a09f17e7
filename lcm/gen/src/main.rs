//! `lcm-gen`: print official LCM fingerprints of schemas, or generate the Rust types for them.

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{ArgGroup, Parser};

/// Exit code for schema errors (parse, semantic or cross-file): invalid input, the message names
/// file:line:col (the workspace's exit-code table, `hsc_cli::Exit`).
const EXIT_SCHEMA: u8 = 3;
/// Exit code for I/O errors (a schema or the output cannot be read or written): a runtime
/// failure.
const EXIT_IO: u8 = 1;

#[derive(Debug, Parser)]
#[command(
    name = "lcm-gen",
    version,
    about = "LCM schema tool of hsc-rig: official fingerprints and Rust code generation",
    long_about = "LCM schema tool of hsc-rig: official fingerprints and Rust code generation.\n\n\
                  Each schema file is parsed on its own (a `package` directive never carries \
                  over to the next file, unlike official lcm-gen); references between the files \
                  are then resolved together.",
    after_help = "Exit codes:\n  0  success\n  1  I/O error (cannot read a schema or write the output)\n  \
                  2  bad command line\n  3  schema error (printed as file:line:col: message)",
    group(ArgGroup::new("mode").required(true).multiple(true).args(["fingerprints", "rust"]))
)]
struct Cli {
    /// Print `package.name 0x<fingerprint>` for every type, in file then declaration order.
    #[arg(long)]
    fingerprints: bool,

    /// Write the generated Rust to OUT ("-" for stdout).
    #[arg(long, short = 'o', value_name = "OUT")]
    rust: Option<PathBuf>,

    /// Schema files (.lcm).
    #[arg(required = true, value_name = "FILE")]
    files: Vec<PathBuf>,
}

fn main() -> ExitCode {
    match run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("lcm-gen: {e:#}");
            ExitCode::from(EXIT_IO)
        }
    }
}

fn run() -> anyhow::Result<ExitCode> {
    let cli = Cli::parse();
    let set = match lcm_gen::load(&cli.files) {
        Ok(set) => set,
        Err(lcm_gen::Error::Schema(e)) => {
            eprintln!("{e}");
            return Ok(ExitCode::from(EXIT_SCHEMA));
        }
        Err(e) => return Err(e.into()),
    };
    if cli.fingerprints {
        let mut stdout = std::io::stdout().lock();
        for s in set.structs() {
            let name = s.full_name();
            let fp = set.fingerprint(&name).unwrap_or_default();
            writeln!(stdout, "{name} 0x{fp:016x}")?;
        }
        stdout.flush()?;
    }
    if let Some(out) = &cli.rust {
        let code = match lcm_gen::generate_rust(&set) {
            Ok(code) => code,
            Err(e) => {
                eprintln!("{e}");
                return Ok(ExitCode::from(EXIT_SCHEMA));
            }
        };
        if out.as_os_str() == "-" {
            let mut stdout = std::io::stdout().lock();
            stdout.write_all(code.as_bytes())?;
            stdout.flush()?;
        } else {
            std::fs::write(out, code).with_context(|| format!("writing {}", out.display()))?;
        }
    }
    Ok(ExitCode::SUCCESS)
}
