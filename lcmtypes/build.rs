//! Generates the Rust types for every `hsc/*.lcm` schema into `$OUT_DIR/lcmtypes.rs` (a missing
//! `hsc/` folder means no types).

fn main() {
    lcm_gen::build_script_main(lcm_gen::SchemaDir::Flat("hsc"), "lcmtypes.rs");
}
