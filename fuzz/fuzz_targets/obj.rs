//! Fuzz the obj reader through the entry point `read_mesh` uses.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    common::check(
        data,
        Some(psi_io::FileKind::Obj),
        std::path::Path::new("fuzz.obj"),
    );
});
