//! Regression tests for crashes found by `fuzz/` (see FUZZING.md). Each test names its target
//! and replays the essence of the crashing input through the public API.

use hsc_daemon::bus::validate;
use hsc_daemon::runtime::intent::{Timeline, value_at};
use hsc_lcmtypes::hsc::automation_intent_t;

/// A wall-clock epoch as the loop takes it (µs since 1970).
const EPOCH_UTIME: i64 = 1_765_000_000_000_000;

/// daemon_safety, crash-d861e73b: an automation intent with preview_start_utime near i64::MIN
/// passed validation, and the loop's `Timeline::loop_time_s` overflowed subtracting the epoch
/// (a panic on the control-loop thread in debug builds; garbage in release).
#[test]
fn far_preview_start_utime_does_not_overflow_the_timeline() {
    let timeline = Timeline {
        epoch_utime: EPOCH_UTIME,
        trial_start_s: None,
        ts_s: 0.1,
    };
    for utime in [i64::MIN, i64::MIN + 1, i64::MAX, -EPOCH_UTIME] {
        let t = timeline.loop_time_s(utime);
        assert!(t.is_finite(), "loop time of {utime} is {t}");
        let expected = (utime as f64 - EPOCH_UTIME as f64) * 1e-6;
        assert!(
            (t - expected).abs() <= expected.abs() * 1e-12,
            "{t} vs {expected}"
        );
    }
    // Exact for ordinary times, as before.
    assert_eq!(timeline.loop_time_s(EPOCH_UTIME + 1_500_000), 1.5);

    let msg = automation_intent_t {
        seq: 1,
        preview_start_utime: i64::MIN,
        preview_start_sample: -1,
        ts_s: 0.1,
        n: 2,
        preview_angle_rad: vec![0.25, 0.5],
        ..Default::default()
    };
    let sample = validate::automation_intent(&msg, EPOCH_UTIME)
        .unwrap_or_else(|e| panic!("the message is otherwise valid: {e}"));
    let origin_s = timeline.preview_origin_s(&sample);
    assert!(origin_s.is_finite());
    let v = value_at(&sample, origin_s, 1.0);
    // Far in the past: the preview has long ended, its last angle is held.
    assert_eq!((v.angle_rad, v.rate_rad_s, v.held), (0.5, 0.0, true));
}
