//! Generates the Rust types of the official LCM test schemas (`types/**/*.lcm`, copied from
//! lcm-proj/lcm `test/types/`, one folder per package) into `$OUT_DIR/lcmtest_types.rs` with
//! our `lcm-gen`, the way `lcmtypes/build.rs` does for the `hsc` schemas.

fn main() {
    lcm_gen::build_script_main(lcm_gen::SchemaDir::Tree("types"), "lcmtest_types.rs");
}
