//! The exchange itself: channels, iteration counts, timeout, and each type's fill and check
//! rules, as the official test suite defines them (lcm-proj/lcm `test/c/server.c`,
//! `test/c/common.c`, `test/python/client.py`, `test/cpp/client.cpp`).
//!
//! Protocol, per test in this order:
//! 1. Echo: the client publishes 100 random payloads of 10..10000 bytes on [`ECHO_CHANNEL`];
//!    the server republishes each unchanged on [`ECHO_REPLY_CHANNEL`].
//! 2. For each [`TestType`]: for iteration `i` in `0..ITERATIONS` the client publishes
//!    `fill(i)` on `test_<package>_<type>` and the server answers `fill(count + 1)` on
//!    `test_<package>_<type>_reply`, then increments its count for that type; the client checks
//!    the reply against `i + 1`. A `primitives_t` whose `i64` is 0 (iteration 0, the start of a
//!    client run) resets every count first.
//!
//! The client waits [`REPLY_TIMEOUT`] for each reply and stops at the first timeout or wrong
//! field. [`QUIT_CHANNEL`] stops the server.

use std::fmt::Debug;
use std::time::Duration;

use crate::{Message, lcmtest, lcmtest2};

/// Echo requests.
pub const ECHO_CHANNEL: &str = "TEST_ECHO";
/// Echo replies: the request's bytes, unchanged.
pub const ECHO_REPLY_CHANNEL: &str = "TEST_ECHO_REPLY";
/// Any message here stops the server (official `server.c`).
pub const QUIT_CHANNEL: &str = "TEST_QUIT";
/// Echo round trips per client run.
pub const ECHO_ITERATIONS: u32 = 100;
/// Shortest echo payload.
pub const ECHO_MIN_LEN: usize = 10;
/// Longest echo payload plus one (the official C client's `rand() % (max - min) + min`).
pub const ECHO_MAX_LEN: usize = 10_000;
/// How long the official clients wait for each reply.
pub const REPLY_TIMEOUT: Duration = Duration::from_millis(500);

/// A field that does not hold what the fill rule says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mismatch {
    /// Path of the field in the message: `items[3].ranges[2]`, `children[1].num_children`.
    pub field: String,
    /// The value the rule gives, `Debug`-formatted (`"-3"` for strings, `3.0` for floats).
    pub expected: String,
    /// The value the message holds, formatted the same way.
    pub actual: String,
}

impl std::fmt::Display for Mismatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "field {}: expected {}, actual {}",
            self.field, self.expected, self.actual
        )
    }
}

/// Compares one field; the path is built only when it differs.
fn field<T: PartialEq + Debug + ?Sized>(
    path: impl FnOnce() -> String,
    actual: &T,
    expected: &T,
) -> Result<(), Mismatch> {
    if actual == expected {
        Ok(())
    } else {
        Err(Mismatch {
            field: path(),
            expected: format!("{expected:?}"),
            actual: format!("{actual:?}"),
        })
    }
}

/// A message type of the exchange: its channel, iteration count and fill/check rules.
pub trait TestType: Message + Clone + PartialEq + Debug {
    /// `<package>_<type>`: the request channel is `test_<this>`, the reply `test_<this>_reply`.
    const TEST_NAME: &'static str;
    /// Iterations per client run (official clients: 1000, 100, 7, 5, 100).
    const ITERATIONS: u32;

    /// The message the fill rule gives for `n` (requests: the iteration; replies: count + 1).
    fn fill(n: i32) -> Self;

    /// Every field against the fill rule for `n`; the first wrong one.
    fn check(&self, n: i32) -> Result<(), Mismatch>;

    /// Whether receiving this request resets the server's counts (`primitives_t` with `i64`
    /// 0, the first request of a client run).
    fn resets_counts(&self) -> bool {
        false
    }

    /// `test_<package>_<type>`.
    fn request_channel() -> String {
        format!("test_{}", Self::TEST_NAME)
    }

    /// `test_<package>_<type>_reply`.
    fn reply_channel() -> String {
        format!("test_{}_reply", Self::TEST_NAME)
    }
}

/// The two `primitives_t` rules of `common.c`: a message's own (`sign` +1: `i8 = n % 100`,
/// `ranges[i] = i`, `enabled = n odd`) and an item of `primitives_list_t` (`sign` -1:
/// `i8 = -(n % 100)`, `ranges[i] = -i`, `enabled = n even`). Integer arithmetic as in C (the
/// sign is applied before the float conversion, so item 0 holds +0.0).
fn fill_primitives(n: i32, sign: i32) -> lcmtest::primitives_t {
    let v = sign * n;
    lcmtest::primitives_t {
        i8: (sign * (n % 100)) as i8,
        i16: (v * 10) as i16,
        num_ranges: n,
        i64: i64::from(v) * 10_000,
        ranges: (0..n).map(|i| (sign * i) as i16).collect(),
        position: [v as f32; 3],
        orientation: [f64::from(v); 4],
        name: v.to_string(),
        enabled: if sign > 0 { n % 2 == 1 } else { n % 2 == 0 },
    }
}

fn check_primitives(
    m: &lcmtest::primitives_t,
    n: i32,
    sign: i32,
    prefix: &str,
) -> Result<(), Mismatch> {
    let want = fill_primitives(n, sign);
    let p = |name: &str| format!("{prefix}{name}");
    field(|| p("i8"), &m.i8, &want.i8)?;
    field(|| p("i16"), &m.i16, &want.i16)?;
    field(|| p("i64"), &m.i64, &want.i64)?;
    for i in 0..3 {
        field(
            || p(&format!("position[{i}]")),
            &m.position[i],
            &want.position[i],
        )?;
    }
    for i in 0..4 {
        field(
            || p(&format!("orientation[{i}]")),
            &m.orientation[i],
            &want.orientation[i],
        )?;
    }
    field(|| p("num_ranges"), &m.num_ranges, &want.num_ranges)?;
    // Decoding made `ranges` exactly `num_ranges` long, so they are compared element by element.
    for (i, (got, exp)) in m.ranges.iter().zip(&want.ranges).enumerate() {
        field(|| p(&format!("ranges[{i}]")), got, exp)?;
    }
    field(|| p("name"), m.name.as_str(), want.name.as_str())?;
    field(|| p("enabled"), &m.enabled, &want.enabled)
}

impl TestType for lcmtest::primitives_t {
    const TEST_NAME: &'static str = "lcmtest_primitives_t";
    const ITERATIONS: u32 = 1000;

    fn fill(n: i32) -> Self {
        fill_primitives(n, 1)
    }

    fn check(&self, n: i32) -> Result<(), Mismatch> {
        check_primitives(self, n, 1, "")
    }

    fn resets_counts(&self) -> bool {
        self.i64 == 0
    }
}

impl TestType for lcmtest::primitives_list_t {
    const TEST_NAME: &'static str = "lcmtest_primitives_list_t";
    const ITERATIONS: u32 = 100;

    fn fill(n: i32) -> Self {
        Self {
            num_items: n,
            items: (0..n).map(|k| fill_primitives(k, -1)).collect(),
        }
    }

    fn check(&self, n: i32) -> Result<(), Mismatch> {
        field(|| "num_items".into(), &self.num_items, &n)?;
        for (k, item) in (0..n).zip(&self.items) {
            check_primitives(item, k, -1, &format!("items[{k}]."))?;
        }
        Ok(())
    }
}

fn check_node(m: &lcmtest::node_t, n: i32, prefix: &str) -> Result<(), Mismatch> {
    field(|| format!("{prefix}num_children"), &m.num_children, &n)?;
    for (i, child) in m.children.iter().enumerate() {
        check_node(child, n - 1, &format!("{prefix}children[{i}]."))?;
    }
    Ok(())
}

impl TestType for lcmtest::node_t {
    const TEST_NAME: &'static str = "lcmtest_node_t";
    const ITERATIONS: u32 = 7;

    /// A tree of depth `n`: every node at depth `d` has `n - d` children (`n!` leaves).
    fn fill(n: i32) -> Self {
        let children = if n > 0 {
            let child = Self::fill(n - 1);
            vec![child; usize::try_from(n).unwrap_or(0)]
        } else {
            Vec::new()
        };
        Self {
            num_children: n,
            children,
        }
    }

    fn check(&self, n: i32) -> Result<(), Mismatch> {
        check_node(self, n, "")
    }
}

impl TestType for lcmtest::multidim_array_t {
    const TEST_NAME: &'static str = "lcmtest_multidim_array_t";
    const ITERATIONS: u32 = 5;

    /// `size_a = size_b = size_c = n`; `data` counts 0, 1, 2, ... in row-major order;
    /// `strarray[2][n]` holds "0", "1", ... the same way.
    fn fill(n: i32) -> Self {
        let mut next = 0..;
        let mut take = || next.next().unwrap_or(0);
        let data = (0..n)
            .map(|_| (0..n).map(|_| (0..n).map(|_| take()).collect()).collect())
            .collect();
        let mut next = 0..;
        let mut row = || -> Vec<String> {
            (0..n)
                .map(|_| next.next().unwrap_or(0).to_string())
                .collect()
        };
        let strarray = [row(), row()];
        Self {
            size_a: n,
            size_b: n,
            size_c: n,
            data,
            strarray,
        }
    }

    fn check(&self, n: i32) -> Result<(), Mismatch> {
        field(|| "size_a".into(), &self.size_a, &n)?;
        field(|| "size_b".into(), &self.size_b, &n)?;
        field(|| "size_c".into(), &self.size_c, &n)?;
        let want = Self::fill(n);
        for (i, (plane, want_plane)) in self.data.iter().zip(&want.data).enumerate() {
            for (j, (row, want_row)) in plane.iter().zip(want_plane).enumerate() {
                for (k, (got, exp)) in row.iter().zip(want_row).enumerate() {
                    field(|| format!("data[{i}][{j}][{k}]"), got, exp)?;
                }
            }
        }
        for (i, (row, want_row)) in self.strarray.iter().zip(&want.strarray).enumerate() {
            for (k, (got, exp)) in row.iter().zip(want_row).enumerate() {
                field(|| format!("strarray[{i}][{k}]"), got.as_str(), exp.as_str())?;
            }
        }
        Ok(())
    }
}

impl TestType for lcmtest2::cross_package_t {
    const TEST_NAME: &'static str = "lcmtest2_cross_package_t";
    const ITERATIONS: u32 = 100;

    /// `primitives` by the `primitives_t` rule, `another.val = n`.
    fn fill(n: i32) -> Self {
        Self {
            primitives: fill_primitives(n, 1),
            another: lcmtest2::another_type_t { val: n },
        }
    }

    fn check(&self, n: i32) -> Result<(), Mismatch> {
        check_primitives(&self.primitives, n, 1, "primitives.")?;
        field(|| "another.val".into(), &self.another.val, &n)
    }
}

/// The typed tests in the order the official clients run them: `(TEST_NAME, ITERATIONS)`.
pub const TYPE_TESTS: [(&str, u32); 5] = [
    (
        lcmtest::primitives_t::TEST_NAME,
        lcmtest::primitives_t::ITERATIONS,
    ),
    (
        lcmtest::primitives_list_t::TEST_NAME,
        lcmtest::primitives_list_t::ITERATIONS,
    ),
    (lcmtest::node_t::TEST_NAME, lcmtest::node_t::ITERATIONS),
    (
        lcmtest::multidim_array_t::TEST_NAME,
        lcmtest::multidim_array_t::ITERATIONS,
    ),
    (
        lcmtest2::cross_package_t::TEST_NAME,
        lcmtest2::cross_package_t::ITERATIONS,
    ),
];

/// `TYPE fingerprint` lines (the format of `lcm-gen --fingerprints`) for every type our
/// generated code has, exchanged or not: what the binaries print with `--fingerprints`.
pub fn fingerprint_lines() -> Vec<String> {
    fn line<M: Message>() -> String {
        format!("{} 0x{:016x}", M::TYPE_NAME, M::FINGERPRINT)
    }
    vec![
        line::<lcmtest::bools_t>(),
        line::<lcmtest::byte_array_t>(),
        line::<lcmtest::comments_t>(),
        line::<lcmtest::exampleconst_t>(),
        line::<lcmtest::multidim_array_t>(),
        line::<lcmtest::node_t>(),
        line::<lcmtest::primitives_list_t>(),
        line::<lcmtest::primitives_t>(),
        line::<lcmtest2::another_type_t>(),
        line::<lcmtest2::cross_package_t>(),
        line::<crate::lcmtest3::arrays_t>(),
    ]
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn round_trip_and_check<T: TestType>() {
        for n in 0..=i32::try_from(T::ITERATIONS).unwrap() {
            let msg = T::fill(n);
            assert_eq!(msg.check(n), Ok(()), "{} {n}", T::TEST_NAME);
            let back = T::decode(&msg.encode().unwrap()).unwrap();
            assert_eq!(back, msg);
            assert!(
                msg.check(n + 1).is_err(),
                "{} {n} vs {}",
                T::TEST_NAME,
                n + 1
            );
        }
    }

    #[test]
    fn every_fill_checks_and_round_trips() {
        round_trip_and_check::<lcmtest::primitives_t>();
        round_trip_and_check::<lcmtest::primitives_list_t>();
        round_trip_and_check::<lcmtest::node_t>();
        round_trip_and_check::<lcmtest::multidim_array_t>();
        round_trip_and_check::<lcmtest2::cross_package_t>();
    }

    #[test]
    fn fill_rules_are_the_official_ones() {
        let p = lcmtest::primitives_t::fill(123);
        assert_eq!(
            (p.i8, p.i16, p.i64, p.num_ranges),
            (23, 1230, 1_230_000, 123)
        );
        assert_eq!((p.position, p.orientation), ([123.0; 3], [123.0; 4]));
        assert_eq!(
            (p.ranges[122], p.name.as_str(), p.enabled),
            (122, "123", true)
        );
        let l = lcmtest::primitives_list_t::fill(3);
        let it = &l.items[2];
        assert_eq!(
            (it.i8, it.i16, it.i64, it.ranges.clone()),
            (-2, -20, -20_000, vec![0, -1])
        );
        assert_eq!(
            (it.name.as_str(), it.enabled, it.position[0]),
            ("-2", true, -2.0)
        );
        assert!(!l.items[1].enabled);
        assert!(l.items[0].position[0].is_sign_positive(), "C's -0 is +0.0");
        let m = lcmtest::multidim_array_t::fill(2);
        assert_eq!(
            m.data,
            vec![vec![vec![0, 1], vec![2, 3]], vec![vec![4, 5], vec![6, 7]]]
        );
        assert_eq!(m.strarray, [vec!["0", "1"], vec!["2", "3"]]);
        let node = lcmtest::node_t::fill(3);
        assert_eq!(node.children.len(), 3);
        assert_eq!(node.children[0].children[1].children[0].num_children, 0);
        let x = lcmtest2::cross_package_t::fill(9);
        assert_eq!((x.another.val, x.primitives.i64), (9, 90_000));
        assert!(lcmtest::primitives_t::fill(0).resets_counts());
        assert!(!lcmtest::primitives_t::fill(1).resets_counts());
    }

    #[test]
    fn a_wrong_field_is_named_with_both_values() {
        let mut l = lcmtest::primitives_list_t::fill(5);
        l.items[3].ranges[2] = 7;
        assert_eq!(
            l.check(5),
            Err(Mismatch {
                field: "items[3].ranges[2]".into(),
                expected: "-2".into(),
                actual: "7".into()
            })
        );
        let mut n = lcmtest::node_t::fill(3);
        n.children[2].children[1].num_children = 0;
        n.children[2].children[1].children.clear();
        let e = n.check(3).unwrap_err();
        assert_eq!(e.field, "children[2].children[1].num_children");
        let mut m = lcmtest::multidim_array_t::fill(3);
        m.strarray[1][2] = "x".into();
        assert_eq!(
            m.check(3).unwrap_err().to_string(),
            "field strarray[1][2]: expected \"5\", actual \"x\""
        );
        let mut x = lcmtest2::cross_package_t::fill(4);
        x.primitives.orientation[3] = 4.5;
        assert_eq!(x.check(4).unwrap_err().field, "primitives.orientation[3]");
        x = lcmtest2::cross_package_t::fill(4);
        x.another.val = 3;
        assert_eq!(x.check(4).unwrap_err().field, "another.val");
    }

    #[test]
    fn channels_are_the_official_ones() {
        assert_eq!(
            lcmtest::primitives_t::request_channel(),
            "test_lcmtest_primitives_t"
        );
        assert_eq!(
            lcmtest2::cross_package_t::reply_channel(),
            "test_lcmtest2_cross_package_t_reply"
        );
        for (name, _) in TYPE_TESTS {
            assert!(name.starts_with("lcmtest"));
        }
    }
}
