use super::*;

fn err_text(text: &str) -> String {
    match Config::from_toml_str(text, "t.toml") {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn shipped_file_parses_and_equals_builtin_default() {
    let shipped = Config::from_toml_str(DEFAULT_CONFIG_TOML, "hscd.default.toml");
    assert_eq!(
        shipped.as_ref().ok(),
        Some(&Config::default()),
        "{shipped:?}"
    );
}

#[test]
fn builtin_default_is_valid() {
    assert!(Config::from_raw(RawConfig::default()).is_ok());
}

#[test]
fn empty_file_is_the_default() {
    assert_eq!(
        Config::from_toml_str("", "empty").ok(),
        Some(Config::default())
    );
}

#[test]
fn partial_file_overrides_only_what_it_names() {
    let c = Config::from_toml_str("[limits]\ntorque_max_nm = 3\n", "p")
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(c.limits().torque_max_nm, 3.0);
    assert_eq!(
        c.limits().slew_max_nm_per_s,
        LimitsConfig::default().slew_max_nm_per_s
    );
    assert_eq!(c.loop_().rate_hz, 1000);
}

#[test]
fn out_of_range_names_full_key_and_position() {
    let text = "[loop]\nrate_hz = 1000\n\n[limits]\ntorque_max_nm = -1\n";
    let e = err_text(text);
    assert!(
        e.contains("limits.torque_max_nm: must be > 0, got -1"),
        "{e}"
    );
    assert!(e.starts_with("t.toml:5:17: "), "{e}");
}

#[test]
fn all_problems_are_reported_not_just_the_first() {
    let e = err_text("[loop]\nrate_hz = 100\n[publish]\nstatus_hz = 11\n");
    assert!(
        e.contains("loop.rate_hz: must be in 250..=2000, got 100"),
        "{e}"
    );
    assert!(
        e.contains("publish.status_hz: must be in 1..=10, got 11"),
        "{e}"
    );
}

#[test]
fn unknown_key_is_named_with_line_and_column() {
    let e = err_text("[limits]\ntorque_max_nm = 1.0\ntorque_maxx = 2.0\n");
    assert!(e.starts_with("t.toml:3:1: limits.torque_maxx: "), "{e}");
    assert!(e.contains("unknown field `torque_maxx`"), "{e}");
}

#[test]
fn unknown_section_is_rejected() {
    let e = err_text("[limitz]\na = 1\n");
    assert!(e.contains("unknown field `limitz`"), "{e}");
    assert!(e.starts_with("t.toml:1:"), "{e}");
}

#[test]
fn wrong_type_and_bad_enum_are_rejected_with_key() {
    let e = err_text("[controller]\nsolver = \"qp\"\n");
    assert!(e.starts_with("t.toml:2:"), "{e}");
    assert!(e.contains("controller.solver"), "{e}");
    let e = err_text("[loop]\nrate_hz = \"fast\"\n");
    assert!(e.contains("loop.rate_hz"), "{e}");
    let e = err_text("[loop]\nrate_hz = -5\n");
    assert!(e.contains("loop.rate_hz"), "{e}");
}

#[test]
fn nan_and_inf_literals_are_rejected() {
    let e = err_text("[limits]\ntorque_max_nm = nan\n");
    assert!(e.contains("limits.torque_max_nm: must be finite"), "{e}");
    let e = err_text("[controller]\nfixed_z_a = { b_nms_per_rad = inf, k_nm_per_rad = 1.0 }\n");
    assert!(
        e.contains("controller.fixed_z_a.b_nms_per_rad: must be finite"),
        "{e}"
    );
}

#[test]
fn ts_must_be_whole_ticks() {
    let e = err_text("[loop]\nrate_hz = 300\n[controller]\nts_s = 0.105\n");
    assert!(
        e.contains("controller.ts_s: must be a whole number of ticks"),
        "{e}"
    );
    let ok = Config::from_toml_str("[loop]\nrate_hz = 250\n[controller]\nts_s = 0.1\n", "t");
    assert_eq!(ok.map(|c| c.ticks_per_controller_step()).ok(), Some(25));
    assert_eq!(Config::default().ticks_per_controller_step(), 100);
}

#[test]
fn consistency_rules() {
    let cases = [
        (
            "[limits]\nend_stop_angle_rad = 5.0\n",
            "limits.end_stop_angle_rad: must be below limits.angle_fault_rad",
        ),
        (
            "[controller]\nfixed_z_a = { b_nms_per_rad = 0.01, k_nm_per_rad = 20.0 }\n",
            "controller.fixed_z_a.k_nm_per_rad: must be <= controller.z_max",
        ),
        (
            "[controller]\nz_max = { b_nms_per_rad = 1.0, k_nm_per_rad = 50.0 }\n",
            "controller.z_max.k_nm_per_rad: must be <= limits",
        ),
        (
            "[controller]\nalpha = 10.0\n",
            "controller.alpha: controller.ts_s * alpha must be < 1",
        ),
        (
            "[controller]\nbeta = 0.0\n",
            "controller.beta: must be non-zero",
        ),
        (
            "[controller]\neps_nm = 6.0\n",
            "controller.eps_nm: must be <= limits.torque_max_nm",
        ),
        (
            "[limits]\ntorque_max_nm = 70.0\n",
            "limits.torque_max_nm: must be <= drivers.sim.motor_torque_max_nm",
        ),
        (
            "[watchdog]\nencoder_timeout_s = 0.001\n",
            "watchdog.encoder_timeout_s: must be at least two ticks",
        ),
        (
            "[watchdog]\nstale_damping_nms_per_rad = 2.0\n",
            "watchdog.stale_damping_nms_per_rad: must be <= limits.b_a_max",
        ),
        (
            "[loop]\nvelocity_cutoff_hz = 600.0\n",
            "loop.velocity_cutoff_hz: must be below half of loop.rate_hz",
        ),
        (
            "[publish]\nwheel_state_decimation = 0\n",
            "publish.wheel_state_decimation: must be in 1..=1000",
        ),
        (
            "[drivers]\nset = \"hardware\"\n[drivers.hardware]\ndevice = \"\"\n",
            "drivers.hardware.device: must name",
        ),
    ];
    for (text, want) in cases {
        let e = err_text(text);
        assert!(e.contains(want), "for {text:?}: want {want:?} in {e}");
    }
}

#[test]
fn lcm_url_ttl_policy() {
    let e = err_text("[lcm]\nurl = \"udpm://239.255.76.67:7667?ttl=1\"\n");
    assert!(e.contains("lcm.url: ") && e.contains("ttl=1"), "{e}");
    assert!(e.starts_with("t.toml:2:7: "), "{e}");
    let ok = Config::from_toml_str(
        "[lcm]\nurl = \"udpm://239.255.76.67:7667?ttl=1\"\nallow_ttl_above_zero = true\n",
        "t",
    );
    assert!(ok.is_ok());
}

#[test]
fn effective_url_prefers_config_then_env_then_default() {
    let d = Config::default();
    assert_eq!(
        d.effective_lcm_url(None).ok().as_deref(),
        Some(DEFAULT_LCM_URL)
    );
    let env = "udpm://239.255.76.68:7668?ttl=0";
    assert_eq!(d.effective_lcm_url(Some(env)).ok().as_deref(), Some(env));
    assert!(
        d.effective_lcm_url(Some("udpm://239.255.76.67:7667?ttl=3"))
            .is_err()
    );
    let c =
        Config::from_toml_str("[lcm]\nurl = \"memq://\"\n", "t").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        c.effective_lcm_url(Some(env)).ok().as_deref(),
        Some("memq://")
    );
    let resolved = d
        .clone()
        .with_effective_lcm_url(Some(env))
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(resolved.lcm().url.as_deref(), Some(env));
    assert!(resolved.to_toml_string().contains(env));
    assert_ne!(resolved.hash(), d.hash());
}

#[test]
fn invalid_values_are_listed_in_file_order() {
    let e = err_text("[limits]\nfade_in_s = 100\n[loop]\nrate_hz = 100\n");
    let lines: Vec<&str> = e.lines().collect();
    assert_eq!(lines.len(), 2, "{e}");
    assert!(
        lines[0].starts_with("t.toml:2:") && lines[0].contains("limits.fade_in_s"),
        "{e}"
    );
    assert!(
        lines[1].starts_with("t.toml:4:") && lines[1].contains("loop.rate_hz"),
        "{e}"
    );
}

#[test]
fn to_toml_round_trips_and_hash_is_format_independent() {
    let text = "[lcm]\nurl = \"memq://\"\n[controller]\nlambda = 2.5e-7\nsolver = \"bounded\"\n";
    let c = Config::from_toml_str(text, "t").unwrap_or_else(|e| panic!("{e}"));
    let printed = c.to_toml_string();
    assert!(
        printed.contains("[limits]") && printed.contains("torque_max_nm"),
        "{printed}"
    );
    let back =
        Config::from_toml_str(&printed, "printed").unwrap_or_else(|e| panic!("{e}\n{printed}"));
    assert_eq!(back, c);
    assert_eq!(back.hash(), c.hash());
    // Same values written differently hash the same; a changed value changes the hash.
    let reordered =
        "[controller]\nsolver = \"bounded\"\nlambda = 0.00000025\n[lcm]\nurl = \"memq://\"\n";
    let r = Config::from_toml_str(reordered, "t").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(r.hash(), c.hash());
    assert_ne!(Config::default().hash(), c.hash());
}

#[test]
fn hash_is_stable_fnv1a() {
    // Reference values of 64-bit FNV-1a.
    assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
    assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
}

#[test]
fn load_reports_missing_file_with_path() {
    let e = Config::load("/nonexistent/hscd.toml")
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.starts_with("/nonexistent/hscd.toml: "), "{e}");
}

#[test]
fn hardware_calibration_is_a_key_required_with_the_hardware_set() {
    let hw = "[drivers]\nset = \"hardware\"\n";
    // Neither the key nor the environment: refused, naming the key and the override.
    let c = Config::from_toml_str(hw, "t").unwrap_or_else(|e| panic!("{e}"));
    let e = c
        .calibration_path(None)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(
        e.contains("drivers.hardware.calibration: required when drivers.set = hardware")
            && e.contains("HSC_CALIBRATION"),
        "{e}"
    );
    assert!(c.calibration_path(Some("")).is_err(), "empty env = unset");
    // The environment alone is enough (and the simulated set needs neither).
    assert_eq!(
        c.calibration_path(Some("/env/rig.toml")).ok().flatten(),
        Some("/env/rig.toml".into())
    );
    assert_eq!(Config::default().calibration_path(None).ok(), Some(None));
    // The key, overridden by the environment.
    let text = format!("{hw}[drivers.hardware]\ncalibration = \"cal/rig.toml\"\n");
    let c = Config::from_toml_str(&text, "t").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        c.drivers().hardware.calibration.as_deref(),
        Some("cal/rig.toml")
    );
    assert_eq!(
        c.calibration_path(None).ok().flatten(),
        Some("cal/rig.toml".into())
    );
    assert_eq!(
        c.calibration_path(Some("/env/rig.toml")).ok().flatten(),
        Some("/env/rig.toml".into())
    );
    // Printed and parsed back with the key; an empty key is refused at load.
    let back = Config::from_toml_str(&c.to_toml_string(), "printed");
    assert_eq!(back.ok(), Some(c));
    let e = err_text("[drivers.hardware]\ncalibration = \"\"\n");
    assert!(e.contains("drivers.hardware.calibration: must name"), "{e}");
}
