//! Every input the fuzzers found (fuzz/regressions/<target>/) and the committed scenes, replayed
//! on stable Rust against the fuzz targets' own contracts (fuzz/checks.rs).
#![allow(clippy::unwrap_used)] // helpers of a test: a failed unwrap is a failed test

#[path = "../fuzz/checks.rs"]
mod checks;

use std::path::Path;

/// A fuzz target's contract.
type Check = fn(&[u8]);

fn replay(dir: &Path, check: Check) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else { return 0 };
    let mut n = 0;
    for e in entries {
        let path = e.unwrap().path();
        if path.is_file() {
            check(&std::fs::read(&path).unwrap());
            n += 1;
        }
    }
    n
}

#[test]
fn fuzz_regressions_and_seeds_keep_their_contracts() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let targets: [(&str, Check); 4] =
        [("scene", checks::scene), ("obj", checks::obj), ("polygon", checks::polygon), ("image", checks::image)];
    for (name, check) in targets {
        replay(&root.join("fuzz/regressions").join(name), check);
    }
    // The seed corpora the fuzz runs start from.
    assert!(replay(&root.join("scenes"), checks::scene) >= 9);
    assert!(replay(&root.join("scenes/hard"), checks::scene) >= 19);
    assert!(replay(&root.join("scenes/models"), checks::obj) >= 5);
    assert!(replay(&root.join("scenes/textures"), checks::image) >= 2);
    assert!(replay(&root.join("tests/golden"), checks::image) >= 9);
    // gpurt's own tiles and partials, so the fuzzer starts inside the tile reader.
    assert!(replay(&root.join("fuzz/seeds/image"), checks::image) >= 3);
}
