//! Our generated codec against the official generated Python, value by value.
//!
//! Rust makes seeded random values of every fixture type, encodes them and sends each value
//! (tagged JSON, floats as bit patterns) plus our bytes to one `peers/codec_peer.py` process.
//! The peer builds the official Python object from the value and encodes it, and decodes our
//! bytes. Then: the official encoding must equal ours byte for byte, the official decoding of
//! our bytes must equal our value, and our decoding of the official bytes must equal our value.
//!
//! The other direction covers every schema, `lcmtypes/hsc` included: the peer makes seeded
//! random objects of each type from the official classes' metadata and encodes them; we must
//! decode each to the same value and re-encode it to the same bytes.

use crate::support::{self, ChildGuard, PEER_TIMEOUT, hex, unhex};
use hsc_tests::tagged_json::{decode_as, to_tagged};
use hsc_tests::values::ValueGen;
use hsc_tests::{demo, other, plain_t};
use lcm::Message;
use serde::Serialize;
use serde_json::{Value, json};

/// Decodes bytes as one type, returning its tagged JSON and its re-encoding.
type DecodeFn = fn(&[u8]) -> Result<(Value, Vec<u8>), String>;

/// One value to check: its type, tagged JSON, our bytes, and how to decode bytes as its type.
struct Case {
    type_name: &'static str,
    value: Value,
    ours: Vec<u8>,
    decode: DecodeFn,
}

fn case<M: Message + Serialize>(v: &M) -> Case {
    let ours = v
        .encode()
        .unwrap_or_else(|e| panic!("{}: our encoder refused a valid value: {e}", M::TYPE_NAME));
    assert_eq!(
        ours.len(),
        v.encoded_len(),
        "{}: encoded_len() disagrees with encode()",
        M::TYPE_NAME
    );
    Case {
        type_name: M::TYPE_NAME,
        value: to_tagged(v).unwrap_or_else(|e| panic!("tagged JSON: {e}")),
        ours,
        decode: decode_as::<M>,
    }
}

/// `per_type` values of every fixture type for each size cap, all from one seed.
fn cases(seed: u64, per_type: usize) -> Vec<Case> {
    let mut out = Vec::new();
    for size in [0usize, 2, 5, 12] {
        let mut g = ValueGen::new(seed ^ ((size as u64) << 32), size);
        for _ in 0..per_type {
            out.push(case(&g.point()));
            out.push(case(&g.sample()));
            out.push(case(&g.matrix()));
            out.push(case(&g.tree(size.min(3))));
            out.push(case(&g.wrap()));
            out.push(case(&g.plain()));
        }
    }
    // The all-default value of every type (every array empty or zero, every string empty).
    out.push(case(&demo::point_t::default()));
    out.push(case(&demo::sample_t::default()));
    out.push(case(&demo::matrix_t::default()));
    out.push(case(&other::tree_t::default()));
    out.push(case(&other::wrap_t::default()));
    out.push(case(&plain_t::default()));
    out
}

/// Runs every case through one codec peer and collects the disagreements.
fn check_against_python(cases: &[Case]) -> Vec<String> {
    let types = support::official_python_types(&support::fixture_schemas());
    let mut cmd = support::python_command("codec_peer.py");
    cmd.arg(types.path());
    let mut peer = ChildGuard::spawn("codec_peer.py", cmd);
    let mut failures = Vec::new();
    for (i, c) in cases.iter().enumerate() {
        let req = json!({"type": c.type_name, "value": c.value, "bytes": hex(&c.ours)});
        peer.send_line(&req.to_string());
        let line = peer.line(PEER_TIMEOUT);
        let reply: Value = serde_json::from_str(&line)
            .unwrap_or_else(|e| panic!("codec peer sent bad JSON ({e}): {line:.200}"));
        let what = format!("case {i} ({}) value {}", c.type_name, c.value);
        if let Some(err) = reply.get("error") {
            failures.push(format!("{what}: official Python raised:\n{}", err));
            continue;
        }
        let field = |k: &str| reply.get(k).cloned().unwrap_or(Value::Null);
        let py_bytes = unhex(field("encoded").as_str().unwrap_or_default());
        if py_bytes != c.ours {
            failures.push(format!(
                "{what}: encodings differ\n  ours   {}\n  python {}",
                hex(&c.ours),
                hex(&py_bytes)
            ));
        }
        if field("decoded") != c.value {
            failures.push(format!(
                "{what}: Python decoded our bytes to {}",
                field("decoded")
            ));
        }
        if unhex(field("reencoded").as_str().unwrap_or_default()) != c.ours {
            failures.push(format!(
                "{what}: Python's decode+encode of our bytes changed them"
            ));
        }
        match (c.decode)(&py_bytes) {
            Ok((ours_of_py, again)) => {
                if ours_of_py != c.value {
                    failures.push(format!("{what}: we decoded Python's bytes to {ours_of_py}"));
                }
                if again != py_bytes {
                    failures.push(format!("{what}: our decode+encode changed Python's bytes"));
                }
            }
            Err(e) => failures.push(format!("{what}: we could not decode Python's bytes: {e}")),
        }
    }
    peer.wait_success(PEER_TIMEOUT);
    failures
}

#[test]
fn random_values_encode_byte_identically_and_cross_decode() {
    let seed = seed();
    eprintln!("codec_vs_python seed {seed:#x} (set HSC_CODEC_SEED to replay another)");
    let cases = cases(seed, 40);
    assert!(cases.len() > 900, "too few cases: {}", cases.len());
    let failures = check_against_python(&cases);
    assert!(
        failures.is_empty(),
        "{} of {} cases disagree with the official Python; first ones:\n{}",
        failures.len(),
        cases.len(),
        failures
            .iter()
            .take(5)
            .cloned()
            .collect::<Vec<_>>()
            .join("\n")
    );
}

/// A fixed seed, printed so a failure can be reproduced; `HSC_CODEC_SEED` overrides it.
fn seed() -> u64 {
    std::env::var("HSC_CODEC_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0x5eed_0001)
}

#[test]
fn spec_example_point_bytes() {
    // spec section 3, "Annotated example" (capture A, seed 0).
    let p = demo::point_t {
        x: -14283.285714285714,
        y: -13152.0,
        label: "label#855-ü€".into(),
    };
    let want =
        "e9058c34c2284b52c0cbe5a492492492c0c9b00000000000000000106c6162656c233835352dc3bce282ac00";
    assert_eq!(hex(&p.encode().unwrap_or_default()), want);
    assert_eq!(demo::point_t::decode(&unhex(want)).ok(), Some(p));
}

#[test]
fn a_corrupted_encoding_is_caught_by_the_comparison() {
    // The check must be able to fail: flip one byte of our bytes and the peer must disagree.
    let mut g = ValueGen::new(7, 3);
    let mut c = case(&g.sample());
    let last = c.ours.len() - 1;
    c.ours[last] ^= 0x01;
    let failures = check_against_python(&[c]);
    assert!(
        failures.iter().any(|f| f.contains("encodings differ")),
        "a flipped byte went unnoticed: {failures:?}"
    );
}

#[test]
fn official_random_values_of_every_schema_decode_to_the_same_value() {
    let schemas = crate::fingerprints::all_schemas();
    let types = support::official_python_types(&schemas);
    let names: Vec<&str> = hsc_tests::GENERATED_FINGERPRINTS
        .iter()
        .map(|(n, _)| *n)
        .collect();
    let per_type = 60;
    let mut cmd = support::python_command("codec_peer.py");
    cmd.arg(types.path())
        .arg("random")
        .arg(seed().to_string())
        .arg(per_type.to_string())
        .args(&names);
    let out = support::run_to_completion("codec_peer.py random", cmd, PEER_TIMEOUT * 3);
    let mut failures = Vec::new();
    let mut checked = 0;
    for line in out.lines() {
        let v: Value = serde_json::from_str(line)
            .unwrap_or_else(|e| panic!("codec peer sent bad JSON ({e}): {line:.200}"));
        let ty = v["type"].as_str().unwrap_or_default();
        let bytes = unhex(v["bytes"].as_str().unwrap_or_default());
        let decoded = hsc_tests::decode_tagged(ty, &bytes)
            .unwrap_or_else(|| panic!("official Python made a {ty} that we did not generate"));
        checked += 1;
        match decoded {
            Ok((value, again)) => {
                if value != v["value"] {
                    failures.push(format!("{ty}: {} decoded to {value}", v["value"]));
                }
                if again != bytes {
                    failures.push(format!(
                        "{ty}: re-encoding differs\n  official {}\n  ours     {}",
                        hex(&bytes),
                        hex(&again)
                    ));
                }
            }
            Err(e) => failures.push(format!("{ty}: {e} for {}", hex(&bytes))),
        }
    }
    assert_eq!(checked, per_type * names.len(), "objects made by the peer");
    assert!(
        failures.is_empty(),
        "{} of {checked} official encodings disagree; first ones:\n{}",
        failures.len(),
        failures
            .iter()
            .take(5)
            .cloned()
            .collect::<Vec<_>>()
            .join("\n")
    );
}
