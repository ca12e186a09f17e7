//! Official LCM fingerprints (spec 4.1 and 4.2): the per-struct base hash and the recursive
//! fingerprint that folds in the members' struct types.

use std::collections::{BTreeSet, HashMap};

use crate::ir::{DimMode, Struct, TypeRef};

/// `v = ((v << 8) ^ (v >> 55)) + c`, with lcm-gen's `int64_t` arithmetic (arithmetic shift)
/// and `c` a C `char`, which is signed on the platforms official LCM is built for.
fn hash_update(v: i64, c: u8) -> i64 {
    ((v << 8) ^ (v >> 55)).wrapping_add(i64::from(c as i8))
}

/// The length goes through the same `char` parameter, so lengths of 128 and up wrap.
fn hash_string_update(mut v: i64, s: &str) -> i64 {
    v = hash_update(v, s.len() as u8);
    for &b in s.as_bytes() {
        v = hash_update(v, b);
    }
    v
}

/// `lcm_struct_hash`: member names, primitive type names and dimensions as source text. The
/// struct's own name, its package, struct member types and consts are not hashed.
pub fn base_hash(s: &Struct) -> u64 {
    let mut v: i64 = 0x1234_5678;
    for m in &s.members {
        v = hash_string_update(v, &m.name);
        if let TypeRef::Primitive(p) = m.ty {
            v = hash_string_update(v, p.lcm_name());
        }
        v = hash_update(v, m.dims.len() as u8);
        for d in &m.dims {
            let mode = match d.mode {
                DimMode::Const => 0,
                DimMode::Var => 1,
            };
            v = hash_update(v, mode);
            v = hash_string_update(v, &d.size_text);
        }
    }
    v as u64
}

/// Recursive fingerprints of every struct in `structs`, in the same order. `member_types[i]`
/// lists, once per member and in order, the index of each struct-typed member's type.
///
/// `fp(T, path) = 0` if T is on the path, else `rotl1(base(T) + sum fp(S, path + T))`. The
/// result of `fp(S, path)` only depends on which path entries S can reach, so it is memoised
/// on that; without that a chain of types with two members each would take 2^depth calls.
pub fn fingerprints(base: &[u64], member_types: &[Vec<usize>]) -> Vec<u64> {
    let n = base.len();
    let reach: Vec<BTreeSet<usize>> = (0..n).map(|i| reachable(i, member_types)).collect();
    let mut memo = HashMap::new();
    let mut path = Vec::new();
    (0..n)
        .map(|i| fp(i, &mut path, base, member_types, &reach, &mut memo))
        .collect()
}

fn reachable(start: usize, edges: &[Vec<usize>]) -> BTreeSet<usize> {
    let mut seen = BTreeSet::from([start]);
    let mut stack = vec![start];
    while let Some(i) = stack.pop() {
        for &j in edges.get(i).map_or(&[][..], Vec::as_slice) {
            if seen.insert(j) {
                stack.push(j);
            }
        }
    }
    seen
}

type Memo = HashMap<(usize, Vec<usize>), u64>;

fn fp(
    t: usize,
    path: &mut Vec<usize>,
    base: &[u64],
    edges: &[Vec<usize>],
    reach: &[BTreeSet<usize>],
    memo: &mut Memo,
) -> u64 {
    if path.contains(&t) {
        return 0;
    }
    let mut key_path: Vec<usize> = path
        .iter()
        .copied()
        .filter(|p| reach[t].contains(p))
        .collect();
    key_path.sort_unstable();
    let key = (t, key_path);
    if let Some(&h) = memo.get(&key) {
        return h;
    }
    let mut h = base[t];
    path.push(t);
    for &s in &edges[t] {
        h = h.wrapping_add(fp(s, path, base, edges, reach, memo));
    }
    path.pop();
    let out = h.rotate_left(1);
    memo.insert(key, out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(src: &str) -> crate::TypeSet {
        crate::resolve(&[crate::parse("t.lcm", src).unwrap()]).unwrap()
    }

    #[test]
    fn chars_are_signed_and_shift_is_arithmetic() {
        assert_eq!(hash_update(0, 0x80), -128);
        assert_eq!(hash_update(0, 0x7f), 127);
        // i64::MIN >> 55 sign-extends to -256; a logical shift would give +256.
        assert_eq!(hash_update(i64::MIN, 0), -256);
        // A 200-byte string hashes its length as the char 200 = -56.
        assert_eq!(hash_string_update(0, &"a".repeat(200)), {
            let mut v = hash_update(0, 200);
            for _ in 0..200 {
                v = hash_update(v, b'a');
            }
            v
        });
        assert_eq!(hash_update(0, 200), -56);
    }

    #[test]
    fn spec_table_values() {
        // spec 4.3: demo.point_t, and demo.sample_t which nests it.
        let s = set("package demo;
             struct point_t { double x; double y; string label; }
             struct sample_t { int64_t utime; double x[3]; int32_t n; float v[n]; string name;
                               boolean ok; byte raw[4]; point_t origin;
                               const int32_t MAX_N = 16; const double GAIN = 2.5; }");
        assert_eq!(s.base_hash("demo.point_t"), Some(0x7482c61a611425a9));
        assert_eq!(s.fingerprint("demo.point_t"), Some(0xe9058c34c2284b52));
        assert_eq!(s.base_hash("demo.sample_t"), Some(0x293b5806a01ce62d));
        assert_eq!(s.fingerprint("demo.sample_t"), Some(0x2481c876c48a62fe));
        // Self-recursion: rotl(base + 0).
        let t = set(
            "package other; struct tree_t { int32_t nkids; tree_t kids[nkids]; string label; }",
        );
        assert_eq!(t.base_hash("other.tree_t"), Some(0xa3ac16a34f09d0d9));
        assert_eq!(t.fingerprint("other.tree_t"), Some(0x47582d469e13a1b3));
    }
}
