//! The `hsc` schema texts, compiled in, for handing to the official `lcm-gen` (`--official`).
//! The decoder's own copy in `schema/` is private to it; a test keeps this list equal to
//! `lcmtypes/hsc/`.

/// `(file name, schema text)` for every `lcmtypes/hsc/*.lcm`.
pub const HSC_SCHEMA_FILES: &[(&str, &str)] = &[
    (
        "authority_t.lcm",
        include_str!("../../../lcmtypes/hsc/authority_t.lcm"),
    ),
    (
        "automation_intent_t.lcm",
        include_str!("../../../lcmtypes/hsc/automation_intent_t.lcm"),
    ),
    (
        "estop_t.lcm",
        include_str!("../../../lcmtypes/hsc/estop_t.lcm"),
    ),
    (
        "event_t.lcm",
        include_str!("../../../lcmtypes/hsc/event_t.lcm"),
    ),
    (
        "human_intent_t.lcm",
        include_str!("../../../lcmtypes/hsc/human_intent_t.lcm"),
    ),
    (
        "road_torque_t.lcm",
        include_str!("../../../lcmtypes/hsc/road_torque_t.lcm"),
    ),
    (
        "sim_human_t.lcm",
        include_str!("../../../lcmtypes/hsc/sim_human_t.lcm"),
    ),
    (
        "status_t.lcm",
        include_str!("../../../lcmtypes/hsc/status_t.lcm"),
    ),
    (
        "trial_cmd_t.lcm",
        include_str!("../../../lcmtypes/hsc/trial_cmd_t.lcm"),
    ),
    (
        "vehicle_state_t.lcm",
        include_str!("../../../lcmtypes/hsc/vehicle_state_t.lcm"),
    ),
    (
        "wheel_state_t.lcm",
        include_str!("../../../lcmtypes/hsc/wheel_state_t.lcm"),
    ),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn list_matches_lcmtypes_dir() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../lcmtypes/hsc");
        let mut on_disk: Vec<String> = std::fs::read_dir(dir)
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".lcm"))
            .collect();
        on_disk.sort();
        let listed: Vec<&str> = HSC_SCHEMA_FILES.iter().map(|(n, _)| *n).collect();
        assert_eq!(listed, on_disk);
        for (name, text) in HSC_SCHEMA_FILES {
            let on_disk = std::fs::read_to_string(format!("{dir}/{name}")).unwrap_or_default();
            assert_eq!(*text, on_disk, "{name}");
        }
    }
}
