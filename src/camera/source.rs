//! Where a cell's stereo pairs come from, whatever the cameras are: [`PairSource`] is
//! implemented by live cameras ([`super::live::StereoCapture`]) and by a folder of recorded
//! pairs ([`FolderSource`]), which a dry run of a real cell plays back in order.

use super::folder::{PairPaths, pairs_in_folder};
use super::live::StereoCapture;
use super::load_pair;
use image::GrayImage;
use std::path::{Path, PathBuf};

/// A source of stereo pairs, 8-bit gray, left and right of one instant.
pub trait PairSource: Send {
    /// The next pair.
    ///
    /// # Errors
    /// A message naming the source and the problem when no pair could be taken.
    fn next_pair(&mut self) -> Result<(GrayImage, GrayImage), String>;

    /// What the source is, for logs (`folder /data/run3`, `cameras 0 / 1`).
    fn describe(&self) -> String;
}

/// The pairs of a folder (`leftNN`/`rightNN` or scene folders), played back in order; after
/// the last one the source is exhausted.
#[derive(Debug, Clone)]
pub struct FolderSource {
    dir: PathBuf,
    pairs: Vec<PairPaths>,
    next: usize,
}

impl FolderSource {
    /// The pairs of `dir`.
    ///
    /// # Errors
    /// A message naming the folder when it cannot be read or holds no pair.
    pub fn open(dir: &Path) -> Result<Self, String> {
        let pairs = pairs_in_folder(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        if pairs.is_empty() {
            return Err(format!("{}: no image pairs in the folder", dir.display()));
        }
        Ok(Self {
            dir: dir.to_owned(),
            pairs,
            next: 0,
        })
    }

    /// Pairs in the folder.
    #[must_use]
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// Whether the folder holds no pair (never, once opened).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }
}

impl PairSource for FolderSource {
    fn next_pair(&mut self) -> Result<(GrayImage, GrayImage), String> {
        let Some(pair) = self.pairs.get(self.next) else {
            return Err(format!(
                "{}: all {} pairs played",
                self.dir.display(),
                self.pairs.len()
            ));
        };
        self.next += 1;
        let (l, r) = load_pair(&pair.left, &pair.right).map_err(|e| e.to_string())?;
        Ok((l.image, r.image))
    }

    fn describe(&self) -> String {
        format!("folder {}", self.dir.display())
    }
}

/// One pair, given again at every capture: what a supervised pick of a pair already seen
/// (the workbench's images) captures.
#[derive(Debug, Clone)]
pub struct FixedPair {
    left: GrayImage,
    right: GrayImage,
}

impl FixedPair {
    /// The source of `left` and `right`.
    #[must_use]
    pub fn new(left: GrayImage, right: GrayImage) -> Self {
        Self { left, right }
    }
}

impl PairSource for FixedPair {
    fn next_pair(&mut self) -> Result<(GrayImage, GrayImage), String> {
        Ok((self.left.clone(), self.right.clone()))
    }

    fn describe(&self) -> String {
        format!(
            "a fixed pair of {}x{}",
            self.left.width(),
            self.left.height()
        )
    }
}

impl PairSource for StereoCapture {
    fn next_pair(&mut self) -> Result<(GrayImage, GrayImage), String> {
        self.grab().map_err(|e| e.to_string())
    }

    fn describe(&self) -> String {
        format!("{self:?}")
    }
}
