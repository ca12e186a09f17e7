//! The serial bridge's receive path: COBS deframer + CRC + message decode, both directions,
//! fed arbitrary byte chunks. Properties: never panics; every message decoded re-frames
//! (`encode_device`/`encode_host`) to a frame that decodes to the same message; frames never
//! exceed the deframer's bound (it resynchronises on the next delimiter).
#![no_main]

use hsc_drivers::hardware::frame::{Deframer, encode_device, encode_host};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // First byte: chunk size, so frames straddle push() calls at every boundary.
    let Some((&chunk, bytes)) = data.split_first() else {
        return;
    };
    let chunk = usize::from(chunk).max(1);
    let mut host_side = Deframer::new();
    let mut device_side = Deframer::new();
    let mut devices = Vec::new();
    let mut hosts = Vec::new();
    for c in bytes.chunks(chunk) {
        host_side.push_device(c, |r| {
            if let Ok(m) = r {
                devices.push(m);
            }
        });
        device_side.push_host(c, |r| {
            if let Ok(m) = r {
                hosts.push(m);
            }
        });
    }
    for m in devices {
        let mut out = Vec::new();
        encode_device(&m, &mut out);
        let mut again = Vec::new();
        Deframer::new().push_device(&out, |r| again.push(r));
        assert_eq!(
            again.len(),
            1,
            "{m:?} re-framed into {} results",
            again.len()
        );
        assert_eq!(again[0], Ok(m), "device message changed through re-framing");
    }
    for m in hosts {
        let mut out = Vec::new();
        encode_host(&m, &mut out);
        let mut again = Vec::new();
        Deframer::new().push_host(&out, |r| again.push(r));
        assert_eq!(
            again.len(),
            1,
            "{m:?} re-framed into {} results",
            again.len()
        );
        assert_eq!(again[0], Ok(m), "host message changed through re-framing");
    }
});
