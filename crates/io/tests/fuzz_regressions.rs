//! Inputs the fuzz targets found (`tests/corpus/fuzz`) and the valid corpus, put through the
//! fuzz targets' check: read; if valid, write as PLY and OBJ, read back, compare.

use psi_io::FileKind;
use std::path::Path;

#[path = "../../../fuzz/fuzz_targets/common.rs"]
mod common;
use common::check;

#[test]
fn fuzz_findings_and_valid_corpus_round_trip() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus");
    let mut n = 0;
    for dir in ["fuzz", "good"] {
        for entry in std::fs::read_dir(root.join(dir)).unwrap() {
            let path = entry.unwrap().path();
            let data = std::fs::read(&path).unwrap();
            check(&data, FileKind::from_path(&path), &path);
            n += 1;
        }
    }
    assert!(n >= 7);
}
