//! `hsc-log export --format parquet`: one Parquet file per channel and type, with exactly the CSV
//! export's columns (the event's `log_timestamp_us`, then one column per scalar, arrays
//! flattened with indices, variable arrays as wide as the longest seen), typed as the schema
//! declares them: int8/int16/int32/int64, byte as uint8, boolean, float, double, string (UTF-8).
//! Cells the CSV leaves empty (a shorter variable array) are nulls.
//!
//! Streamed: each file buffers at most [`ROW_GROUP_CELLS`] cells and writes them out as a row
//! group, so memory stays flat however long the log. Pages are LZ4_RAW-compressed (lz4_flex, pure Rust).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::sync::Arc;

use anyhow::Context;
use lcm_gen::ir::Primitive;
use parquet::basic::{Compression, LogicalType, Repetition, Type as Physical};
use parquet::data_type::{
    BoolType, ByteArray, ByteArrayType, DoubleType, FloatType, Int32Type, Int64Type,
};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::Type;

use super::columns::{Column, cells};
use crate::schema::{Scalar, ScalarVisitor, Shape, Slot, Value};

/// Cells buffered per file before a row group is written (about 8 MB of doubles).
pub const ROW_GROUP_CELLS: usize = 1 << 20;

/// The first column, as in the CSV export: the event's log timestamp, µs since the Unix epoch.
pub const TIME_COLUMN: &str = "log_timestamp_us";

/// One column's buffered values and definition levels (1 = value, 0 = null).
#[derive(Debug)]
enum Buf {
    I32(Vec<i32>),
    I64(Vec<i64>),
    F32(Vec<f32>),
    F64(Vec<f64>),
    Bool(Vec<bool>),
    Bytes(Vec<ByteArray>),
}

/// Physical type, logical type and empty buffer of a primitive.
fn kind(p: Primitive) -> (Physical, Option<LogicalType>, Buf) {
    match p {
        Primitive::Int8 => (
            Physical::INT32,
            Some(LogicalType::integer(8, true)),
            Buf::I32(Vec::new()),
        ),
        Primitive::Int16 => (
            Physical::INT32,
            Some(LogicalType::integer(16, true)),
            Buf::I32(Vec::new()),
        ),
        Primitive::Int32 => (Physical::INT32, None, Buf::I32(Vec::new())),
        Primitive::Int64 => (Physical::INT64, None, Buf::I64(Vec::new())),
        Primitive::Byte => (
            Physical::INT32,
            Some(LogicalType::integer(8, false)),
            Buf::I32(Vec::new()),
        ),
        Primitive::Boolean => (Physical::BOOLEAN, None, Buf::Bool(Vec::new())),
        Primitive::Float => (Physical::FLOAT, None, Buf::F32(Vec::new())),
        Primitive::Double => (Physical::DOUBLE, None, Buf::F64(Vec::new())),
        Primitive::String => (
            Physical::BYTE_ARRAY,
            Some(LogicalType::String),
            Buf::Bytes(Vec::new()),
        ),
    }
}

impl Buf {
    /// Appends a value if it fits the column's type; returns whether it did.
    fn push(&mut self, v: &Value) -> bool {
        match (self, v) {
            (Buf::I32(b), Value::I8(x)) => b.push(i32::from(*x)),
            (Buf::I32(b), Value::I16(x)) => b.push(i32::from(*x)),
            (Buf::I32(b), Value::I32(x)) => b.push(*x),
            (Buf::I32(b), Value::Byte(x)) => b.push(i32::from(*x)),
            (Buf::I64(b), Value::I64(x)) => b.push(*x),
            (Buf::F32(b), Value::F32(x)) => b.push(*x),
            (Buf::F64(b), Value::F64(x)) => b.push(*x),
            (Buf::Bool(b), Value::Bool(x)) => b.push(*x),
            (Buf::Bytes(b), Value::Str(s)) => b.push(ByteArray::from(s.as_bytes().to_vec())),
            _ => return false,
        }
        true
    }

    /// [`Buf::push`] for a scalar straight off the wire (strings: invalid UTF-8 replaced, as
    /// the value tree and the CSV do).
    fn push_scalar(&mut self, v: &Scalar<'_>) -> bool {
        match (self, *v) {
            (Buf::I32(b), Scalar::I8(x)) => b.push(i32::from(x)),
            (Buf::I32(b), Scalar::I16(x)) => b.push(i32::from(x)),
            (Buf::I32(b), Scalar::I32(x)) => b.push(x),
            (Buf::I32(b), Scalar::Byte(x)) => b.push(i32::from(x)),
            (Buf::I64(b), Scalar::I64(x)) => b.push(x),
            (Buf::F32(b), Scalar::F32(x)) => b.push(x),
            (Buf::F64(b), Scalar::F64(x)) => b.push(x),
            (Buf::Bool(b), Scalar::Bool(x)) => b.push(x),
            (Buf::Bytes(b), Scalar::Str(x)) => b.push(ByteArray::from(
                String::from_utf8_lossy(x).into_owned().into_bytes(),
            )),
            _ => return false,
        }
        true
    }

    fn clear(&mut self) {
        match self {
            Buf::I32(b) => b.clear(),
            Buf::I64(b) => b.clear(),
            Buf::F32(b) => b.clear(),
            Buf::F64(b) => b.clear(),
            Buf::Bool(b) => b.clear(),
            Buf::Bytes(b) => b.clear(),
        }
    }
}

/// One open Parquet file and its buffered row group.
pub struct ParquetFile {
    shape: Shape,
    writer: SerializedFileWriter<BufWriter<File>>,
    time: Vec<i64>,
    bufs: Vec<Buf>,
    defs: Vec<Vec<i16>>,
    rows: usize,
    cells_per_row: usize,
}

impl std::fmt::Debug for ParquetFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ParquetFile")
            .field("columns", &self.bufs.len())
            .field("rows", &self.rows)
            .finish_non_exhaustive()
    }
}

impl ParquetFile {
    /// Creates `path` with the columns of one (channel, type).
    pub fn create(
        path: &Path,
        channel: &str,
        type_name: &str,
        shape: Shape,
        cols: &[Column],
    ) -> anyhow::Result<Self> {
        let mut fields = Vec::with_capacity(cols.len() + 1);
        fields.push(Arc::new(
            Type::primitive_type_builder(TIME_COLUMN, Physical::INT64)
                .with_repetition(Repetition::REQUIRED)
                .build()?,
        ));
        let mut bufs = Vec::with_capacity(cols.len());
        for c in cols {
            let (physical, logical, buf) = kind(c.prim);
            fields.push(Arc::new(
                Type::primitive_type_builder(&c.name, physical)
                    .with_repetition(Repetition::OPTIONAL)
                    .with_logical_type(logical)
                    .build()
                    .with_context(|| format!("column {}", c.name))?,
            ));
            bufs.push(buf);
        }
        let schema = Type::group_type_builder("schema")
            .with_fields(fields)
            .build()?;
        let props = WriterProperties::builder()
            .set_compression(Compression::LZ4_RAW)
            .set_created_by(format!("hsc-log {}", env!("CARGO_PKG_VERSION")))
            .set_key_value_metadata(Some(vec![
                KeyValue::new("hsc.channel".to_owned(), channel.to_owned()),
                KeyValue::new("hsc.type".to_owned(), type_name.to_owned()),
            ]))
            .build();
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let writer =
            SerializedFileWriter::new(BufWriter::new(file), Arc::new(schema), Arc::new(props))?;
        Ok(ParquetFile {
            defs: vec![Vec::new(); bufs.len()],
            cells_per_row: bufs.len() + 1,
            bufs,
            shape,
            writer,
            time: Vec::new(),
            rows: 0,
        })
    }

    /// Columns besides the timestamp.
    pub fn width(&self) -> usize {
        self.bufs.len()
    }

    /// Adds one message as a row.
    pub fn push(&mut self, timestamp_us: i64, v: &Value) -> anyhow::Result<()> {
        let mut row = Vec::with_capacity(self.bufs.len());
        cells(&self.shape, v, &mut row);
        self.time.push(timestamp_us);
        for (i, (buf, def)) in self.bufs.iter_mut().zip(&mut self.defs).enumerate() {
            let ok = row
                .get(i)
                .copied()
                .flatten()
                .is_some_and(|cell| buf.push(cell));
            def.push(i16::from(ok));
        }
        self.end_row()
    }

    /// Adds one message of a fixed-shape type as a row, from its scalars in column order
    /// (the schema decoder's [`crate::schema::Decoder::visit`]).
    pub fn push_scalars(&mut self, timestamp_us: i64, row: &[Scalar<'_>]) -> anyhow::Result<()> {
        self.time.push(timestamp_us);
        for (i, (buf, def)) in self.bufs.iter_mut().zip(&mut self.defs).enumerate() {
            let ok = row.get(i).is_some_and(|cell| buf.push_scalar(cell));
            def.push(i16::from(ok));
        }
        self.end_row()
    }

    fn end_row(&mut self) -> anyhow::Result<()> {
        self.rows += 1;
        if self.rows * self.cells_per_row >= ROW_GROUP_CELLS {
            self.flush()?;
        }
        Ok(())
    }

    /// Writes the buffered rows as one row group.
    fn flush(&mut self) -> anyhow::Result<()> {
        if self.rows == 0 {
            return Ok(());
        }
        let mut rg = self.writer.next_row_group()?;
        let mut i = 0usize;
        while let Some(mut col) = rg.next_column()? {
            if i == 0 {
                col.typed::<Int64Type>()
                    .write_batch(&self.time, None, None)?;
            } else {
                let def = Some(self.defs[i - 1].as_slice());
                match &self.bufs[i - 1] {
                    Buf::I32(b) => col.typed::<Int32Type>().write_batch(b, def, None)?,
                    Buf::I64(b) => col.typed::<Int64Type>().write_batch(b, def, None)?,
                    Buf::F32(b) => col.typed::<FloatType>().write_batch(b, def, None)?,
                    Buf::F64(b) => col.typed::<DoubleType>().write_batch(b, def, None)?,
                    Buf::Bool(b) => col.typed::<BoolType>().write_batch(b, def, None)?,
                    Buf::Bytes(b) => col.typed::<ByteArrayType>().write_batch(b, def, None)?,
                };
            }
            col.close()?;
            i += 1;
        }
        rg.close()?;
        self.time.clear();
        for b in &mut self.bufs {
            b.clear();
        }
        for d in &mut self.defs {
            d.clear();
        }
        self.rows = 0;
        Ok(())
    }

    /// Writes the last row group and the footer.
    pub fn finish(mut self) -> anyhow::Result<()> {
        self.flush()?;
        let mut inner = self.writer.into_inner()?;
        std::io::Write::flush(&mut inner)?;
        Ok(())
    }
}

/// A message's scalars in column order, kept only once the whole message decoded.
#[derive(Debug, Default)]
pub struct Collect<'a>(pub Vec<Scalar<'a>>);

impl<'a> ScalarVisitor<'a> for Collect<'a> {
    fn scalar(&mut self, _at: Slot, v: Scalar<'a>) {
        self.0.push(v);
    }
}

/// The open files of an export, by (channel, type).
pub type Files = BTreeMap<(String, String), ParquetFile>;
