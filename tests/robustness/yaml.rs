//! OpenCV YAML: `calib::import_opencv_yaml` on edited `intrinsics.yml` and `extrinsics.yml`
//! files, matrix headers claiming a huge size, and bad import options.

use crate::{
    assert_memory_bounded, config, fresh, number_text, scratch, side, within, yaml_number_spans,
};
use coilpick::calib::{ImportOptions, RectifiedRig, StereoRig, import_opencv_yaml};
use proptest::prelude::*;
use proptest::sample::Index;
use std::path::PathBuf;
use std::sync::LazyLock;
use std::time::{Duration, Instant};

fn yaml_matrix(name: &str, rows: u32, cols: u32, data: &str) -> String {
    format!(
        "{name}: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d\n   data: [ {data} ]\n"
    )
}

/// `intrinsics.yml` and `extrinsics.yml` as OpenCV's `stereo_calib` writes them (tests/cli.rs).
fn yaml_files() -> (String, String) {
    let intrinsics = format!(
        "%YAML:1.0\n---\n{}{}{}{}",
        yaml_matrix("M1", 3, 3, "4600., 0., 650., 0., 4600., 480., 0., 0., 1."),
        yaml_matrix("D1", 1, 5, "-0.05, 0.01, 0., 0., 0."),
        yaml_matrix("M2", 3, 3, "4610., 0., 640., 0., 4610., 484., 0., 0., 1."),
        yaml_matrix("D2", 1, 5, "-0.04, 0.01, 0., 0., 0.")
    );
    let extrinsics = format!(
        "%YAML:1.0\n---\n{}{}",
        yaml_matrix(
            "R",
            3,
            3,
            "0.99998, 0., 0.006, 0., 1., 0., -0.006, 0., 0.99998"
        ),
        yaml_matrix("T", 3, 1, "-1.7, 0.01, 0.02")
    );
    (intrinsics, extrinsics)
}

fn import_options() -> ImportOptions {
    ImportOptions {
        name: "lab".to_owned(),
        image_size: [1296, 964],
        mm_per_unit: 30.0,
        floor_distance_mm: 782.0,
    }
}

#[derive(Debug, Clone)]
enum YamlEdit {
    /// The `n`-th number (in data, rows, cols or the header) becomes `text`.
    Number(Index, String),
    /// The `n`-th `dt:` becomes `text`.
    Dt(Index, String),
    /// The `n`-th line is removed.
    DeleteLine(Index),
    /// The `n`-th line is repeated.
    DuplicateLine(Index),
    /// The text is cut.
    Truncate(Index),
    /// A character is inserted.
    Insert(Index, char),
}

fn yaml_number() -> impl Strategy<Value = String> {
    prop_oneof![
        number_text(),
        prop::sample::select(vec![
            ".nan",
            ".inf",
            "-.inf",
            "100000",
            "46341",
            "65536",
            "2147483647",
            "2147483648",
            "-2147483648",
            "3",
            "9",
            "1",
            "5",
            "4",
            "6",
            "",
        ])
        .prop_map(str::to_owned),
    ]
}

fn yaml_edit() -> impl Strategy<Value = YamlEdit> {
    prop_oneof![
        4 => (any::<Index>(), yaml_number()).prop_map(|(i, t)| YamlEdit::Number(i, t)),
        2 => (any::<Index>(), prop::sample::select(vec!["u", "c", "w", "s", "i", "f", "d", "h", "x", "", "dd", "3d", "2f", "\"d\"", "[d]"]))
            .prop_map(|(i, t)| YamlEdit::Dt(i, t.to_owned())),
        1 => any::<Index>().prop_map(YamlEdit::DeleteLine),
        1 => any::<Index>().prop_map(YamlEdit::DuplicateLine),
        1 => any::<Index>().prop_map(YamlEdit::Truncate),
        1 => (any::<Index>(), prop::sample::select(vec!['[', ']', '{', '}', ':', ',', '-', '!', '%', '"', '\'', '\n', ' ', '\t', '\u{0}', '#', '&', '*']))
            .prop_map(|(i, c)| YamlEdit::Insert(i, c)),
    ]
}

/// Applies the edits; whether the file was cut before the end of its last matrix.
fn apply_yaml_edits(text: &str, edits: &[YamlEdit]) -> (String, bool) {
    let mut text = text.to_owned();
    let mut cut_short = false;
    for edit in edits {
        match edit {
            YamlEdit::Number(i, t) => {
                let spans = yaml_number_spans(&text);
                if !spans.is_empty() {
                    let (a, b) = spans[i.index(spans.len())];
                    text.replace_range(a..b, t);
                }
            }
            YamlEdit::Dt(i, t) => {
                let at: Vec<usize> = text.match_indices("dt: ").map(|(k, _)| k + 4).collect();
                if !at.is_empty() {
                    let start = at[i.index(at.len())];
                    let end = text[start..].find('\n').map_or(text.len(), |e| start + e);
                    text.replace_range(start..end, t);
                }
            }
            YamlEdit::DeleteLine(i) | YamlEdit::DuplicateLine(i) => {
                let mut lines: Vec<&str> = text.split_inclusive('\n').collect();
                if !lines.is_empty() {
                    let k = i.index(lines.len());
                    if matches!(edit, YamlEdit::DeleteLine(_)) {
                        lines.remove(k);
                    } else {
                        lines.insert(k, lines[k]);
                    }
                }
                text = lines.concat();
            }
            YamlEdit::Truncate(i) => {
                let last = text.rfind(']').unwrap_or(0);
                let at = i.index(text.len());
                let at = (0..=at).rev().find(|&c| text.is_char_boundary(c)).unwrap();
                cut_short |= at <= last;
                text.truncate(at);
            }
            YamlEdit::Insert(i, c) => {
                let at = i.index(text.len() + 1);
                let at = (0..=at).rev().find(|&c| text.is_char_boundary(c)).unwrap();
                text.insert(at, *c);
            }
        }
    }
    (text, cut_short)
}

static YAML_DIR: LazyLock<PathBuf> = LazyLock::new(|| scratch("yaml"));

fn import(
    intrinsics: &str,
    extrinsics: &str,
    options: ImportOptions,
) -> (Result<StereoRig, String>, PathBuf, PathBuf) {
    let dir = fresh(&YAML_DIR, "pair", "d");
    std::fs::create_dir_all(&dir).unwrap();
    let (i, e) = (dir.join("intrinsics.yml"), dir.join("extrinsics.yml"));
    std::fs::write(&i, intrinsics).unwrap();
    std::fs::write(&e, extrinsics).unwrap();
    let (ic, ec) = (i.clone(), e.clone());
    let result = within("import_opencv_yaml", Duration::from_secs(20), move || {
        import_opencv_yaml(&ic, &ec, &options).map_err(|e| e.to_string())
    });
    let _ = std::fs::remove_dir_all(&dir);
    assert_memory_bounded();
    (result, i, e)
}

#[test]
fn yaml_sample_files_import() {
    let (i, e) = yaml_files();
    let (result, _, _) = import(&i, &e, import_options());
    let rig = result.unwrap();
    assert!((rig.right_from_left.translation_mm[0] + 51.0).abs() < 1e-9);
}

/// A matrix header claiming a huge (or negative) size with nine values: refused naming the file
/// and the key, without allocating what the header claims (OpenCV allocates `rows x cols`
/// before it counts the values).
#[test]
fn yaml_matrix_claiming_a_huge_size_is_refused() {
    let (_, e) = yaml_files();
    let data = "4600., 0., 650., 0., 4600., 480., 0., 0., 1.";
    for (rows, cols) in [
        ("100000", "100000"),
        ("46341", "46341"),
        ("65536", "65536"),
        ("2147483647", "2147483647"),
        ("2147483647", "1"),
        ("-1", "3"),
        ("3", "-2147483648"),
        ("0", "0"),
    ] {
        let m1 = format!(
            "M1: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d\n   data: [ {data} ]\n"
        );
        let (i, _) = yaml_files();
        let i = i.replacen(&yaml_matrix("M1", 3, 3, data), &m1, 1);
        assert!(i.contains(&m1));
        let t = Instant::now();
        let (result, ip, _) = import(&i, &e, import_options());
        assert!(
            t.elapsed() < Duration::from_secs(5),
            "{rows}x{cols}: {:?}",
            t.elapsed()
        );
        let message = result.expect_err("a matrix of another shape imported");
        assert!(
            message.contains(&ip.display().to_string()) && message.contains("`M1`"),
            "{rows}x{cols}: {message}"
        );
    }
}

proptest! {
    #![proptest_config(config(96))]

    /// `import_opencv_yaml` on edited files: an error names the file at fault (a file cut
    /// inside its matrices is refused); a rig that imports is valid and can be rectified.
    #[test]
    fn yaml_edits_are_imported_or_refused(
        which in 0usize..3,
        edits in prop::collection::vec(yaml_edit(), 1..4),
    ) {
        let (mut i, mut e) = yaml_files();
        let mut cut_short = false;
        if which != 1 {
            let (t, cut) = apply_yaml_edits(&i, &edits);
            (i, cut_short) = (t, cut);
        }
        if which != 0 {
            let (t, cut) = apply_yaml_edits(&e, &edits);
            e = t;
            cut_short |= cut;
        }
        // A later edit may mend a cut (an inserted `]`): only a lone cut must fail.
        cut_short &= edits.len() == 1;
        let (result, ip, ep) = import(&i, &e, import_options());
        match &result {
            Err(message) => {
                let named = if which == 0 { vec![&ip] } else if which == 1 { vec![&ep] } else { vec![&ip, &ep] };
                prop_assert!(
                    named.iter().any(|p| message.contains(&p.display().to_string())),
                    "error names no edited file: {}", message
                );
            }
            Ok(rig) => {
                prop_assert!(!cut_short, "a file cut inside its matrices imported");
                rig.validate(&ep).unwrap();
                let r = rig.clone();
                within("RectifiedRig::new", Duration::from_secs(20), move || {
                    RectifiedRig::new(&r).map(|_| ()).map_err(|e| e.to_string())
                })
                .unwrap_or_else(|e| panic!("an imported rig cannot be rectified: {e}"));
            }
        }
    }

    /// The options the files do not carry: a bad scale, floor or image size is refused naming
    /// a file, never a panic.
    #[test]
    fn yaml_import_options_are_checked(
        mm_per_unit in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(0.0), Just(-30.0), Just(1e308), Just(30.0), any::<f64>()],
        floor in prop_oneof![Just(f64::NAN), Just(f64::NEG_INFINITY), Just(0.0), Just(-782.0), Just(1e308), Just(782.0), any::<f64>()],
        width in side(),
        height in side(),
    ) {
        let (i, e) = yaml_files();
        let options = ImportOptions { image_size: [width, height], mm_per_unit, floor_distance_mm: floor, ..import_options() };
        let (result, ip, ep) = import(&i, &e, options);
        match result {
            Err(message) => prop_assert!(
                message.contains(&ip.display().to_string()) || message.contains(&ep.display().to_string()),
                "{}", message
            ),
            Ok(rig) => {
                prop_assert!(mm_per_unit.is_finite() && mm_per_unit > 0.0 && floor.is_finite());
                rig.validate(&ep).unwrap();
            }
        }
    }
}
