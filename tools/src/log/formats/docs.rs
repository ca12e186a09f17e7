//! Member comments of the schemas (the lcm-gen IR's `doc`), for JSON Schema descriptions and
//! plot axis units. The decoder's registry keeps only the wire layout, so the schema text is
//! parsed again here: the built-in `hsc` files (the same list the registry embeds; a test checks
//! both against `lcmtypes/hsc/`) and every `*.lcm` under `--types DIR`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use lcm_gen::ir::Schema;

macro_rules! hsc_schemas {
    ($($f:literal),* $(,)?) => {
        &[$((concat!("hsc/", $f), include_str!(concat!("../../../../lcmtypes/hsc/", $f)))),*]
    };
}

/// `(file, text)` of every `lcmtypes/hsc/*.lcm`.
pub(crate) const HSC_FILES: &[(&str, &str)] = hsc_schemas![
    "authority_t.lcm",
    "automation_intent_t.lcm",
    "estop_t.lcm",
    "event_t.lcm",
    "human_intent_t.lcm",
    "road_torque_t.lcm",
    "sim_human_t.lcm",
    "status_t.lcm",
    "trial_cmd_t.lcm",
    "vehicle_state_t.lcm",
    "wheel_state_t.lcm",
];

/// Comments by type and member: `("hsc.authority_t", "k_a_nm_per_rad")`.
#[derive(Debug, Default, Clone)]
pub struct Docs {
    members: HashMap<(String, String), String>,
    types: HashMap<String, String>,
}

impl Docs {
    /// The built-in schemas' comments, overridden by those under `dir` (as the registry lets a
    /// user type replace a built-in one). Unparsable files are skipped: the registry has
    /// already reported them, and comments are only descriptions.
    pub fn load(dir: Option<&Path>) -> Docs {
        let mut docs = Docs::default();
        for (file, text) in HSC_FILES {
            if let Ok(s) = lcm_gen::parse(file, text) {
                docs.add(&s);
            }
        }
        if let Some(dir) = dir {
            let mut files = Vec::new();
            collect(dir, &mut files);
            files.sort();
            for path in files {
                let Ok(text) = std::fs::read_to_string(&path) else {
                    continue;
                };
                if let Ok(s) = lcm_gen::parse(&path.display().to_string(), &text) {
                    docs.add(&s);
                }
            }
        }
        docs
    }

    fn add(&mut self, schema: &Schema) {
        for st in &schema.structs {
            let full = st.full_name();
            if let Some(d) = &st.doc {
                self.types.insert(full.clone(), d.clone());
            }
            for m in &st.members {
                if let Some(d) = &m.doc {
                    self.members
                        .insert((full.clone(), m.name.clone()), d.clone());
                }
            }
        }
    }

    /// The comment of member `member` of type `ty`.
    pub fn member(&self, ty: &str, member: &str) -> Option<&str> {
        self.members
            .get(&(ty.to_owned(), member.to_owned()))
            .map(String::as_str)
    }

    /// The comment above a struct.
    pub fn type_doc(&self, ty: &str) -> Option<&str> {
        self.types.get(ty).map(String::as_str)
    }
}

fn collect(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in rd.flatten() {
        let path = entry.path();
        if path.is_dir() {
            collect(&path, out);
        } else if path.extension().is_some_and(|e| e == "lcm") {
            out.push(path);
        }
    }
}

/// The unit a member's comment or name gives: our schemas end a member's first sentence with
/// `, UNIT.` (`Automation stiffness K_A(k+1) after the step, N*m/rad.`); failing that, the
/// units-in-names convention (`_rad`, `_nm`, `_m_s`, `utime`).
pub fn unit(doc: Option<&str>, member: &str) -> Option<String> {
    if let Some(doc) = doc {
        let first = doc.split(". ").next().unwrap_or(doc);
        let first = first.lines().collect::<Vec<_>>().join(" ");
        for seg in first.split(',').skip(1) {
            let seg = seg.trim().trim_end_matches('.').trim_end_matches(';');
            let looks = !seg.is_empty()
                && seg.len() <= 16
                && !seg.contains(' ')
                && seg
                    .chars()
                    .next()
                    .is_some_and(|c| c.is_ascii_alphabetic() || c == 'µ');
            if looks && !matches!(seg, "or" | "and" | "else" | "e.g") {
                return Some(seg.to_owned());
            }
        }
    }
    let name = member.rsplit(['.', ']']).next().unwrap_or(member);
    const SUFFIXES: &[(&str, &str)] = &[
        ("utime", "µs"),
        ("_us", "µs"),
        ("_ms", "ms"),
        ("_nms_per_rad", "N*m*s/rad"),
        ("_nm_per_rad", "N*m/rad"),
        ("_rad_s", "rad/s"),
        ("_m_s", "m/s"),
        ("_rad", "rad"),
        ("_nm", "N*m"),
        ("_hz", "Hz"),
        ("_s", "s"),
        ("_m", "m"),
    ];
    SUFFIXES
        .iter()
        .find(|(suf, _)| name.ends_with(suf))
        .map(|(_, u)| (*u).to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_list_is_every_hsc_schema() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../lcmtypes/hsc");
        let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
            .map(|rd| {
                rd.flatten()
                    .map(|e| format!("hsc/{}", e.file_name().to_string_lossy()))
                    .filter(|n| n.ends_with(".lcm"))
                    .collect()
            })
            .unwrap_or_default();
        on_disk.sort();
        let listed: Vec<String> = HSC_FILES.iter().map(|(f, _)| (*f).to_owned()).collect();
        assert_eq!(listed, on_disk);
    }

    #[test]
    fn units_come_from_comments_then_names() {
        let d = Docs::load(None);
        let k = d.member("hsc.authority_t", "k_a_nm_per_rad");
        assert_eq!(unit(k, "k_a_nm_per_rad").as_deref(), Some("N*m/rad"));
        let h = d.member("hsc.vehicle_state_t", "heading_rad");
        assert_eq!(unit(h, "heading_rad").as_deref(), Some("rad"));
        let u = d.member("hsc.authority_t", "utime");
        assert_eq!(unit(u, "utime").as_deref(), Some("µs"));
        assert_eq!(unit(None, "speed_m_s").as_deref(), Some("m/s"));
        assert_eq!(unit(None, "flags"), None);
    }
}
