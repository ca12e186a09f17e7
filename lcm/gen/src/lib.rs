//! LCM type-language parser, fingerprints and Rust code generator.
