//! `--dry-run` output: one JSON object per message, in send order, with the script times the
//! message was built for beside every field of the LCM message.

use hsc_lcmtypes::channels::names;
use hsc_lcmtypes::hsc::{automation_intent_t, human_intent_t};
use serde_json::{Value, json};

use super::plan::Frame;

/// The JSON lines of one frame (human first, then automation).
pub fn frame_lines(f: &Frame) -> Vec<Value> {
    let head = |channel: &str| {
        json!({
            "channel": channel,
            "t_s": f.t_s,
            "sample": f.sample,
            "preview_start_t_s": f.preview_start_t_s,
        })
    };
    let mut out = Vec::with_capacity(2);
    if let Some(h) = &f.human {
        let mut v = head(names::HUMAN_INTENT);
        v["msg"] = human_json(h);
        out.push(v);
    }
    if let Some(a) = &f.automation {
        let mut v = head(names::AUTOMATION_INTENT);
        v["msg"] = automation_json(a);
        out.push(v);
    }
    out
}

fn human_json(m: &human_intent_t) -> Value {
    json!({
        "utime": m.utime,
        "seq": m.seq,
        "preview_start_utime": m.preview_start_utime,
        "preview_start_sample": m.preview_start_sample,
        "ts_s": m.ts_s,
        "n": m.n,
        "preview_angle_rad": m.preview_angle_rad,
        "k_h_nm_per_rad": m.k_h_nm_per_rad,
        "b_h_nms_per_rad": m.b_h_nms_per_rad,
        "source": m.source,
    })
}

fn automation_json(m: &automation_intent_t) -> Value {
    json!({
        "utime": m.utime,
        "seq": m.seq,
        "preview_start_utime": m.preview_start_utime,
        "preview_start_sample": m.preview_start_sample,
        "ts_s": m.ts_s,
        "n": m.n,
        "preview_angle_rad": m.preview_angle_rad,
        "source": m.source,
    })
}
