//! The rig PC's package: the man pages and completions hsc-pkg generates (parsed and run, not
//! just present), the systemd unit under `systemd-analyze verify`, and the Debian package
//! scripts/package-deb builds from the already-built debug binaries (`dpkg-deb --contents`,
//! `--info`, the files it installs). No bus, no network namespace.
//!
//! It needs every shipped binary built beside hsc-pkg (`cargo build --workspace`, as
//! scripts/test does) and systemd-analyze, groff, bash and dpkg-deb on the machine: a missing
//! one fails the test, saying which.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use hsc_pkg::{Binary, binaries};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn bin_dir() -> PathBuf {
    Path::new(env!("CARGO_BIN_EXE_hsc-pkg"))
        .parent()
        .unwrap_or_else(|| panic!("hsc-pkg has a folder"))
        .to_path_buf()
}

fn run(cmd: &mut Command, what: &str) -> Output {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot run it ({e}); is it installed?"));
    assert!(
        out.status.success(),
        "{what} failed ({}):\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn text(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// hsc-pkg's output for the whole set, in a fresh folder.
fn generated() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    run(
        Command::new(env!("CARGO_BIN_EXE_hsc-pkg"))
            .arg("--out")
            .arg(dir.path())
            .arg("-q"),
        "hsc-pkg",
    );
    dir
}

/// A command's visible long options (with clap's --help/--version) and visible subcommands.
fn surface(cmd: &clap::Command) -> (Vec<String>, Vec<clap::Command>) {
    let mut c = cmd.clone();
    c.build();
    let longs = c
        .get_arguments()
        .filter(|a| !a.is_hide_set())
        .filter_map(|a| a.get_long().map(str::to_owned))
        .collect();
    let subs = c
        .get_subcommands()
        .filter(|s| !s.is_hide_set() && s.get_name() != "help")
        .cloned()
        .collect();
    (longs, subs)
}

/// roff escapes `-` as `\-`.
fn roff(s: &str) -> String {
    s.replace('-', "\\-")
}

/// The text of a man page's section `.SH NAME` up to the next `.SH`.
fn section<'a>(page: &'a str, name: &str) -> &'a str {
    let head = format!(".SH {name}\n");
    let Some((_, rest)) = page.split_once(&head) else {
        return "";
    };
    rest.split("\n.SH ").next().unwrap_or("")
}

fn check_man_page(dir: &Path, page_name: &str, cmd: &clap::Command) {
    let path = dir.join("man/man1").join(format!("{page_name}.1"));
    let page = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        page.contains(&format!(".TH {page_name} 1 ")),
        "{}: no .TH title",
        path.display()
    );
    assert!(
        section(&page, "NAME").starts_with(&roff(page_name)),
        "{}: NAME section",
        path.display()
    );
    // groff reads it without a warning (-ww: all of them; -z: no output).
    let out = run(
        // -k: preconv, as man(1) runs it (the pages are UTF-8: ε, θ, N·m).
        Command::new("groff")
            .args(["-k", "-man", "-Tutf8", "-ww", "-z"])
            .arg(&path),
        "groff",
    );
    assert!(
        out.stderr.is_empty(),
        "{}: groff warns: {}",
        path.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let (longs, subs) = surface(cmd);
    let options = section(&page, "OPTIONS");
    for l in &longs {
        assert!(
            options.contains(&format!("\\fB\\-\\-{}\\fR", roff(l))),
            "{}: --{l} is not in OPTIONS",
            path.display()
        );
    }
    let listed = section(&page, "SUBCOMMANDS");
    for s in &subs {
        let sub_page = format!("{page_name}-{}", s.get_name());
        assert!(
            listed.contains(&format!("{}(1)", roff(&sub_page))),
            "{}: {sub_page}(1) is not in SUBCOMMANDS",
            path.display()
        );
        check_man_page(dir, &sub_page, s);
    }
}

/// Runs bash's completion of `bin` for `words` (the last one is the word being completed).
fn bash_complete(script: &Path, bin: &str, words: &[&str]) -> BTreeSet<String> {
    let quoted: Vec<String> = words.iter().map(|w| format!("'{w}'")).collect();
    let prog = format!(
        "set -e\nsource '{script}'\n\
         f=$(complete -p {bin} | sed -n 's/.* -F \\([^ ]*\\) .*/\\1/p')\n\
         [ -n \"$f\" ] || {{ echo 'no complete -F for {bin}' >&2; exit 1; }}\n\
         COMP_WORDS=({bin} {w})\nCOMP_CWORD={cword}\n\
         \"$f\" {bin} {cur} {prev}\nprintf '%s\\n' \"${{COMPREPLY[@]}}\"\n",
        script = script.display(),
        w = quoted.join(" "),
        cword = words.len(),
        cur = quoted.last().map_or("''", String::as_str),
        prev = if words.len() >= 2 {
            quoted[words.len() - 2].clone()
        } else {
            bin.to_owned()
        },
    );
    let out = run(Command::new("bash").arg("-c").arg(prog), "bash completion");
    text(&out).lines().map(str::to_owned).collect()
}

fn check_bash(dir: &Path, b: &Binary) {
    let script = dir.join(hsc_pkg::Layout::completion(
        clap_complete::Shell::Bash,
        b.name,
    ));
    run(Command::new("bash").arg("-n").arg(&script), "bash -n");
    let (longs, subs) = surface(&b.command);
    let top = bash_complete(&script, b.name, &["--"]);
    for l in &longs {
        assert!(
            top.contains(&format!("--{l}")),
            "{}: `{} --<TAB>` lacks --{l}: {top:?}",
            b.name,
            b.name
        );
    }
    if !subs.is_empty() {
        let names = bash_complete(&script, b.name, &[""]);
        for s in &subs {
            assert!(
                names.contains(s.get_name()),
                "{}: `<TAB>` lacks {}: {names:?}",
                b.name,
                s.get_name()
            );
            let (sub_longs, _) = surface(s);
            let got = bash_complete(&script, b.name, &[s.get_name(), "--"]);
            for l in &sub_longs {
                assert!(
                    got.contains(&format!("--{l}")),
                    "{}: `{} {} --<TAB>` lacks --{l}: {got:?}",
                    b.name,
                    b.name,
                    s.get_name()
                );
            }
        }
    }
}

fn check_zsh(dir: &Path, b: &Binary) {
    let path = dir.join(hsc_pkg::Layout::completion(
        clap_complete::Shell::Zsh,
        b.name,
    ));
    let script =
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        script.starts_with(&format!("#compdef {}\n", b.name)),
        "{}: no #compdef line",
        path.display()
    );
    // An option spec is '--NAME[help]' (a flag) or '--NAME=[help]:…' (with a value).
    let specs = |longs: &[String], what: &str| {
        for l in longs {
            assert!(
                script.contains(&format!("--{l}[")) || script.contains(&format!("--{l}=[")),
                "{}: no spec for --{l} ({what})",
                path.display()
            );
        }
    };
    let (longs, subs) = surface(&b.command);
    specs(&longs, b.name);
    for s in &subs {
        assert!(
            script.contains(&format!("'{}:", s.get_name())),
            "{}: subcommand {} is not described",
            path.display(),
            s.get_name()
        );
        specs(&surface(s).0, s.get_name());
    }
}

fn check_fish(dir: &Path, b: &Binary) {
    let path = dir.join(hsc_pkg::Layout::completion(
        clap_complete::Shell::Fish,
        b.name,
    ));
    let script =
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    // Every `complete -c BIN …` line: its condition (-n "…") and its long option (-l NAME).
    let head = format!("complete -c {} ", b.name);
    let lines: Vec<(Option<String>, Option<String>, &str)> = script
        .lines()
        .filter(|l| l.starts_with(&head))
        .map(|l| {
            let cond = l
                .split_once("-n \"")
                .and_then(|(_, r)| r.split_once('"'))
                .map(|(c, _)| c.to_owned());
            let toks: Vec<&str> = l.split_whitespace().collect();
            let long = toks
                .windows(2)
                .find(|w| w[0] == "-l")
                .map(|w| w[1].to_owned());
            (cond, long, l)
        })
        .collect();
    assert!(!lines.is_empty(), "{}: no complete lines", path.display());
    let (longs, subs) = surface(&b.command);
    let fn_base = format!("__fish_{}", b.name.replace('-', "_"));
    for l in &longs {
        assert!(
            lines.iter().any(|(c, lo, _)| lo.as_deref() == Some(l)
                && c.as_deref().is_none_or(|c| c.contains("needs_command"))),
            "{}: no top-level -l {l}",
            path.display()
        );
    }
    for s in &subs {
        let when = format!("{fn_base}_using_subcommand {}", s.get_name());
        assert!(
            lines.iter().any(
                |(c, _, l)| c.as_deref() == Some(&format!("{fn_base}_needs_command"))
                    && l.contains(&format!("-a \"{}\"", s.get_name()))
            ),
            "{}: subcommand {} is not offered",
            path.display(),
            s.get_name()
        );
        for l in &surface(s).0 {
            assert!(
                lines.iter().any(|(c, lo, _)| lo.as_deref() == Some(l)
                    && c.as_deref().is_some_and(|c| c.starts_with(&when))),
                "{}: no -l {l} for {}",
                path.display(),
                s.get_name()
            );
        }
    }
}

#[test]
fn every_binary_gets_a_man_page_and_bash_zsh_fish_completions_that_name_its_options() {
    let dir = generated();
    let bins = binaries();
    assert_eq!(
        bins.iter().map(|b| b.name).collect::<Vec<_>>(),
        [
            "hscd",
            "hsc-sim",
            "hsc-intent",
            "hsc-log",
            "hsc-spy",
            "hsc-trial",
            "hsc-bridge-emu",
            "hsc-calibrate",
            "hsc-drive",
            "hsc-view",
            "hsc-replay"
        ]
    );
    for b in &bins {
        check_man_page(dir.path(), b.name, &b.command);
        check_bash(dir.path(), b);
        check_zsh(dir.path(), b);
        check_fish(dir.path(), b);
    }
    // Spot checks that the surface is the real one, not an empty command.
    let page = |n: &str| {
        std::fs::read_to_string(dir.path().join(format!("man/man1/{n}.1")))
            .unwrap_or_else(|e| panic!("{n}: {e}"))
    };
    assert!(page("hscd").contains("\\fB\\-\\-rt\\-cpu\\fR"));
    assert!(page("hsc-calibrate-nominal").contains("\\fB\\-\\-out\\fR"));
    assert!(page("hsc-trial-run").contains("\\fB\\-\\-start\\-daemon\\fR"));
}

#[test]
fn the_bash_fix_spells_the_case_arms_as_the_word_loop_does() {
    let mut cmd = clap::Command::new("my-app").subcommand(
        clap::Command::new("thunder").arg(clap::Arg::new("lightning").long("lightning")),
    );
    let mut buf = Vec::new();
    clap_complete::generate(clap_complete::Shell::Bash, &mut cmd, "my-app", &mut buf);
    let raw = String::from_utf8(buf).unwrap_or_else(|e| panic!("{e}"));
    let fixed = hsc_pkg::fix_bash_subcommand_states(&raw, "my-app");
    assert!(fixed.contains("cmd=\"my__app__subcmd__thunder\""));
    assert!(
        fixed.contains("\n        my__app__subcmd__thunder)"),
        "{fixed}"
    );
    assert!(!fixed.contains("my__subcmd__app"), "{fixed}");
    // A name without a hyphen is left alone.
    assert_eq!(hsc_pkg::fix_bash_subcommand_states(&raw, "myapp"), raw);
}

#[test]
fn systemd_analyze_verifies_the_unit() {
    // The unit as shipped, with ExecStart's /usr/bin/hscd pointed at the built binary (verify
    // checks that it exists) and man:hscd(1) found in the generated pages (verify runs `man`).
    let unit = std::fs::read_to_string(repo().join("packaging/hscd.service"))
        .unwrap_or_else(|e| panic!("packaging/hscd.service: {e}"));
    assert!(unit.contains("ExecStart=/usr/bin/hscd "), "{unit}");
    for line in [
        "Type=exec",
        "Restart=on-failure",
        "LimitRTPRIO=80",
        "LimitMEMLOCK=infinity",
        "SupplementaryGroups=dialout",
    ] {
        assert!(unit.lines().any(|l| l == line), "the unit lacks {line}");
    }
    // hscd arms only on ARM: the flag that arms by itself is never in the unit.
    let exec = unit
        .lines()
        .find(|l| l.starts_with("ExecStart="))
        .unwrap_or_else(|| panic!("no ExecStart"));
    assert!(!exec.contains("--sim-scenario"), "{exec}");
    let defaults = std::fs::read_to_string(repo().join("packaging/hscd.default"))
        .unwrap_or_else(|e| panic!("packaging/hscd.default: {e}"));
    assert!(
        defaults
            .lines()
            .filter(|l| !l.trim_start().starts_with('#'))
            .all(|l| !l.contains("--sim-scenario")),
        "{defaults}"
    );
    let hscd = bin_dir().join("hscd");
    assert!(
        hscd.is_file(),
        "{} is missing: cargo build --workspace first",
        hscd.display()
    );
    let dir = generated();
    let path = dir.path().join("hscd.service");
    std::fs::write(
        &path,
        unit.replace("/usr/bin/hscd", &hscd.display().to_string()),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let out = run(
        Command::new("systemd-analyze")
            .arg("verify")
            .arg(&path)
            .env("MANPATH", dir.path().join("man")),
        "systemd-analyze verify",
    );
    // Warnings (an unknown key, a bad value) do not fail verify: none may be printed.
    assert!(
        out.stderr.is_empty() && out.stdout.is_empty(),
        "systemd-analyze verify: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn the_deb_holds_the_binaries_pages_completions_unit_conffiles_and_examples() {
    let out_dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let built = run(
        Command::new(repo().join("scripts/package-deb"))
            .arg("--bin-dir")
            .arg(bin_dir())
            .arg("--out")
            .arg(out_dir.path())
            .args(["--compression", "gzip", "--level", "1"]),
        "scripts/package-deb",
    );
    let deb = PathBuf::from(text(&built).trim());
    let arch = text(&run(
        Command::new("dpkg").arg("--print-architecture"),
        "dpkg",
    ))
    .trim()
    .to_owned();
    let version = env!("CARGO_PKG_VERSION");
    assert_eq!(
        deb.file_name().and_then(|n| n.to_str()),
        Some(format!("hsc-rig_{version}_{arch}.deb").as_str())
    );

    // The control fields and the conffiles.
    let field = |f: &str| {
        text(&run(
            Command::new("dpkg-deb").args(["-f"]).arg(&deb).arg(f),
            "dpkg-deb -f",
        ))
        .trim()
        .to_owned()
    };
    assert_eq!(field("Package"), "hsc-rig");
    assert_eq!(field("Version"), version);
    assert_eq!(field("Architecture"), arch);
    assert!(field("Depends").contains("libc6"), "{}", field("Depends"));
    let conffiles = text(&run(
        Command::new("dpkg-deb")
            .args(["--info"])
            .arg(&deb)
            .arg("conffiles"),
        "dpkg-deb --info conffiles",
    ));
    assert_eq!(
        conffiles.lines().collect::<BTreeSet<_>>(),
        BTreeSet::from(["/etc/default/hscd", "/etc/hsc/hscd.toml"])
    );
    let info = text(&run(
        Command::new("dpkg-deb").arg("--info").arg(&deb),
        "dpkg-deb --info",
    ));
    assert!(
        info.contains(" conffiles") && info.contains(" control"),
        "{info}"
    );

    // Every expected path, root-owned, with Debian's modes; nothing in /usr/local.
    let listing = text(&run(
        Command::new("dpkg-deb").arg("--contents").arg(&deb),
        "dpkg-deb --contents",
    ));
    let mut paths = BTreeSet::new();
    for line in listing.lines() {
        let cols: Vec<&str> = line.split_whitespace().collect();
        assert!(cols.len() >= 6, "{line}");
        assert_eq!(cols[1], "root/root", "{line}");
        let path = cols[5].trim_start_matches('.').to_owned();
        let mode = cols[0];
        let want = if mode.starts_with('d') {
            "drwxr-xr-x"
        } else if path.starts_with("/usr/bin/") {
            "-rwxr-xr-x"
        } else {
            "-rw-r--r--"
        };
        assert_eq!(mode, want, "{line}");
        assert!(!path.starts_with("/usr/local"), "{line}");
        paths.insert(path);
    }
    let mut expected = vec![
        "/lib/systemd/system/hscd.service".to_owned(),
        "/etc/hsc/hscd.toml".to_owned(),
        "/etc/default/hscd".to_owned(),
        "/usr/share/doc/hsc-rig/copyright".to_owned(),
        "/usr/share/doc/hsc-rig/changelog.gz".to_owned(),
        "/usr/share/doc/hsc-rig/examples/hscd.default.toml".to_owned(),
        "/usr/share/doc/hsc-rig/examples/hardware/hscd-emu.toml".to_owned(),
        "/usr/share/doc/hsc-rig/examples/hardware/nominal-calibration.toml".to_owned(),
        "/usr/share/doc/hsc-rig/examples/protocols/paper.toml".to_owned(),
    ];
    for b in binaries() {
        let n = b.name;
        expected.push(format!("/usr/bin/{n}"));
        expected.push(format!("/usr/share/man/man1/{n}.1.gz"));
        for s in surface(&b.command).1 {
            expected.push(format!("/usr/share/man/man1/{n}-{}.1.gz", s.get_name()));
        }
        expected.push(format!("/usr/share/bash-completion/completions/{n}"));
        expected.push(format!("/usr/share/zsh/vendor-completions/_{n}"));
        expected.push(format!("/usr/share/fish/vendor_completions.d/{n}.fish"));
    }
    for e in &expected {
        assert!(paths.contains(e), "the package lacks {e}:\n{listing}");
    }
    assert!(
        !paths.iter().any(|p| p.ends_with("/hsc-pkg")),
        "hsc-pkg is not shipped"
    );

    // What it installs works: extracted, the man pages are gzip files, the binaries run, the
    // shipped configs load, the unit is the repository's.
    // Only what is checked (the disk of a CI machine is not large).
    let root = out_dir.path().join("root");
    std::fs::create_dir_all(&root).unwrap_or_else(|e| panic!("{e}"));
    let mut tar = Command::new("dpkg-deb")
        .arg("--fsys-tarfile")
        .arg(&deb)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("dpkg-deb --fsys-tarfile: {e}"));
    let stdout = tar
        .stdout
        .take()
        .unwrap_or_else(|| panic!("dpkg-deb --fsys-tarfile: no stdout"));
    run(
        Command::new("tar")
            .arg("-x")
            .arg("-C")
            .arg(&root)
            .args([
                "./usr/bin/hsc-log",
                "./usr/bin/hscd",
                "./usr/share/man/man1/hscd.1.gz",
                "./usr/share/doc/hsc-rig/changelog.gz",
                "./usr/share/doc/hsc-rig/examples/hardware/hscd-emu.toml",
                "./etc/hsc/hscd.toml",
                "./lib/systemd/system/hscd.service",
            ])
            .stdin(stdout),
        "tar -x (the package's files)",
    );
    let status = tar
        .wait()
        .unwrap_or_else(|e| panic!("dpkg-deb --fsys-tarfile: {e}"));
    assert!(status.success(), "dpkg-deb --fsys-tarfile: {status}");
    run(
        Command::new("gzip")
            .arg("-t")
            .arg(root.join("usr/share/man/man1/hscd.1.gz"))
            .arg(root.join("usr/share/doc/hsc-rig/changelog.gz")),
        "gzip -t",
    );
    let v = text(&run(
        Command::new(root.join("usr/bin/hsc-log")).arg("--version"),
        "hsc-log --version",
    ));
    assert_eq!(v.trim(), format!("hsc-log {version}"));
    for cfg in [
        "etc/hsc/hscd.toml",
        "usr/share/doc/hsc-rig/examples/hardware/hscd-emu.toml",
    ] {
        let printed = text(&run(
            Command::new(root.join("usr/bin/hscd"))
                .arg("--config")
                .arg(root.join(cfg))
                .arg("--print-config")
                .env_remove("HSC_CALIBRATION")
                .env_remove("LCM_DEFAULT_URL"),
            "hscd --print-config",
        ));
        assert!(printed.contains("[drivers]"), "{cfg}: {printed}");
    }
    assert_eq!(
        std::fs::read(root.join("lib/systemd/system/hscd.service")).ok(),
        std::fs::read(repo().join("packaging/hscd.service")).ok()
    );
    assert_eq!(
        std::fs::read(root.join("etc/hsc/hscd.toml")).ok(),
        std::fs::read(repo().join("daemon/config/hscd.default.toml")).ok()
    );
}
