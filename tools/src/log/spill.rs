//! The CSV rows of a type with variable arrays, formatted once: a worker of `hsc-log export`'s
//! first pass formats each message at its own width, marking where each of its outermost
//! arrays ends and how many elements it had ([`SpillCells`], [`finish_record`]); the writer pads
//! the rows to the longest arrays seen so far ([`pad_records`]) and keeps a small side record
//! per row. Only if a longer array turns up after rows were written is the file rewritten once
//! at the end, to the final widths ([`repad`]). Without this those channels were read, decoded
//! and formatted a second time.
//!
//! Only types whose variable arrays are all outermost arrays (not inside another array) with
//! elements of a fixed shape qualify ([`spillable`]): there an array's missing elements are
//! `elem width` empty cells at its end, whatever the message. The hsc intents (`preview[n]`)
//! and `pts[n]` of fixed structs qualify; `double m[3][n]` or arrays of structs holding
//! variable arrays do not and keep the second pass.
//!
//! A worker's record: row length (u32 LE), the row (the time cell and `,cell` per scalar, no
//! newline), the number of marks (u32 LE), then per outermost array in walk order its end
//! offset in the row and its element count (u32 LE each).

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

/// Why spilled rows could not be padded.
#[derive(Debug, thiserror::Error)]
pub(crate) enum PadError {
    /// Reading the rows or their side records failed.
    #[error("reading padded rows: {0}")]
    Io(#[from] std::io::Error),
    /// The records do not hold what this module wrote (a bug, or the files were changed).
    #[error("row {0} of the spilled rows is malformed")]
    Malformed(u64),
}

fn u32_at(b: &[u8], at: usize) -> Option<usize> {
    let w: [u8; 4] = b.get(at..at.checked_add(4)?)?.try_into().ok()?;
    Some(u32::from_le_bytes(w) as usize)
}

/// Splits the first record of `b`: (row, marks as 8-byte pairs, the records after it).
fn split_record(b: &[u8]) -> Option<(&[u8], &[u8], &[u8])> {
    let row_len = u32_at(b, 0)?;
    let row = b.get(4..4 + row_len)?;
    let n = u32_at(b, 4 + row_len)?;
    let marks_end = (8 + row_len).checked_add(n.checked_mul(8)?)?;
    let marks = b.get(8 + row_len..marks_end)?;
    Some((row, marks, b.get(marks_end..)?))
}

/// Writes the records of a batch (from [`finish_record`]) as CSV rows padded to `arrays` (the
/// shape's [`arrays`] so far) into `out`, and per row a side record into `side`: the row's
/// length in `out` (newline included), the number of arrays, then per array its end in the
/// unpadded row, its count, and the length and element width it was padded to (u32 LE each),
/// all [`repad`] needs should the shape grow later. Returns the rows.
pub(crate) fn pad_records(
    records: &[u8],
    arrays: &[(usize, usize)],
    out: &mut Vec<u8>,
    side: &mut Vec<u8>,
) -> Result<u64, PadError> {
    let mut rest = records;
    let mut rows = 0u64;
    while !rest.is_empty() {
        let (row, marks, next) = split_record(rest).ok_or(PadError::Malformed(rows))?;
        if marks.len() / 8 != arrays.len() {
            return Err(PadError::Malformed(rows));
        }
        let start = out.len();
        let side_at = side.len();
        side.extend_from_slice(&[0; 4]);
        side.extend_from_slice(&(arrays.len() as u32).to_le_bytes());
        let mut at = 0usize;
        for (m, &(len, width)) in marks.chunks_exact(8).zip(arrays) {
            let (end, count) = (u32_at(m, 0).unwrap_or(0), u32_at(m, 4).unwrap_or(0));
            let cells = row.get(at..end).ok_or(PadError::Malformed(rows))?;
            out.extend_from_slice(cells);
            out.resize(out.len() + len.saturating_sub(count) * width, b',');
            for x in [end, count, len, width] {
                side.extend_from_slice(&(x as u32).to_le_bytes());
            }
            at = end;
        }
        out.extend_from_slice(row.get(at..).unwrap_or_default());
        out.push(b'\n');
        let written = ((out.len() - start) as u32).to_le_bytes();
        side[side_at..side_at + 4].copy_from_slice(&written);
        rows += 1;
        rest = next;
    }
    Ok(rows)
}

/// Reads rows written by [`pad_records`] (`rows`, after the header) with their side records
/// (`side`) and hands `emit` each row padded to `arrays` (the final shape's [`arrays`]) in
/// batches of about `chunk` bytes; returns the rows.
pub(crate) fn repad(
    mut rows_in: impl Read,
    mut side: impl Read,
    arrays: &[(usize, usize)],
    chunk: usize,
    mut emit: impl FnMut(&[u8]) -> std::io::Result<()>,
) -> Result<u64, PadError> {
    let mut out = Vec::with_capacity(chunk + 4096);
    let mut row = Vec::new();
    let mut marks = Vec::new();
    let mut rows = 0u64;
    let mut head = [0u8; 8];
    loop {
        match side.read_exact(&mut head) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => break,
            Err(e) => return Err(e.into()),
        }
        let (row_len, n) = (u32_at(&head, 0).unwrap_or(0), u32_at(&head, 4).unwrap_or(0));
        if n != arrays.len() {
            return Err(PadError::Malformed(rows));
        }
        marks.resize(n * 16, 0);
        side.read_exact(&mut marks)?;
        row.resize(row_len, 0);
        rows_in.read_exact(&mut row)?;
        // Positions in the padded row read and in the unpadded row it came from.
        let (mut at, mut at_cells) = (0usize, 0usize);
        for (m, &(len, width)) in marks.chunks_exact(16).zip(arrays) {
            let [end, count, used_len, used_width] =
                [0, 4, 8, 12].map(|o| u32_at(m, o).unwrap_or(0));
            let seg = end.checked_sub(at_cells).ok_or(PadError::Malformed(rows))?;
            let cells = row.get(at..at + seg).ok_or(PadError::Malformed(rows))?;
            out.extend_from_slice(cells);
            out.resize(out.len() + len.saturating_sub(count) * width, b',');
            at += seg + used_len.saturating_sub(count) * used_width;
            at_cells = end;
        }
        // The cells after the last array and the newline.
        out.extend_from_slice(row.get(at..).ok_or(PadError::Malformed(rows))?);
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
