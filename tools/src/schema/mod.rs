//! Runtime, schema-driven LCM decoding: any message whose type is known from `.lcm` text at run
//! time (the embedded `hsc` schemas plus `--types DIR`) decodes to a [`Value`] tree without
//! generated code. Shared by `hsc-log` (info, export) and `hsc-spy`.
//!
//! - [`value`]: [`Value`], the decoded tree (struct fields in schema order, arrays, primitives).
//! - [`registry`]: [`Registry`], types compiled from a `lcm_gen::TypeSet`, keyed by the full
//!   recursive fingerprint; the embedded `hsc` schemas.
//! - [`plan`]: **the decode API for every reader of logs** ([`Decoder`]: a type's leaves and
//!   columns, a message's scalars in column order, its JSON object), over plans compiled once
//!   per type (fixed-size types by offset).
//! - [`walk`]: the one decode path, bytes walked in schema order into a [`walk::Visitor`]
//!   (never panicking, allocation bounded by the input).
//! - [`decode`]: bytes to [`Value`] (the tree-building visitor).
//! - [`text`]: scalars formatted straight into byte buffers (CSV and JSON text, exact).
//! - [`flatten`]: [`Shape`], one CSV column per scalar (`m[1][2]`, `origin.x`), variable arrays
//!   widened to the longest seen.
//! - [`json`]: [`Value`] to `serde_json::Value` for JSON lines.

pub mod decode;
mod embedded;
pub mod flatten;
pub mod json;
pub mod plan;
pub mod registry;
pub mod text;
pub mod value;
pub mod walk;

#[cfg(test)]
mod tests;

pub use decode::DecodeError;
pub use flatten::Shape;
pub use plan::{Column, Decoder, Dim, Leaf, NO_LEAF, ScalarKind, ScalarVisitor, Slot, TypeLayout};
pub use registry::{Registry, RegistryError, TypeInfo};
pub use value::{StructValue, Value};
pub use walk::{Scalar, Visitor, Walker};
