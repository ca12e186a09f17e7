//! The `--once --json` document: one object for scripts.
//!
//! ```json
//! {"url": "...", "seconds": 2.0, "window_s": 2.0,
//!  "channels": [{"channel": "HSC_STATUS", "type": "hsc.status_t",
//!                "fingerprint": "0x…", "count": 20, "undecodable": 0,
//!                "rate_hz": 10.0, "overall_rate_hz": 10.0, "jitter_us": 31.2,
//!                "mean_gap_us": 100000.0, "bandwidth_bps": 2900.0, "bytes": 5800,
//!                "last_utime": 1700000000000000, "last_error": null}],
//!  "status": { …every hsc.status_t field… } | null,
//!  "link": {"connected": true, "rtt_mean_us": 812.4, "frames_rx": 12000, …} | null}
//! ```
//!
//! `status` and `link` are the daemon's part; `link` is [`super::link::link_json`] of the
//! status (`null` on the simulated driver set, which has no link).

use serde_json::{Value as Json, json};

use super::link::link_json;
use super::monitor::{ChannelSnapshot, Snapshot};

/// Rounds to 3 decimals so the output is readable and stable.
fn r3(v: f64) -> Json {
    let r = (v * 1000.0).round() / 1000.0;
    serde_json::Number::from_f64(r).map_or(Json::Null, Json::Number)
}

fn channel(c: &ChannelSnapshot) -> Json {
    let f = &c.figures;
    json!({
        "channel": c.channel,
        "type": c.type_name,
        "fingerprint": c.fingerprint.map(|fp| format!("{fp:#018x}")),
        "count": f.count,
        "undecodable": c.undecodable,
        "rate_hz": r3(f.rate_hz),
        "overall_rate_hz": r3(f.overall_rate_hz),
        "jitter_us": r3(f.jitter_us),
        "mean_gap_us": r3(f.mean_gap_us),
        "bandwidth_bps": r3(f.bandwidth_bps),
        "bytes": f.bytes_total,
        "last_utime": f.last_utime,
        "last_error": c.last_error,
    })
}

/// The snapshot as the `--once --json` object.
pub fn snapshot_json(snap: &Snapshot, url: &str, seconds: f64, window_s: f64) -> Json {
    json!({
        "url": url,
        "seconds": seconds,
        "window_s": window_s,
        "channels": snap.channels.iter().map(channel).collect::<Vec<_>>(),
        "status": snap.status.as_ref().map(|v| v.to_json()),
        "link": link_json(snap.status.as_ref()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schema::Registry;
    use crate::spy::monitor::{DEFAULT_WINDOW_US, Monitor};
    use hsc_lcmtypes::{Message, hsc};

    #[test]
    fn document_shape() {
        let mut m = Monitor::new(Registry::hsc().unwrap_or_default(), DEFAULT_WINDOW_US);
        let st = hsc::status_t {
            tick: 5,
            ..Default::default()
        };
        let bytes = st.encode().unwrap_or_default();
        m.ingest("HSC_STATUS", &bytes, 1_000_000);
        m.ingest("HSC_STATUS", &bytes, 1_100_000);
        m.ingest("X", &[9; 8], 1_050_000);
        let j = snapshot_json(&m.snapshot(1_100_000), "memq://", 2.0, 2.0);
        assert_eq!(j["url"], "memq://");
        let c = &j["channels"][0];
        assert_eq!(c["channel"], "HSC_STATUS");
        assert_eq!(c["type"], "hsc.status_t");
        assert_eq!(
            c["fingerprint"],
            format!("{:#018x}", hsc::status_t::FINGERPRINT)
        );
        assert_eq!(c["count"], 2);
        assert_eq!(c["rate_hz"], 10.0);
        assert_eq!(c["bytes"], 2 * bytes.len());
        let x = &j["channels"][1];
        assert_eq!(x["type"], Json::Null);
        assert_eq!(x["fingerprint"], "0x0909090909090909");
        assert_eq!(x["undecodable"], 1);
        assert_eq!(j["status"]["tick"], 5);
        assert_eq!(j["link"], Json::Null, "the simulated set has no link");

        let hw = hsc::status_t {
            driver: "hardware".into(),
            link_connected: true,
            link_rtt_max_us: 2500.0,
            link_frames_rx: 300,
            link_crc_errors: 2,
            ..Default::default()
        };
        m.ingest("HSC_STATUS", &hw.encode().unwrap_or_default(), 1_200_000);
        let j = snapshot_json(&m.snapshot(1_200_000), "memq://", 2.0, 2.0);
        let link = &j["link"];
        assert_eq!(link["connected"], true, "{j}");
        assert_eq!(link["rtt_max_us"], 2500.0);
        assert_eq!(link["frames_rx"], 300);
        assert_eq!(link["crc_errors"], 2);
        assert_eq!(link["frame_errors"], 0);
        assert_eq!(
            j["status"]["link_frames_rx"], 300,
            "status keeps every field"
        );
    }
}
