//! LCM type-language parser, official fingerprints and Rust code generator.
//!
//! Module map:
//! - [`lexer`]: schema text to tokens with line/column, comments kept for docs.
//! - [`mod@parser`]: tokens to the [`ir`] of one file, with lcm-gen's per-struct semantic checks.
//! - [`ir`]: the parsed types (package, members, dimensions, consts, locations).
//! - [`literal`]: integer and floating literal rules shared by parser and IR.
//! - [`mod@resolve`]: joins files into a [`TypeSet`]: cross-file references, duplicate types,
//!   by-value self-containment, minimum sizes, fingerprints.
//! - [`hash`]: official base hash and recursive fingerprint (spec 4.1, 4.2).
//! - [`emit`]: the Rust emitter (one `include!`-able source string for a whole set).
//! - [`compile`](compile()): the only I/O: read schemas, generate, write if changed (build.rs);
//!   [`generate_into_out_dir`] / [`build_script_main`]: a crate's schema folder into `$OUT_DIR`.
//!
//! Parser, hasher and emitter are pure functions of strings; only `compile` (and the two
//! build-script helpers around it) touch files.
//!
//! In a build script (`lcm-gen` as a build-dependency):
//!
//! ```no_run
//! let out = std::path::Path::new(&std::env::var("OUT_DIR").unwrap()).join("types.rs");
//! lcm_gen::compile(&["schemas/point_t.lcm"], &out).unwrap();
//! // and in lib.rs: include!(concat!(env!("OUT_DIR"), "/types.rs"));
//! ```
//!
//! The generated text needs the `lcm` and `serde` (with `derive`) crates as dependencies.

#![warn(missing_docs)]

pub mod emit;
pub mod error;
pub mod hash;
pub mod ir;
pub mod lexer;
pub mod literal;
pub mod parser;
pub mod resolve;

mod build;

pub use build::{
    SchemaDir, build_script_main, compile, generate_into_out_dir, load, schemas_below,
};
pub use emit::generate_rust;
pub use error::{Error, SchemaError};
pub use hash::base_hash;
pub use parser::parse;
pub use resolve::{TypeSet, resolve};
