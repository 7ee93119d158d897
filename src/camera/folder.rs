//! Folders of stereo pairs. Two layouts are understood: `left<ID>.<ext>` with `right<ID>.<ext>`
//! beside it (OpenCV's samples and chessboard sets, `left01.jpg` / `right01.jpg`; `left`/`right`
//! and the extension matched without regard to case, ordered by ID, numerically when both IDs
//! are numbers), and scene folders holding `left.<ext>` and `right.<ext>` (what `coilpick sim`
//! writes).

use serde::Serialize;
use std::path::{Path, PathBuf};

/// Errors of reading a folder of pairs.
#[derive(Debug, thiserror::Error)]
pub enum PairScanError {
    /// The folder could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The folder.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// No `leftNN` / `rightNN` pairs in the folder.
    #[error(
        "{dir}: no image pairs found (expected leftNN.png/jpg and rightNN.png/jpg with the same NN)"
    )]
    NoPairs {
        /// The folder.
        dir: PathBuf,
    },
    /// Two images claim the same side of one pair.
    #[error("{first} and {second}: two images for the same side of pair `{id}`")]
    Ambiguous {
        /// Pair ID.
        id: String,
        /// One file.
        first: PathBuf,
        /// The other.
        second: PathBuf,
    },
    /// A name given to exclude is not an image of any pair.
    #[error("{dir}: cannot exclude `{name}`: no such image of a pair in this folder")]
    UnknownExclude {
        /// The folder.
        dir: PathBuf,
        /// The name given.
        name: String,
    },
}

/// One stereo pair of files.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct PairFiles {
    /// The pair ID: the file name between `left`/`right` and the extension.
    pub id: String,
    /// Left image.
    pub left: PathBuf,
    /// Right image.
    pub right: PathBuf,
}

/// The pairs of a folder.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct PairScan {
    /// Complete pairs not excluded, ordered by ID.
    pub pairs: Vec<PairFiles>,
    /// Images without their partner.
    pub unpaired: Vec<PathBuf>,
    /// Pairs left out on request.
    pub excluded: Vec<PairFiles>,
}

const EXTENSIONS: [&str; 3] = ["png", "jpg", "jpeg"];

fn side_and_id(path: &Path) -> Option<(bool, String)> {
    let ext = path.extension()?.to_str()?.to_ascii_lowercase();
    if !EXTENSIONS.contains(&ext.as_str()) {
        return None;
    }
    let stem = path.file_stem()?.to_str()?;
    let lower = stem.to_ascii_lowercase();
    if lower.starts_with("left") {
        Some((false, stem[4..].to_owned()))
    } else if lower.starts_with("right") {
        Some((true, stem[5..].to_owned()))
    } else {
        None
    }
}

fn compare_ids(a: &str, b: &str) -> std::cmp::Ordering {
    match (a.parse::<u64>(), b.parse::<u64>()) {
        (Ok(x), Ok(y)) => x.cmp(&y).then_with(|| a.cmp(b)),
        _ => a.cmp(b),
    }
}

/// The file name of `path` as text (empty when it has none).
#[must_use]
pub fn file_name(path: &Path) -> String {
    path.file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned())
}

/// Finds the `leftNN` / `rightNN` pairs in `dir` (see the module doc for the rule). `exclude`
/// lists file names (`left03.jpg`); excluding either image leaves out its pair.
///
/// # Errors
/// [`PairScanError`] when the folder cannot be read, holds no pair, holds two images for one
/// side of a pair, or a name to exclude is not an image of a pair.
pub fn scan_pairs(dir: &Path, exclude: &[String]) -> Result<PairScan, PairScanError> {
    let io = |source| PairScanError::Io {
        path: dir.to_owned(),
        source,
    };
    let mut sides: std::collections::BTreeMap<String, [Option<PathBuf>; 2]> =
        std::collections::BTreeMap::new();
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let path = entry.map_err(io)?.path();
        if !path.is_file() {
            continue;
        }
        let Some((right, id)) = side_and_id(&path) else {
            continue;
        };
        let slot = &mut sides.entry(id.clone()).or_default()[usize::from(right)];
        if let Some(first) = slot.replace(path.clone()) {
            let (first, second) = if first < path {
                (first, path)
            } else {
                (path, first)
            };
            return Err(PairScanError::Ambiguous { id, first, second });
        }
    }
    let mut scan = PairScan::default();
    let mut ids: Vec<&String> = sides.keys().collect();
    ids.sort_by(|a, b| compare_ids(a, b));
    for name in exclude {
        let known = sides
            .values()
            .flatten()
            .flatten()
            .any(|p| file_name(p) == *name);
        if !known {
            return Err(PairScanError::UnknownExclude {
                dir: dir.to_owned(),
                name: name.clone(),
            });
        }
    }
    for id in ids {
        match &sides[id] {
            [Some(left), Some(right)] => {
                let pair = PairFiles {
                    id: id.clone(),
                    left: left.clone(),
                    right: right.clone(),
                };
                if exclude
                    .iter()
                    .any(|n| *n == file_name(left) || *n == file_name(right))
                {
                    scan.excluded.push(pair);
                } else {
                    scan.pairs.push(pair);
                }
            }
            [Some(one), None] | [None, Some(one)] => scan.unpaired.push(one.clone()),
            [None, None] => {}
        }
    }
    if scan.pairs.is_empty() && scan.excluded.is_empty() {
        return Err(PairScanError::NoPairs {
            dir: dir.to_owned(),
        });
    }
    Ok(scan)
}

/// One stereo pair in a folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PairPaths {
    /// A short name for lists (`07`, `scene-3`).
    pub name: String,
    /// The left image.
    pub left: PathBuf,
    /// The right image.
    pub right: PathBuf,
}

const IMAGE_EXTENSIONS: [&str; 6] = ["png", "jpg", "jpeg", "bmp", "tif", "tiff"];

/// The stereo pairs in a folder. Two layouts are understood: files `left<ID>.<ext>` with
/// `right<ID>.<ext>` beside them (OpenCV's samples, `left01.jpg`/`right01.jpg`; the naming rule
/// and order of [`scan_pairs`]), then scene folders holding
/// `left.<ext>` and `right.<ext>` (what `coilpick sim` writes), `dir` itself first.
///
/// # Errors
/// The folder cannot be read, or holds two images for one side of a pair.
pub fn pairs_in_folder(dir: &Path) -> std::io::Result<Vec<PairPaths>> {
    let scene = |d: &Path, name: String| -> Option<PairPaths> {
        IMAGE_EXTENSIONS.iter().find_map(|ext| {
            let (l, r) = (
                d.join(format!("left.{ext}")),
                d.join(format!("right.{ext}")),
            );
            (l.is_file() && r.is_file()).then(|| PairPaths {
                name: name.clone(),
                left: l,
                right: r,
            })
        })
    };
    let mut out: Vec<PairPaths> = scene(dir, ".".to_owned()).into_iter().collect();
    match scan_pairs(dir, &[]) {
        // `left.png`/`right.png` (an empty ID) is the scene layout, taken above.
        Ok(scan) => out.extend(
            scan.pairs
                .into_iter()
                .filter(|p| !p.id.is_empty())
                .map(|p| PairPaths {
                    name: p.id.trim_start_matches(['_', '-']).to_owned(),
                    left: p.left,
                    right: p.right,
                }),
        ),
        Err(PairScanError::NoPairs { .. }) => {}
        Err(PairScanError::Io { source, .. }) => return Err(source),
        Err(e) => return Err(std::io::Error::other(e.to_string())),
    }
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    dirs.sort();
    for d in dirs {
        let name = d
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        out.extend(scene(&d, name));
    }
    Ok(out)
}

/// The number the next pair written into `dir` gets: one more than the highest `NN` of a
/// `leftNN.png` there, 1 in an empty or missing folder.
#[must_use]
pub fn next_pair_number(dir: &Path) -> u32 {
    std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            name.strip_prefix("left")?
                .strip_suffix(".png")?
                .parse::<u32>()
                .ok()
        })
        .max()
        .map_or(1, |n| n.saturating_add(1))
}

/// Writes a pair into `dir` as `leftNN.png` / `rightNN.png` (`number` with at least `digits`
/// digits), each file whole; returns the two paths.
///
/// # Errors
/// The operating system's error, with the file named.
pub fn save_pair(
    dir: &Path,
    number: u32,
    digits: usize,
    left: &image::GrayImage,
    right: &image::GrayImage,
) -> Result<(PathBuf, PathBuf), String> {
    let mut paths = Vec::with_capacity(2);
    for (side, image) in [("left", left), ("right", right)] {
        let path = dir.join(format!("{side}{number:0digits$}.png"));
        crate::fsutil::write_image_atomically(&path, image)
            .map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
        paths.push(path);
    }
    let right = paths.pop().unwrap_or_default();
    let left = paths.pop().unwrap_or_default();
    Ok((left, right))
}
