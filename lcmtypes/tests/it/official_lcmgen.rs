//! The `hsc` schemas pass the official lcm-gen 1.5.3 unchanged, and what it emits builds:
//! C with gcc against the official headers, Python byte-compiled and round-tripped with the
//! official interpreter, Java with javac against `lcm.jar`.

use crate::common::{SCHEMAS, lcm_gen, lcm_python, required_path, run_ok, schema_path};
use std::path::Path;
use std::process::Command;

/// One `lcm-gen -d` member line: (type, name, dimensions text).
fn members(name: &str) -> (String, Vec<(String, String)>) {
    let out = run_ok(
        Command::new(lcm_gen()).arg("-d").arg(schema_path(name)),
        &format!("lcm-gen -d {name}"),
    );
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header = lines.next().unwrap_or_default().to_owned();
    let fields = lines
        .map(|l| {
            let mut parts = l.split_whitespace();
            let ty = parts.next().unwrap_or_default().to_owned();
            let member = parts.next().unwrap_or_default().to_owned();
            (ty, member)
        })
        .collect();
    (header, fields)
}

#[test]
fn every_channel_has_a_conforming_schema() {
    for (channel, name) in SCHEMAS {
        assert!(
            channel.len() <= 63,
            "channel {channel} longer than 63 bytes"
        );
        let (header, fields) = members(name);
        assert!(
            header.starts_with(&format!("struct hsc.{name} ")),
            "{name}.lcm must define struct hsc.{name}, lcm-gen -d says {header:?}"
        );
        assert!(!fields.is_empty(), "{name} has no members");
        assert_eq!(
            fields[0],
            ("int64_t".to_owned(), "utime".to_owned()),
            "{name}: the first member must be int64_t utime"
        );
        assert!(
            fields
                .iter()
                .any(|(ty, m)| ty == "int64_t" && (m == "seq" || m == "tick")),
            "{name}: needs an int64_t seq or tick"
        );
        for (_, member) in &fields {
            // lcm-gen 1.5.3 corrupts its heap near 127 characters; keep far below.
            assert!(member.len() <= 63, "{name}.{member}: member name too long");
        }
    }
}

#[test]
fn the_schema_list_is_every_file_in_hsc() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("hsc");
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .expect("lcmtypes/hsc")
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            name.strip_suffix(".lcm").map(str::to_owned)
        })
        .collect();
    on_disk.sort();
    let mut listed: Vec<String> = SCHEMAS.iter().map(|(_, n)| (*n).to_owned()).collect();
    listed.sort();
    assert_eq!(listed, on_disk, "common::SCHEMAS must list every hsc/*.lcm");
}

#[test]
fn official_lcmgen_output_compiles_in_c_python_and_java() {
    let _heavy = crate::common::serial();
    let include = required_path("HSC_LCM_INCLUDE");
    let jar = required_path("HSC_LCM_JAR");
    let python = lcm_python();
    let tmp = tempfile::tempdir().expect("temp dir");
    let (c_dir, py_dir, java_dir, class_dir) = (
        tmp.path().join("c"),
        tmp.path().join("py"),
        tmp.path().join("java"),
        tmp.path().join("classes"),
    );
    for d in [&c_dir, &py_dir, &java_dir, &class_dir] {
        std::fs::create_dir_all(d).expect("create output dir");
    }

    for (_, name) in SCHEMAS {
        // One call per file: lcm-gen 1.5.3 leaks the `package` directive across files.
        run_ok(
            Command::new(lcm_gen())
                .args(["-p", "-c", "-j"])
                .arg("--ppath")
                .arg(&py_dir)
                .arg("--c-cpath")
                .arg(&c_dir)
                .arg("--c-hpath")
                .arg(&c_dir)
                .arg("--jpath")
                .arg(&java_dir)
                .arg(schema_path(name)),
            &format!("lcm-gen -p -c -j {name}.lcm"),
        );
        compile_c(&c_dir, &include, name);
        let py = py_dir.join("hsc").join(format!("{name}.py"));
        run_ok(
            Command::new(&python).args(["-m", "py_compile"]).arg(&py),
            &format!("py_compile {}", py.display()),
        );
    }

    let java_files: Vec<_> = SCHEMAS
        .iter()
        .map(|(_, name)| java_dir.join("hsc").join(format!("{name}.java")))
        .collect();
    run_ok(
        Command::new("javac")
            .arg("-cp")
            .arg(&jar)
            .arg("-d")
            .arg(&class_dir)
            .args(&java_files),
        "javac of the generated Java",
    );
    for (_, name) in SCHEMAS {
        let class = class_dir.join("hsc").join(format!("{name}.class"));
        assert!(class.exists(), "javac produced no {}", class.display());
    }

    python_round_trip(&python, &py_dir);
}

/// gcc -c of one generated C file against the official headers, warnings as errors.
fn compile_c(c_dir: &Path, include: &Path, name: &str) {
    let src = c_dir.join(format!("hsc_{name}.c"));
    assert!(src.exists(), "lcm-gen -c produced no {}", src.display());
    run_ok(
        Command::new("gcc")
            .args(["-std=gnu99", "-Wall", "-Wextra", "-Werror", "-c"])
            .arg("-I")
            .arg(include)
            .arg("-I")
            .arg(c_dir)
            .arg(&src)
            .arg("-o")
            .arg(c_dir.join(format!("hsc_{name}.o"))),
        &format!("gcc -c hsc_{name}.c"),
    );
}

/// Imports every generated Python type, fills its preview array, encodes, decodes and
/// re-encodes: the generated code must not just parse but work.
fn python_round_trip(python: &Path, py_dir: &Path) {
    let names: Vec<_> = SCHEMAS.iter().map(|(_, n)| format!("'{n}'")).collect();
    let script = format!(
        r#"
import importlib
for name in [{list}]:
    cls = getattr(importlib.import_module('hsc.' + name), name)
    m = cls()
    if hasattr(m, 'preview_angle_rad'):
        m.n = 3
        m.preview_angle_rad = [0.1, -0.2, 0.3]
    data = m.encode()
    assert data[:8] == cls._get_packed_fingerprint(), name
    back = cls.decode(data)
    assert back.encode() == data, name
    if hasattr(m, 'preview_angle_rad'):
        assert list(back.preview_angle_rad) == [0.1, -0.2, 0.3], name
print('ok', len([{list}]))
"#,
        list = names.join(", ")
    );
    let out = run_ok(
        Command::new(python)
            .arg("-c")
            .arg(script)
            .env("PYTHONPATH", py_dir),
        "python round trip of the generated types",
    );
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        format!("ok {}", SCHEMAS.len())
    );
}
