//! `hsc-pkg`: what the rig PC's package is generated from at packaging time — a man page per
//! binary (and per subcommand) and bash, zsh and fish completions, all from the binaries' own
//! clap definitions, so they cannot drift from `--help`. Only this tool links every binary's
//! CLI; none of the shipped binaries depends on it or on clap_mangen / clap_complete.
//!
//! Module map (one file):
//! - [`binaries`]: every shipped binary's name and its `clap::Command`.
//! - [`generate`]: writes `man/man1/*.1` and `completions/{bash,zsh,fish}/…` under a folder,
//!   named as Debian installs them (see [`Layout`]).

#![warn(missing_docs)]

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::CommandFactory;
use clap_complete::Shell;

/// One shipped binary: its name on `$PATH` and its command line.
#[derive(Debug)]
pub struct Binary {
    /// The executable's file name (also its man page's and completion's name).
    pub name: &'static str,
    /// The parser its `main` uses, with `name` and `bin_name` set to [`Binary::name`].
    pub command: clap::Command,
}

/// Every binary the package ships, with the clap definition its `main` parses.
pub fn binaries() -> Vec<Binary> {
    let bin = |name: &'static str, command: clap::Command| Binary {
        // `bin_name` fixes the name the completions complete and the man page's synopsis
        // uses, whatever the struct's `name` attribute says.
        command: command.name(name).bin_name(name),
        name,
    };
    vec![
        bin("hscd", hsc_daemon::cli::Cli::command()),
        bin("hsc-sim", hsc_sim::args::SimCli::command()),
        bin("hsc-intent", hsc_tools::intent::args::IntentCli::command()),
        bin("hsc-log", hsc_tools::log::args::LogCli::command()),
        bin("hsc-spy", hsc_tools::spy::args::SpyCli::command()),
        bin("hsc-trial", hsc_tools::trial::args::TrialCli::command()),
        bin("hsc-bridge-emu", hsc_rig_tools::emu::run::Args::command()),
        bin(
            "hsc-calibrate",
            hsc_rig_tools::calibrate::run::Args::command(),
        ),
        bin("hsc-drive", hsc_drive_tool::args::Cli::command()),
        bin("hsc-view", hsc_view_tool::args::Cli::command()),
        bin("hsc-replay", hsc_replay::cli::ReplayCli::command()),
    ]
}

/// The shells completions are written for.
pub const SHELLS: [Shell; 3] = [Shell::Bash, Shell::Zsh, Shell::Fish];

/// Where [`generate`] puts each file, relative to its output folder. The completion paths are
/// the ones Debian's bash-completion, zsh and fish packages read, so the packaging script
/// copies the tree as it is.
#[derive(Debug, Clone, Copy)]
pub struct Layout;

impl Layout {
    /// Man pages (section 1, uncompressed: the packager gzips them).
    pub const MAN_DIR: &'static str = "man/man1";

    /// The completion file of `bin` for `shell`, relative to the output folder.
    pub fn completion(shell: Shell, bin: &str) -> PathBuf {
        match shell {
            // bash-completion loads `completions/NAME` on first use of NAME.
            Shell::Bash => PathBuf::from(format!("completions/bash/{bin}")),
            // zsh's fpath: `_NAME` defines the completion function.
            Shell::Zsh => PathBuf::from(format!("completions/zsh/_{bin}")),
            Shell::Fish => PathBuf::from(format!("completions/fish/{bin}.fish")),
            other => PathBuf::from(format!("completions/{other}/{bin}")),
        }
    }
}

/// What [`generate`] wrote, for the caller's listing.
#[derive(Debug, Default)]
pub struct Written {
    /// Every man page written (paths under the output folder), sorted.
    pub man_pages: Vec<PathBuf>,
    /// Every completion file written, per binary in [`SHELLS`] order.
    pub completions: Vec<PathBuf>,
}

/// Writes every binary's man pages (one for the binary, one per visible subcommand, named
/// `BIN-SUB.1`) and its completion for each of [`SHELLS`] under `out`.
pub fn generate(out: &Path) -> anyhow::Result<Written> {
    let man_dir = out.join(Layout::MAN_DIR);
    std::fs::create_dir_all(&man_dir).with_context(|| format!("creating {}", man_dir.display()))?;
    let mut written = Written::default();
    for b in binaries() {
        let before = list(&man_dir)?;
        clap_mangen::generate_to(man_command(&b), &man_dir)
            .with_context(|| format!("writing the man pages of {}", b.name))?;
        written
            .man_pages
            .extend(list(&man_dir)?.into_iter().filter(|p| !before.contains(p)));
        for shell in SHELLS {
            let path = out.join(Layout::completion(shell, b.name));
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
            }
            let mut cmd = b.command.clone();
            let mut buf = Vec::new();
            clap_complete::generate(shell, &mut cmd, b.name, &mut buf);
            let mut text = String::from_utf8(buf).context("a completion script is not UTF-8")?;
            if shell == Shell::Bash {
                text = fix_bash_subcommand_states(&text, b.name);
            }
            std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
            written.completions.push(path);
        }
    }
    written.man_pages.sort();
    Ok(written)
}

/// The command as its man page shows it: the package's name and version in the footer, no
/// date (the page is then the same for the same source: a reproducible package).
fn man_command(b: &Binary) -> clap::Command {
    b.command.clone().version(env!("CARGO_PKG_VERSION"))
}

/// clap_complete 4.6's bash script names a subcommand's state `hsc__log__subcmd__export` in
/// its word loop but `hsc__subcmd__log__subcmd__export` in the `case` arms that complete it
/// (the bin name's `-` escaped twice differently; clap-rs/clap#6421, open): for a bin name
/// with a hyphen, no subcommand's options ever complete. This spells the arms as the loop does.
pub fn fix_bash_subcommand_states(script: &str, bin: &str) -> String {
    let loop_name = bin.replace('-', "__");
    let arm_name = bin.replace('-', "__subcmd__");
    if loop_name == arm_name {
        return script.to_owned();
    }
    script.replace(
        &format!("{arm_name}__subcmd__"),
        &format!("{loop_name}__subcmd__"),
    )
}

fn list(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).with_context(|| format!("listing {}", dir.display()))? {
        v.push(e?.path());
    }
    Ok(v)
}
