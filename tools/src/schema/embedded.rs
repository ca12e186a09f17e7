//! The `hsc` schemas, compiled into the binary so every tool decodes the rig's own messages with
//! no files to carry around. Listed by hand: a test checks the list against `lcmtypes/hsc/`.

/// `(file name, schema text)` for every `lcmtypes/hsc/*.lcm`.
pub(crate) const HSC_SCHEMAS: &[(&str, &str)] = &[
    (
        "hsc/authority_t.lcm",
        include_str!("../../../lcmtypes/hsc/authority_t.lcm"),
    ),
    (
        "hsc/automation_intent_t.lcm",
        include_str!("../../../lcmtypes/hsc/automation_intent_t.lcm"),
    ),
    (
        "hsc/estop_t.lcm",
        include_str!("../../../lcmtypes/hsc/estop_t.lcm"),
    ),
    (
        "hsc/event_t.lcm",
        include_str!("../../../lcmtypes/hsc/event_t.lcm"),
    ),
    (
        "hsc/human_intent_t.lcm",
        include_str!("../../../lcmtypes/hsc/human_intent_t.lcm"),
    ),
    (
        "hsc/road_torque_t.lcm",
        include_str!("../../../lcmtypes/hsc/road_torque_t.lcm"),
    ),
    (
        "hsc/sim_human_t.lcm",
        include_str!("../../../lcmtypes/hsc/sim_human_t.lcm"),
    ),
    (
        "hsc/status_t.lcm",
        include_str!("../../../lcmtypes/hsc/status_t.lcm"),
    ),
    (
        "hsc/trial_cmd_t.lcm",
        include_str!("../../../lcmtypes/hsc/trial_cmd_t.lcm"),
    ),
    (
        "hsc/vehicle_state_t.lcm",
        include_str!("../../../lcmtypes/hsc/vehicle_state_t.lcm"),
    ),
    (
        "hsc/wheel_state_t.lcm",
        include_str!("../../../lcmtypes/hsc/wheel_state_t.lcm"),
    ),
];
