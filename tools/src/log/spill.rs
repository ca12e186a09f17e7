//! The CSV rows of a type with variable arrays, written once: the first pass of `hsc-log
//! export` formats each message at its own width into a spill file, marking where each of its
//! outermost arrays ends and how many elements it had; once the longest arrays are known, the
//! rows are copied into the CSV with the missing elements' empty cells inserted at the marks.
//! Without it those channels were read, decoded and formatted a second time.
//!
//! Only types whose variable arrays are all outermost arrays (not inside another array) with
//! elements of a fixed shape qualify ([`spillable`]): there an array's missing elements are
//! `elem width` empty cells at its end, whatever the message. The hsc intents (`preview[n]`)
//! and `pts[n]` of fixed structs qualify; `double m[3][n]` or arrays of structs holding
//! variable arrays do not and keep the second pass.
//!
//! A record: row length (u32 LE), the row (the time cell and `,cell` per scalar, no newline),
//! the number of marks (u32 LE), then per outermost array in walk order its end offset in the
//! row and its element count (u32 LE each).

use std::io::Read;

use crate::schema::Shape;
use crate::schema::registry::{Elem, Registry};
use crate::schema::walk::{Scalar, Visitor};

/// Whether the CSV rows of the type at `idx` can go through a spill (see the module doc).
pub(crate) fn spillable(reg: &Registry, idx: usize) -> bool {
    fn ok(reg: &Registry, idx: usize, depth: usize) -> bool {
        let Some(t) = reg.types.get(idx) else {
            return false;
        };
        if depth > 32 {
            return false;
        }
        t.members.iter().all(|m| match (m.dims.is_empty(), m.elem) {
            (true, Elem::Prim(_)) => true,
            (true, Elem::Struct(j)) => ok(reg, j, depth + 1),
            (false, elem) => {
                // Every dimension but the outermost fixed, and the elements of a fixed shape.
                let inner_fixed = m.dims[1..]
                    .iter()
                    .all(|d| matches!(d, crate::schema::registry::DimLayout::Fixed(_)));
                let elem_fixed = match elem {
                    Elem::Prim(_) => true,
                    Elem::Struct(j) => reg.types.get(j).is_some_and(|s| s.is_fixed_shape()),
                };
                inner_fixed && elem_fixed
            }
        })
    }
    ok(reg, idx, 0)
}

/// A message's CSV cells at its own width: `,cell` per scalar into `out`, and per outermost
/// array its end (relative to `row_start`) and element count into `marks`.
pub(crate) struct SpillCells<'o> {
    pub(crate) out: &'o mut Vec<u8>,
    pub(crate) marks: &'o mut Vec<(u32, u32)>,
    pub(crate) row_start: usize,
    /// Open arrays.
    pub(crate) depth: usize,
    /// The outermost open array's length.
    pub(crate) len: usize,
}

impl<'a> Visitor<'a> for SpillCells<'_> {
    fn begin_array(&mut self, len: usize) {
        if self.depth == 0 {
            self.len = len;
        }
        self.depth += 1;
    }
    fn end_array(&mut self) {
        self.depth = self.depth.saturating_sub(1);
        if self.depth == 0 {
            let end = (self.out.len() - self.row_start) as u32;
            self.marks.push((end, self.len as u32));
        }
    }
    #[inline]
    fn scalar(&mut self, s: Scalar<'a>) {
        self.out.push(b',');
        crate::schema::plan::push_csv_scalar(self.out, s);
    }
}

/// Appends one record: `row` (the row's bytes from `row_start` to the end of `out`, moved
/// behind the length) and `marks`.
pub(crate) fn finish_record(out: &mut Vec<u8>, len_at: usize, marks: &[(u32, u32)]) {
    let row_len = (out.len() - len_at - 4) as u32;
    if let Some(b) = out.get_mut(len_at..len_at + 4) {
        b.copy_from_slice(&row_len.to_le_bytes());
    }
    out.extend_from_slice(&(marks.len() as u32).to_le_bytes());
    for &(end, n) in marks {
        out.extend_from_slice(&end.to_le_bytes());
        out.extend_from_slice(&n.to_le_bytes());
    }
}

/// The outermost arrays of a shape in walk order: (longest length, cells per element).
pub(crate) fn arrays(shape: &Shape) -> Vec<(usize, usize)> {
    fn go(s: &Shape, out: &mut Vec<(usize, usize)>) {
        match s {
            Shape::Struct(fields) => fields.iter().for_each(|(_, f)| go(f, out)),
            Shape::Array { len, elem } => out.push((*len, elem.width())),
            Shape::Empty | Shape::Scalar => {}
        }
    }
    let mut out = Vec::new();
    go(shape, &mut out);
    out
}

/// Why a spill file could not be replayed.
#[derive(Debug, thiserror::Error)]
pub(crate) enum ReplayError {
    /// Reading the spill failed.
    #[error("reading the spill: {0}")]
    Io(#[from] std::io::Error),
    /// The spill does not hold what this module wrote (a bug, or the file was changed).
    #[error("spill record {0} is malformed")]
    Malformed(u64),
}

/// Reads the records of `spill` and hands `emit` each CSV row (newline-terminated) with the
/// empty cells of the elements shorter arrays lack, `arrays` being the final shape's
/// [`arrays`]; `emit` gets the rows in batches of about `chunk` bytes. Returns the rows.
pub(crate) fn replay(
    mut spill: impl Read,
    arrays: &[(usize, usize)],
    chunk: usize,
    mut emit: impl FnMut(&[u8]) -> std::io::Result<()>,
) -> Result<u64, ReplayError> {
    let mut out = Vec::with_capacity(chunk + 4096);
    let mut row = Vec::new();
    let mut marks = Vec::new();
    let mut rows = 0u64;
    let mut word = [0u8; 4];
    loop {
        match spill.read_exact(&mut word) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => break,
            Err(e) => return Err(e.into()),
        }
        let row_len = u32::from_le_bytes(word) as usize;
        row.resize(row_len, 0);
        spill.read_exact(&mut row)?;
        spill.read_exact(&mut word)?;
        let n = u32::from_le_bytes(word) as usize;
        if n != arrays.len() {
            return Err(ReplayError::Malformed(rows));
        }
        marks.resize(n * 8, 0);
        spill.read_exact(&mut marks)?;
        let mut at = 0usize;
        for (m, &(len, width)) in marks.chunks_exact(8).zip(arrays) {
            let end = u32::from_le_bytes([m[0], m[1], m[2], m[3]]) as usize;
            let count = u32::from_le_bytes([m[4], m[5], m[6], m[7]]) as usize;
            let Some(cells) = row.get(at..end) else {
                return Err(ReplayError::Malformed(rows));
            };
            out.extend_from_slice(cells);
            let missing = len.saturating_sub(count) * width;
            out.resize(out.len() + missing, b',');
            at = end;
        }
        out.extend_from_slice(row.get(at..).unwrap_or_default());
        out.push(b'\n');
        rows += 1;
        if out.len() >= chunk {
            emit(&out)?;
            out.clear();
        }
    }
    if !out.is_empty() {
        emit(&out)?;
    }
    Ok(rows)
}
