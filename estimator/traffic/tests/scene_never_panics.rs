//! Property test of the scene-file parser: a valid `scenes-v1` text with random edits gives a
//! scene that passes validation or an error naming the file, never a panic.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use proptest::prelude::*;
use traffic::generate::{generate_scene, GenerateParams};
use traffic::scene_json::{from_json_str, to_json_string};

fn small_scene_text() -> String {
    let scene = generate_scene(&GenerateParams::new(2, [100.0, 40.0], 3.0, 5)).expect("generate");
    to_json_string(&scene)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]

    #[test]
    fn mutated_scene_files_never_panic(edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..3), 0..10)) {
        let mut bytes = small_scene_text().into_bytes();
        for (at, b, op) in edits {
            if bytes.is_empty() {
                break;
            }
            let i = at.index(bytes.len());
            match op {
                0 => bytes[i] = b,
                1 => bytes.insert(i, b),
                _ => {
                    bytes.remove(i);
                }
            }
        }
        let text = String::from_utf8_lossy(&bytes);
        match from_json_str(&text, "scene.json") {
            Ok(scene) => prop_assert!(scene.validate().is_ok()),
            Err(e) => prop_assert!(e.to_string().contains("scene.json"), "{e}"),
        }
    }
}
