//! Seeded random values of every fixture type, biased towards the edges the codec must get
//! right: empty arrays and strings, multi-byte UTF-8, extreme integers, signed zeros, infinities,
//! subnormals and NaN bit patterns.
//!
//! NaNs: the official Python decoder holds every value as a C double. An `f64` NaN keeps its
//! payload through that, and so does a quiet `f32` NaN, but an `f32` *signalling* NaN comes
//! back quieted (x86 sets the quiet bit when widening). So `f32` NaNs are generated quiet
//! (payload and sign random) and `f64` NaNs take any bit pattern.

use crate::{demo, other, plain_t};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Random-value source with edge-case bias; `size` caps array lengths and string lengths.
#[derive(Debug)]
pub struct ValueGen {
    rng: ChaCha8Rng,
    size: usize,
}

const EDGE_F64: [u64; 14] = [
    0x0000_0000_0000_0000, // +0
    0x8000_0000_0000_0000, // -0
    0x7ff0_0000_0000_0000, // +inf
    0xfff0_0000_0000_0000, // -inf
    0x7ff8_0000_0000_0000, // canonical quiet NaN
    0x7ff0_0000_0000_0001, // signalling NaN, smallest payload
    0xfff8_0000_00ab_cdef, // negative quiet NaN with payload
    0x0000_0000_0000_0001, // smallest subnormal
    0x000f_ffff_ffff_ffff, // largest subnormal
    0x0010_0000_0000_0000, // MIN_POSITIVE
    0x7fef_ffff_ffff_ffff, // MAX
    0xffef_ffff_ffff_ffff, // MIN
    0x3cb0_0000_0000_0000, // EPSILON
    0x3ff0_0000_0000_0000, // 1.0
];

const EDGE_F32: [u32; 12] = [
    0x0000_0000,
    0x8000_0000,
    0x7f80_0000,
    0xff80_0000,
    0x7fc0_0000,
    0xffc1_2345,
    0x0000_0001,
    0x007f_ffff,
    0x0080_0000,
    0x7f7f_ffff,
    0xff7f_ffff,
    0x3f80_0000,
];

/// Characters strings are drawn from: ASCII, 2-, 3- and 4-byte UTF-8, and the NUL that C would
/// stop at but the wire (a length prefix) carries.
const CHARS: [char; 12] = [
    'a', 'Z', '0', ' ', '#', '\u{0}', 'ü', 'é', '€', '中', '𝄞', '😀',
];

impl ValueGen {
    /// The same `seed` gives the same values on every machine (ChaCha8, not the OS RNG), so a
    /// failing case is reproduced by its seed.
    pub fn new(seed: u64, size: usize) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            size,
        }
    }

    fn edge(&mut self) -> bool {
        self.rng.random_bool(0.25)
    }

    /// Uniform, or a quarter of the time MIN, MAX, 0, -1 or 1.
    pub fn i8(&mut self) -> i8 {
        if self.edge() {
            [i8::MIN, i8::MAX, 0, -1, 1][self.rng.random_range(0..5)]
        } else {
            self.rng.random()
        }
    }
    /// Uniform, or a quarter of the time MIN, MAX, 0, -1 or 1.
    pub fn i16(&mut self) -> i16 {
        if self.edge() {
            [i16::MIN, i16::MAX, 0, -1, 1][self.rng.random_range(0..5)]
        } else {
            self.rng.random()
        }
    }
    /// Uniform, or a quarter of the time MIN, MAX, 0, -1 or 1.
    pub fn i32(&mut self) -> i32 {
        if self.edge() {
            [i32::MIN, i32::MAX, 0, -1, 1][self.rng.random_range(0..5)]
        } else {
            self.rng.random()
        }
    }
    /// Uniform, or a quarter of the time MIN, MAX, 0, -1 or 1.
    pub fn i64(&mut self) -> i64 {
        if self.edge() {
            [i64::MIN, i64::MAX, 0, -1, 1][self.rng.random_range(0..5)]
        } else {
            self.rng.random()
        }
    }
    /// Uniform (a byte has no edge the codec treats apart).
    pub fn u8(&mut self) -> u8 {
        self.rng.random()
    }
    /// Either, evenly.
    pub fn bool(&mut self) -> bool {
        self.rng.random()
    }

    /// A quarter edge values (signed zeros, infinities, NaNs with payloads, subnormals, MIN,
    /// MAX, EPSILON, 1), else half ordinary magnitudes in ±1e6 and half any bit pattern.
    pub fn f64(&mut self) -> f64 {
        let bits = if self.edge() {
            EDGE_F64[self.rng.random_range(0..EDGE_F64.len())]
        } else if self.rng.random_bool(0.5) {
            // Ordinary magnitudes, the common case on the rig.
            return self.rng.random_range(-1e6..1e6);
        } else {
            self.rng.random()
        };
        f64::from_bits(bits)
    }

    /// As [`Self::f64`] (ordinary magnitudes in ±1e4), but every NaN quiet (see the module
    /// docs: Python would quiet a signalling one).
    pub fn f32(&mut self) -> f32 {
        let bits = if self.edge() {
            EDGE_F32[self.rng.random_range(0..EDGE_F32.len())]
        } else if self.rng.random_bool(0.5) {
            return self.rng.random_range(-1e4f32..1e4f32);
        } else {
            self.rng.random()
        };
        let v = f32::from_bits(bits);
        if v.is_nan() {
            f32::from_bits(bits | 0x0040_0000)
        } else {
            v
        }
    }

    /// A length in `0..=size`, empty a third of the time.
    pub fn array_len(&mut self) -> usize {
        if self.rng.random_bool(0.33) {
            0
        } else {
            self.rng.random_range(0..=self.size)
        }
    }

    /// [`Self::array_len`] characters from ASCII, 2-, 3- and 4-byte UTF-8 and NUL.
    pub fn string(&mut self) -> String {
        let n = self.array_len();
        (0..n)
            .map(|_| CHARS[self.rng.random_range(0..CHARS.len())])
            .collect()
    }

    fn array<T, const N: usize>(&mut self, mut f: impl FnMut(&mut Self) -> T) -> [T; N] {
        std::array::from_fn(|_| f(self))
    }

    fn vec<T>(&mut self, n: usize, mut f: impl FnMut(&mut Self) -> T) -> Vec<T> {
        (0..n).map(|_| f(self)).collect()
    }

    /// A `demo.point_t`.
    pub fn point(&mut self) -> demo::point_t {
        demo::point_t {
            x: self.f64(),
            y: self.f64(),
            label: self.string(),
        }
    }

    /// A `demo.sample_t`, its length field `n` matching `v`.
    pub fn sample(&mut self) -> demo::sample_t {
        let n = self.array_len();
        demo::sample_t {
            utime: self.i64(),
            x: self.array(Self::f64),
            n: n as i32,
            v: self.vec(n, Self::f32),
            name: self.string(),
            ok: self.bool(),
            raw: self.array(Self::u8),
            origin: self.point(),
        }
    }

    /// A `demo.matrix_t`, `rows` × `cols` matching its variable dimensions.
    pub fn matrix(&mut self) -> demo::matrix_t {
        let rows = self.array_len();
        let cols = self.array_len();
        demo::matrix_t {
            i8: self.i8(),
            i16: self.i16(),
            rows: rows as i32,
            cols: cols as i32,
            m: self.vec(rows, |g| g.vec(cols, Self::f64)),
            fixed2d: self.array(|g| g.array(Self::i16)),
            grid: self.array(|g| g.vec(cols, Self::point)),
            tags: self.vec(rows, Self::string),
            flags: self.array(Self::bool),
            inner: self.sample(),
        }
    }

    /// A tree at most `depth` levels deep (the type is self-recursive).
    pub fn tree(&mut self, depth: usize) -> other::tree_t {
        let n = if depth == 0 {
            0
        } else {
            self.rng.random_range(0..=3usize)
        };
        other::tree_t {
            nkids: n as i32,
            kids: self.vec(n, |g| g.tree(depth.saturating_sub(1))),
            label: self.string(),
        }
    }

    /// An `other.wrap_t` (a type of another package holding `demo` types).
    pub fn wrap(&mut self) -> other::wrap_t {
        other::wrap_t {
            t: self.i64(),
            pts: self.array(Self::point),
            s: self.sample(),
            blob: self.array(|g| g.array(Self::u8)),
        }
    }

    /// A `plain_t` (the fixture schema without a package).
    pub fn plain(&mut self) -> plain_t {
        plain_t {
            a: self.i32(),
            b: self.array(Self::i8),
        }
    }
}
