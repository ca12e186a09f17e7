//! `--official`: the official Java lcm-spy, with the hsc types (and `--types DIR`) on its
//! classpath so it decodes the rig's messages. The official `lcm-gen -j` writes the Java
//! sources, `javac` compiles them against `lcm.jar`, `jar` packs `hsc_types.jar`, and
//! `lcm.spy.Spy` (the class the wheel's `lcm-spy` script starts) runs with all of it.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Output};

use anyhow::{Context, bail};

use crate::cli::InvalidInput;

use super::schemas::HSC_SCHEMA_FILES;

/// The jar `build_types_jar` writes.
pub const TYPES_JAR: &str = "hsc_types.jar";
/// lcm-spy's entry point (see `lcm-spy` in the lcm wheel: `exec java ... lcm.spy.Spy "$@"`).
pub const SPY_MAIN: &str = "lcm.spy.Spy";
/// Jars lcm-spy's charts need at run time, looked for beside lcm.jar and in /usr/share/java.
const SPY_RUNTIME_JARS: [&str; 3] = [
    "jchart2d-3.2.2.jar",
    "xmlgraphics-commons-1.3.1.jar",
    "jide-oss-2.9.7.jar",
];

/// Where the official tools are.
#[derive(Debug, Clone)]
pub struct OfficialTools {
    /// The official `lcm-gen` executable (writes the Java sources).
    pub lcm_gen: PathBuf,
    /// The official `lcm.jar` (lcm-spy itself, and the classpath the types compile against).
    pub lcm_jar: PathBuf,
}

fn env_path(var: &str) -> Option<PathBuf> {
    std::env::var_os(var)
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
}

/// The first `name` on PATH.
fn on_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

impl OfficialTools {
    /// lcm-gen from `$HSC_LCM_BIN`, else PATH; lcm.jar from `$HSC_LCM_JAR`, else
    /// `share/java/lcm.jar` beside the Python `lcm` package (asked of `$HSC_LCM_PYTHON`, the
    /// python beside lcm-gen, or python3), else the usual install prefixes.
    pub fn locate() -> anyhow::Result<Self> {
        let lcm_gen = match env_path("HSC_LCM_BIN") {
            Some(bin) => {
                let p = bin.join("lcm-gen");
                if !p.is_file() {
                    bail!("HSC_LCM_BIN is set but {} does not exist", p.display());
                }
                p
            }
            None => on_path("lcm-gen").context(
                "the official lcm-gen was not found: install it (python3 -m pip install \
                 lcm==1.5.3) and put it on PATH, or set HSC_LCM_BIN to its directory",
            )?,
        };
        let lcm_jar = match env_path("HSC_LCM_JAR") {
            Some(j) if j.is_file() => j,
            Some(j) => bail!("HSC_LCM_JAR is set but {} does not exist", j.display()),
            None => find_jar(&lcm_gen).context(
                "lcm.jar was not found (looked beside the Python lcm package and in \
                 /usr/local/share/java, /usr/share/java): set HSC_LCM_JAR",
            )?,
        };
        Ok(Self { lcm_gen, lcm_jar })
    }
}

fn find_jar(lcm_gen: &Path) -> Option<PathBuf> {
    let mut pythons: Vec<PathBuf> = Vec::new();
    pythons.extend(env_path("HSC_LCM_PYTHON"));
    if let Some(dir) = lcm_gen.parent() {
        pythons.push(dir.join("python3"));
        pythons.push(dir.join("python"));
    }
    pythons.push(PathBuf::from("python3"));
    let script = "import os, lcm; print(os.path.dirname(os.path.abspath(lcm.__file__)))";
    for py in pythons {
        let Ok(out) = Command::new(&py).args(["-c", script]).output() else {
            continue;
        };
        if !out.status.success() {
            continue;
        }
        let pkg = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
        // site-packages/lcm → site-packages/share/java/lcm.jar (the wheel's layout).
        if let Some(site) = pkg.parent() {
            let jar = site.join("share/java/lcm.jar");
            if jar.is_file() {
                return Some(jar);
            }
        }
    }
    let mut fixed = Vec::new();
    if let Some(prefix) = lcm_gen.parent().and_then(Path::parent) {
        fixed.push(prefix.join("share/java/lcm.jar"));
    }
    fixed.push(PathBuf::from("/usr/local/share/java/lcm.jar"));
    fixed.push(PathBuf::from("/usr/share/java/lcm.jar"));
    fixed.into_iter().find(|p| p.is_file())
}

fn run(cmd: &mut Command, what: &str) -> anyhow::Result<Output> {
    tracing::debug!("running {cmd:?}");
    let out = cmd
        .output()
        .with_context(|| format!("starting {what} ({:?})", cmd.get_program()))?;
    if !out.status.success() {
        bail!(
            "{what} failed ({}):\n{}{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(out)
}

fn collect(dir: &Path, ext: &str, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    for entry in std::fs::read_dir(dir)? {
        let path = entry?.path();
        if path.is_dir() {
            collect(&path, ext, out)?;
        } else if path.extension().is_some_and(|e| e == ext) {
            out.push(path);
        }
    }
    Ok(())
}

/// The schema files to hand lcm-gen: every `*.lcm` under `types`, then the embedded hsc ones
/// whose type the user files do not redefine (written under `scratch`).
fn schema_files(types: Option<&Path>, scratch: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut user = Vec::new();
    if let Some(dir) = types {
        collect(dir, "lcm", &mut user).with_context(|| format!("reading {}", dir.display()))?;
        user.sort();
    }
    let mut user_names = Vec::new();
    for path in &user {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let schema = lcm_gen::parse(&path.display().to_string(), &text)
            .map_err(|e| InvalidInput(format!("loading schemas: {e}")))?;
        user_names.extend(schema.structs.iter().map(|s| s.full_name()));
    }
    let hsc_dir = scratch.join("hsc");
    std::fs::create_dir_all(&hsc_dir).with_context(|| format!("creating {}", hsc_dir.display()))?;
    let mut files = user;
    for (name, text) in HSC_SCHEMA_FILES {
        let full = format!("hsc.{}", name.trim_end_matches(".lcm"));
        if user_names.contains(&full) {
            tracing::info!("{full}: using the definition from --types");
            continue;
        }
        let p = hsc_dir.join(name);
        std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))?;
        files.push(p);
    }
    Ok(files)
}

/// Generates, compiles and packs the Java types into `out_dir/hsc_types.jar` (created if
/// needed); returns the jar's path.
pub fn build_types_jar(
    tools: &OfficialTools,
    types: Option<&Path>,
    out_dir: &Path,
) -> anyhow::Result<PathBuf> {
    let scratch = tempfile::tempdir().context("creating a scratch directory")?;
    let schemas = schema_files(types, &scratch.path().join("lcm"))?;
    let java_dir = scratch.path().join("java");
    let classes = scratch.path().join("classes");
    for d in [&java_dir, &classes] {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    run(
        Command::new(&tools.lcm_gen)
            .arg("-j")
            .arg("--jpath")
            .arg(&java_dir)
            .args(&schemas),
        "lcm-gen -j",
    )?;
    let mut sources = Vec::new();
    collect(&java_dir, "java", &mut sources).context("listing the generated Java sources")?;
    if sources.is_empty() {
        bail!("lcm-gen -j wrote no Java sources");
    }
    sources.sort();
    run(
        Command::new(java_tool("javac"))
            .arg("-nowarn")
            .arg("-cp")
            .arg(&tools.lcm_jar)
            .arg("-d")
            .arg(&classes)
            .args(&sources),
        "javac",
    )?;
    std::fs::create_dir_all(out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let jar = out_dir.join(TYPES_JAR);
    run(
        Command::new(java_tool("jar"))
            .arg("cf")
            .arg(&jar)
            .arg("-C")
            .arg(&classes)
            .arg("."),
        "jar",
    )?;
    tracing::info!(
        "built {} ({} types, compiled against {})",
        jar.display(),
        sources.len(),
        tools.lcm_jar.display()
    );
    Ok(jar)
}

/// `$JAVA_HOME/bin/NAME` when JAVA_HOME is set, else NAME from PATH.
fn java_tool(name: &str) -> PathBuf {
    env_path("JAVA_HOME")
        .map(|h| h.join("bin").join(name))
        .filter(|p| p.is_file())
        .unwrap_or_else(|| PathBuf::from(name))
}

/// The classpath lcm-spy runs with: lcm.jar, its chart jars when present, the types jar.
pub fn spy_classpath(tools: &OfficialTools, types_jar: &Path) -> anyhow::Result<OsString> {
    let mut parts = vec![tools.lcm_jar.clone()];
    let beside = tools.lcm_jar.parent().map(Path::to_path_buf);
    for name in SPY_RUNTIME_JARS {
        let found = beside
            .iter()
            .map(|d| d.join(name))
            .chain([Path::new("/usr/share/java").join(name)])
            .find(|p| p.is_file());
        match found {
            Some(p) => parts.push(p),
            None => tracing::warn!("{name} not found beside lcm.jar: lcm-spy's charts may fail"),
        }
    }
    parts.push(types_jar.to_path_buf());
    std::env::join_paths(parts).context("building the classpath")
}

/// Builds the types jar in a temporary directory and runs lcm-spy on `url` until it exits.
pub fn run_official_spy(types: Option<&Path>, url: &str) -> anyhow::Result<ExitCode> {
    let tools = OfficialTools::locate()?;
    let dir = tempfile::tempdir().context("creating a directory for the types jar")?;
    let jar = build_types_jar(&tools, types, dir.path())?;
    let cp = spy_classpath(&tools, &jar)?;
    // What the wheel's lcm-spy script passes (LCM_JVM_OPT overrides the heap options there too).
    let jvm_opts = std::env::var("LCM_JVM_OPT").unwrap_or_else(|_| "-Xmx128m -Xms64m".into());
    let mut cmd = Command::new(java_tool("java"));
    cmd.arg("-Djava.net.preferIPv4Stack=true")
        .args(jvm_opts.split_whitespace())
        .arg("-ea")
        .arg("-cp")
        .arg(&cp)
        .arg(SPY_MAIN)
        .arg(format!("--lcm-url={url}"));
    if std::env::var_os("DISPLAY").is_none() && std::env::var_os("WAYLAND_DISPLAY").is_none() {
        // Swing then dies with a HeadlessException after the types are found; say why up front.
        tracing::warn!(
            "neither DISPLAY nor WAYLAND_DISPLAY is set: lcm-spy is a GUI and needs one"
        );
    }
    tracing::info!("starting the official lcm-spy on {url}");
    let status = cmd
        .status()
        .with_context(|| format!("starting java ({})", SPY_MAIN))?;
    // Keep the jar until lcm-spy is gone.
    drop(dir);
    Ok(match status.code() {
        Some(0) => ExitCode::SUCCESS,
        Some(c) => {
            tracing::warn!("lcm-spy exited with {c}");
            ExitCode::from(1)
        }
        None => ExitCode::from(1),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn user_types_shadow_the_embedded_ones() {
        let Ok(tmp) = tempfile::tempdir() else {
            panic!("tempdir")
        };
        let types = tmp.path().join("types");
        std::fs::create_dir_all(types.join("sub")).unwrap_or_default();
        std::fs::write(
            types.join("sub/estop_t.lcm"),
            "package hsc; struct estop_t { int64_t utime; }",
        )
        .unwrap_or_default();
        std::fs::write(types.join("mine.lcm"), "struct mine_t { double x; }").unwrap_or_default();
        let files = schema_files(Some(&types), &tmp.path().join("scratch"));
        let Ok(files) = files else {
            panic!("{files:?}")
        };
        let names: Vec<String> = files
            .iter()
            .map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
            .map(Option::unwrap_or_default)
            .collect();
        assert_eq!(names[..2], ["mine.lcm", "estop_t.lcm"]);
        assert_eq!(names.len(), 2 + HSC_SCHEMA_FILES.len() - 1);
        assert_eq!(names.iter().filter(|n| *n == "estop_t.lcm").count(), 1);
        assert!(
            files[2..]
                .iter()
                .all(|p| p.starts_with(tmp.path().join("scratch/hsc")))
        );
    }

    #[test]
    fn a_bad_user_schema_is_invalid_input() {
        let Ok(tmp) = tempfile::tempdir() else {
            panic!("tempdir")
        };
        std::fs::write(tmp.path().join("bad.lcm"), "struct x {\n  int32_t ;\n}")
            .unwrap_or_default();
        let e = schema_files(Some(tmp.path()), &tmp.path().join("s"));
        let Err(e) = e else { panic!("accepted") };
        assert_eq!(crate::cli::exit_for(&e), crate::cli::Exit::InvalidInput);
        assert!(format!("{e:#}").contains("bad.lcm:2"), "{e:#}");
    }
}
