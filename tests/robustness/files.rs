//! JSON files: `Params::load`, `calib::load_rig` and `Cell::load` on edited presets, rigs and
//! cell files.

use crate::{
    PAPER_RIG, PRESETS, assert_memory_bounded, assert_names_file_and_place, config, fresh,
    manifest_file, number_text, scratch, within,
};
use coilpick::Params;
use coilpick::calib::{self, RectifiedRig, RobotFromCamera, StereoRig, load_rig};
use coilpick::sim::Cell;
use coilpick::vision::Pipeline;
use coilpick::workcell::CellFrame;
use nalgebra::{Point2, Point3};
use proptest::prelude::*;
use proptest::sample::Index;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::LazyLock;
use std::time::Duration;

/// Whether a number's replacement is not JSON at all (or out of f64's range).
fn not_a_json_number(text: &str) -> bool {
    serde_json::from_str::<f64>(text).is_err()
}

/// A value of another type for a field.
fn other_value() -> impl Strategy<Value = Value> {
    prop::sample::select(vec![
        Value::Null,
        Value::Bool(true),
        Value::String(String::new()),
        Value::String("fixed".to_owned()),
        serde_json::json!([]),
        serde_json::json!([1.0, 2.0]),
        serde_json::json!({}),
        serde_json::json!(-1),
        serde_json::json!(1e300),
    ])
}

#[derive(Debug, Clone)]
enum JsonEdit {
    /// The `n`-th number of the text becomes `text`.
    Number(Index, String),
    /// The `n`-th key (depth first) is removed.
    DeleteKey(Index),
    /// The value of the `n`-th key becomes `value`.
    Retype(Index, Value),
    /// The text is cut at a character.
    Truncate(Index),
    /// A character is inserted.
    Insert(Index, char),
}

fn json_edit() -> impl Strategy<Value = JsonEdit> {
    prop_oneof![
        4 => (any::<Index>(), number_text()).prop_map(|(i, t)| JsonEdit::Number(i, t)),
        2 => any::<Index>().prop_map(JsonEdit::DeleteKey),
        1 => (any::<Index>(), other_value()).prop_map(|(i, v)| JsonEdit::Retype(i, v)),
        1 => any::<Index>().prop_map(JsonEdit::Truncate),
        1 => (any::<Index>(), prop::sample::select(vec!['{', '}', '[', ']', ',', ':', '"', '-', '\\', '\u{0}', 'é']))
            .prop_map(|(i, c)| JsonEdit::Insert(i, c)),
    ]
}

/// Byte spans of the numbers of a JSON text (outside strings).
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut spans = Vec::new();
    let (mut i, mut in_string) = (0, false);
    while i < b.len() {
        let c = b[i];
        if in_string {
            if c == b'\\' {
                i += 1;
            } else if c == b'"' {
                in_string = false;
            }
            i += 1;
        } else if c == b'"' {
            in_string = true;
            i += 1;
        } else if c == b'-' || c.is_ascii_digit() {
            let start = i;
            while i < b.len() && matches!(b[i], b'0'..=b'9' | b'-' | b'+' | b'.' | b'e' | b'E') {
                i += 1;
            }
            spans.push((start, i));
        } else {
            i += 1;
        }
    }
    spans
}

/// The keys of every object, depth first, as paths of (object path, key).
fn key_paths(value: &Value) -> Vec<Vec<String>> {
    fn walk(v: &Value, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
        match v {
            Value::Object(map) => {
                for (k, child) in map {
                    prefix.push(k.clone());
                    out.push(prefix.clone());
                    walk(child, prefix, out);
                    prefix.pop();
                }
            }
            Value::Array(items) => {
                for (i, child) in items.iter().enumerate() {
                    prefix.push(format!("#{i}"));
                    walk(child, prefix, out);
                    prefix.pop();
                }
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    walk(value, &mut Vec::new(), &mut out);
    out
}

/// The object holding the last segment of `path`, and that key.
fn parent_mut<'a>(root: &'a mut Value, path: &[String]) -> (&'a mut Value, String) {
    let (key, parents) = path.split_last().unwrap();
    let mut v = root;
    for seg in parents {
        v = match seg.strip_prefix('#') {
            Some(i) => &mut v[i.parse::<usize>().unwrap()],
            None => &mut v[seg.as_str()],
        };
    }
    (v, key.clone())
}

/// What a set of edits did, for the assertions.
#[derive(Debug, Default)]
struct Applied {
    /// The text no longer parses as JSON at all.
    broken_json: bool,
    /// Keys removed.
    deleted: Vec<String>,
    /// Any edit that may leave the file valid.
    other: bool,
}

fn apply_edits(text: &str, edits: &[JsonEdit]) -> (String, Applied) {
    let mut text = text.to_owned();
    let mut applied = Applied::default();
    for edit in edits {
        match edit {
            JsonEdit::Number(i, replacement) => {
                let spans = number_spans(&text);
                if spans.is_empty() {
                    continue;
                }
                let (a, b) = spans[i.index(spans.len())];
                text.replace_range(a..b, replacement);
                applied.other |= !not_a_json_number(replacement);
            }
            JsonEdit::DeleteKey(i) | JsonEdit::Retype(i, _) => {
                let Ok(mut value) = serde_json::from_str::<Value>(&text) else {
                    continue;
                };
                let keys = key_paths(&value);
                if keys.is_empty() {
                    continue;
                }
                let path = &keys[i.index(keys.len())];
                let (parent, key) = parent_mut(&mut value, path);
                if let JsonEdit::Retype(_, v) = edit {
                    parent[key.as_str()] = v.clone();
                    applied.other = true;
                } else {
                    parent.as_object_mut().unwrap().remove(&key);
                    applied.deleted.push(key);
                }
                text = serde_json::to_string_pretty(&value).unwrap();
            }
            JsonEdit::Truncate(i) => {
                let cut = i.index(text.trim_end().len());
                let cut = (0..=cut).rev().find(|&c| text.is_char_boundary(c)).unwrap();
                text.truncate(cut);
                applied.other = true;
            }
            JsonEdit::Insert(i, c) => {
                let at = i.index(text.len() + 1);
                let at = (0..=at).rev().find(|&c| text.is_char_boundary(c)).unwrap();
                text.insert(at, *c);
                applied.other = true;
            }
        }
    }
    applied.broken_json = serde_json::from_str::<Value>(&text).is_err();
    (text, applied)
}

/// The checks every loader's answer to edited text must pass: text that is not JSON (a NaN, an
/// infinity, a cut) is refused with the parser's position; a single deleted key is loaded (it
/// has a default) or refused naming it; every error names the file and the line or field.
fn check_answer<T>(result: &Result<T, String>, path: &Path, applied: &Applied) {
    match result {
        Err(message) => {
            assert_names_file_and_place(message, path);
            if let ([key], false, false) = (
                applied.deleted.as_slice(),
                applied.broken_json,
                applied.other,
            ) {
                assert!(
                    message.contains(&format!("`{key}`")),
                    "deleting `{key}` gave an error that does not name it: {message}"
                );
            }
        }
        Ok(_) => assert!(!applied.broken_json, "text that is not JSON loaded"),
    }
}

/// The rig files to mutate: the paper's ideal rig, and a calibrated-looking one (distortion,
/// turned right camera, robot transform) so that rectification runs OpenCV.
static RIGS: LazyLock<Vec<String>> = LazyLock::new(|| {
    let mut real = StereoRig::paper_env_a();
    real.name = "lab".to_owned();
    real.left.distortion = [-0.05, 0.01, 0.001, -0.0005, 0.0];
    real.right.fx_px = 4610.0;
    real.right.fy_px = 4612.0;
    real.right.cx_px = 640.0;
    real.right.cy_px = 484.0;
    real.right.distortion = [-0.04, 0.01, 0.0, 0.0, 0.001];
    real.right_from_left.rotation = [
        [0.999_982, 0.0, 0.006_000],
        [0.0, 1.0, 0.0],
        [-0.006_000, 0.0, 0.999_982],
    ];
    real.right_from_left.translation_mm = [-51.0, 0.3, 0.6];
    real.reference_plane.normal = [0.01, -0.02, (1.0f64 - 0.01 * 0.01 - 0.02 * 0.02).sqrt()];
    real.robot_from_camera = Some(RobotFromCamera {
        rotation: [[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]],
        translation_mm: [400.0, 20.0, 900.0],
        fit: None,
    });
    let dir = scratch("rig-bases");
    let path = dir.join("lab.json");
    calib::save_rig(&real, &path).unwrap();
    let lab = std::fs::read_to_string(&path).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    vec![manifest_file("calib/paper-env-a.json"), lab]
});

static JSON_DIR: LazyLock<PathBuf> = LazyLock::new(|| scratch("json"));

proptest! {
    #![proptest_config(config(96))]

    /// `Params::load` on edited presets. A preset that loads builds a pipeline and saves and
    /// loads again.
    #[test]
    fn preset_edits_are_loaded_or_refused(
        which in 0usize..3,
        edits in prop::collection::vec(json_edit(), 1..4),
    ) {
        let (text, applied) = apply_edits(&PRESETS[which], &edits);
        let path = fresh(&JSON_DIR, "preset", "json");
        std::fs::write(&path, &text).unwrap();
        let p = path.clone();
        let result = within("Params::load", Duration::from_secs(10), move || {
            Params::load(&p).map_err(|e| e.to_string())
        });
        check_answer(&result, &path, &applied);
        let loaded = result.is_ok();
        if loaded {
            let params = Params::load(&path).unwrap();
            params.validate().unwrap();
            Pipeline::new(&PAPER_RIG, params.vision.clone())
                .unwrap_or_else(|e| panic!("a loaded preset makes no pipeline: {e}"));
            let again = fresh(&JSON_DIR, "preset-saved", "json");
            params.save(&again).unwrap();
            Params::load(&again).unwrap_or_else(|e| panic!("a saved preset does not load: {e}"));
            let _ = std::fs::remove_file(&again);
        }
        let _ = std::fs::remove_file(&path);
    }

    /// `calib::load_rig` on edited rigs. A rig that loads is rectified, projects and
    /// triangulates without panicking, and saves and loads again.
    #[test]
    fn rig_edits_are_loaded_or_refused(
        which in 0usize..2,
        edits in prop::collection::vec(json_edit(), 1..4),
    ) {
        let (text, applied) = apply_edits(&RIGS[which], &edits);
        let path = fresh(&JSON_DIR, "rig", "json");
        std::fs::write(&path, &text).unwrap();
        let p = path.clone();
        let result = within("load_rig", Duration::from_secs(10), move || {
            load_rig(&p).map_err(|e| e.to_string())
        });
        check_answer(&result, &path, &applied);
        if result.is_ok() {
            let rig = load_rig(&path).unwrap();
            rig.validate(&path).unwrap();
            let floor = Point3::new(0.0, 0.0, rig.reference_plane.distance_mm);
            let _ = rig.left.project(&floor);
            // Rectification maps are as large as the image: only for camera-sized images.
            if u64::from(rig.image_size[0]) * u64::from(rig.image_size[1]) <= 4_000_000 {
                let r = rig.clone();
                let rectified = within("RectifiedRig::new", Duration::from_secs(20), move || {
                    RectifiedRig::new(&r).map_err(|e| e.to_string())
                })
                .unwrap_or_else(|e| panic!("a loaded rig cannot be rectified: {e}"));
                let l = rectified.project_left(&floor);
                let r = rectified.project_right(&floor);
                let _ = rectified.triangulate(l, r);
                let _ = rectified.triangulate(Point2::new(0.0, 0.0), Point2::new(0.0, 0.0));
                let _ = rectified.depth_mm(0.0);
            }
            let again = fresh(&JSON_DIR, "rig-saved", "json");
            calib::save_rig(&rig, &again).unwrap();
            load_rig(&again).unwrap_or_else(|e| panic!("a saved rig does not load: {e}"));
            let _ = std::fs::remove_file(&again);
        }
        let _ = std::fs::remove_file(&path);
        assert_memory_bounded();
    }

    /// `Cell::load` on edited cell files. A cell that loads gives the cell frame and saves and
    /// loads again.
    #[test]
    fn cell_edits_are_loaded_or_refused(
        edits in prop::collection::vec(json_edit(), 1..4),
    ) {
        static CELL: LazyLock<String> = LazyLock::new(|| manifest_file("cells/paper-cell.json"));
        let (text, applied) = apply_edits(&CELL, &edits);
        let path = fresh(&JSON_DIR, "cell", "json");
        std::fs::write(&path, &text).unwrap();
        let p = path.clone();
        let result = within("Cell::load", Duration::from_secs(10), move || {
            Cell::load(&p).map_err(|e| e.to_string())
        });
        check_answer(&result, &path, &applied);
        if result.is_ok() {
            let cell = Cell::load(&path).unwrap();
            cell.validate().unwrap();
            let frame = CellFrame::new(&PAPER_RIG, &cell.part_box);
            let _ = frame.to_cell(&Point3::new(0.0, 0.0, 700.0));
            let _ = cell.part_box.nearest_wall(&Point3::new(1.0, 2.0, 3.0));
            let again = fresh(&JSON_DIR, "cell-saved", "json");
            cell.save(&again).unwrap();
            Cell::load(&again).unwrap_or_else(|e| panic!("a saved cell does not load: {e}"));
            let _ = std::fs::remove_file(&again);
        }
        let _ = std::fs::remove_file(&path);
    }
}
