//! The detection experiment of `coilpick eval`: scenes generated in the simulated cell
//! (isolated springs in the paper's Table III set-ups, or poured piles) or read from scene
//! folders, each detected with the preset, judged against its truth ([`super::score`]) and
//! summed up ([`Summary`]). Also the scene folder itself: `left.png`, `right.png` and
//! `truth.json`, as `coilpick sim` writes it.

use super::{SceneScore, Summary, score};
use crate::calib::{CalibError, StereoRig};
use crate::params::Params;
use crate::sim::Cell;
use crate::sim::physics::{PourSettings, pour};
use crate::sim::scene::{self, Rendered, SpringTruth, Truth};
use crate::vision::{Detections, Pipeline, SpringKind, VisionError};
use image::GrayImage;
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};

/// Isolated springs lie at least this far from the walls beyond half their length, mm.
const SINGLE_WALL_MARGIN_MM: f64 = 10.0;
/// Inclinations of the inclined isolated springs, degrees (drawn uniformly).
const INCLINED_THETA_DEG: std::ops::Range<f64> = 10.0..80.0;
/// Directions of the isolated springs, degrees (drawn uniformly).
const PHI_DEG: std::ops::Range<f64> = -90.0..90.0;

/// Reads a stereo pair as 8-bit gray images (left file, right file), e.g. with
/// `camera::load_pair`.
pub type ReadPair =
    dyn Fn(
        &Path,
        &Path,
    ) -> Result<(GrayImage, GrayImage), Box<dyn std::error::Error + Send + Sync>>;

/// The scenes an experiment judges.
pub enum Scenes<'a> {
    /// `count` isolated springs, the paper's Table III set-ups in turn: lying (theta 0),
    /// inclined (theta 10 to 80 deg) and upright (theta 90), each at a random direction and
    /// position; scene k has seed `seed + k`.
    Singles {
        /// Number of scenes.
        count: usize,
    },
    /// `count` piles of `springs` springs poured into the box and settled; pile k has seed
    /// `seed + k`.
    Piles {
        /// Number of scenes.
        count: usize,
        /// Springs per pile.
        springs: usize,
    },
    /// Scene folders ([`save_scene`]'s layout), their images read with `read_pair`.
    Folders {
        /// The folders, judged in this order.
        dirs: &'a [PathBuf],
        /// How the images are read.
        read_pair: &'a ReadPair,
    },
}

/// How an experiment detects and where generated scenes are made.
pub struct Experiment<'a> {
    /// The rig generated scenes are rendered and detected with.
    pub rig: &'a StereoRig,
    /// Detect scenes read from folders with `rig` too, instead of the rig their truth was
    /// rendered with.
    pub folders_use_rig: bool,
    /// The preset the pipeline runs with.
    pub params: &'a Params,
    /// The cell generated scenes are made in.
    pub cell: &'a Cell,
    /// Seed of the first generated scene (the others follow).
    pub seed: u64,
    /// Also write each generated scene into a folder under this one (`single-000`,
    /// `pile-000`, ...).
    pub save_scenes: Option<&'a Path>,
}

/// One scene as judged: what the pipeline found, the truth and the score.
pub struct JudgedScene<'a> {
    /// The scene's truth.
    pub truth: &'a [SpringTruth],
    /// The detections.
    pub detections: &'a Detections,
    /// Their judgement.
    pub score: &'a SceneScore,
}

/// Errors of an experiment and of scene folders.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// The pipeline could not be built or failed.
    #[error(transparent)]
    Vision(#[from] VisionError),
    /// A scene could not be rendered (the rig does not rectify).
    #[error(transparent)]
    Render(#[from] CalibError),
    /// A scene folder's `truth.json` could not be read.
    #[error("{path}")]
    ReadTruth {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// A scene folder's `truth.json` is not a truth file.
    #[error("{path}: not a truth file")]
    BadTruth {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        source: serde_json::Error,
    },
    /// A scene folder's images could not be read.
    #[error(transparent)]
    ReadPair(Box<dyn std::error::Error + Send + Sync>),
    /// A scene folder could not be created.
    #[error("{path}: cannot create folder")]
    CreateFolder {
        /// The folder.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// An image of a scene could not be encoded as PNG.
    #[error("{path}: cannot encode")]
    Encode {
        /// The file it was for.
        path: PathBuf,
        /// What the encoder said.
        source: image::ImageError,
    },
    /// A file of a scene folder could not be written.
    #[error("{path}: cannot write")]
    Write {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The truth could not be serialised.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}

impl Experiment<'_> {
    /// Detects and judges every scene of `scenes`, calling `on_scene` after each, and sums up.
    ///
    /// # Errors
    /// [`ExperimentError`] of the first scene that cannot be made, read, saved or detected.
    pub fn run(
        &self,
        scenes: &Scenes<'_>,
        mut on_scene: impl FnMut(&JudgedScene<'_>),
    ) -> Result<Summary, ExperimentError> {
        let mut scores = Vec::new();
        let mut judge = |rig: &StereoRig, left: &GrayImage, right: &GrayImage, truth: &[_]| {
            let pipeline = Pipeline::new(rig, self.params.vision.clone())?;
            let detections = pipeline.run(left, right)?;
            let judged = score(&detections, truth, pipeline.rig().reference_plane.normal);
            on_scene(&JudgedScene {
                truth,
                detections: &detections,
                score: &judged,
            });
            scores.push(judged);
            Ok::<_, ExperimentError>(())
        };
        match scenes {
            Scenes::Singles { count } => {
                let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(self.seed);
                for k in 0..*count {
                    let r = self.single(k, &mut rng)?;
                    self.save(&format!("single-{k:03}"), &r)?;
                    judge(self.rig, &r.left, &r.right, &r.truth.springs)?;
                }
            }
            Scenes::Piles { count, springs } => {
                let settings = PourSettings::default();
                for k in 0..*count {
                    let r = self.pile(k, *springs, &settings)?;
                    self.save(&format!("pile-{k:03}"), &r)?;
                    judge(self.rig, &r.left, &r.right, &r.truth.springs)?;
                }
            }
            Scenes::Folders { dirs, read_pair } => {
                for dir in *dirs {
                    let truth = read_truth(dir)?;
                    let rig = if self.folders_use_rig {
                        self.rig
                    } else {
                        &truth.rig
                    };
                    let (l, r) = read_pair(&dir.join("left.png"), &dir.join("right.png"))
                        .map_err(ExperimentError::ReadPair)?;
                    judge(rig, &l, &r, &truth.springs)?;
                }
            }
        }
        Ok(Summary::of(&scores))
    }

    /// Isolated spring `k` of [`Scenes::Singles`], drawing its angles and position from `rng`.
    fn single(&self, k: usize, rng: &mut impl Rng) -> Result<Rendered, ExperimentError> {
        let spec = &self.params.vision.spring;
        let theta = match k % 3 {
            0 => 0.0,
            1 => rng.random_range(INCLINED_THETA_DEG),
            _ => 90.0,
        };
        let phi: f64 = rng.random_range(PHI_DEG);
        let at = scene::random_position(self.cell, spec, rng, SINGLE_WALL_MARGIN_MM);
        let seed = self.seed.wrapping_add(k as u64);
        let spin = scene::random_spin(seed);
        let (pose, blocks) = scene::single(self.rig, self.cell, spec, at, theta, phi, spin);
        let rendered =
            scene::render_scene(self.rig, self.cell, spec, &[pose], &blocks, "single", seed)?;
        Ok(rendered)
    }

    /// Pile `k` of [`Scenes::Piles`].
    fn pile(
        &self,
        k: usize,
        springs: usize,
        settings: &PourSettings,
    ) -> Result<Rendered, ExperimentError> {
        let spec = &self.params.vision.spring;
        let seed = self.seed.wrapping_add(k as u64);
        let (poses, _) = pour(self.rig, self.cell, spec, springs, seed, settings);
        let rendered = scene::render_scene(self.rig, self.cell, spec, &poses, &[], "pile", seed)?;
        Ok(rendered)
    }

    /// Writes a generated scene into `save_scenes/name`, when scenes are saved.
    fn save(&self, name: &str, rendered: &Rendered) -> Result<(), ExperimentError> {
        match self.save_scenes {
            Some(root) => save_scene(&root.join(name), rendered),
            None => Ok(()),
        }
    }
}

impl JudgedScene<'_> {
    /// One line on the scene: every true spring (height, angles, visible share), every match
    /// with its errors, and every detection left unmatched with the distance to the nearest
    /// true spring.
    #[must_use]
    pub fn describe(&self) -> String {
        let found: Vec<String> = self
            .score
            .matches
            .iter()
            .map(|m| {
                format!(
                    "#{} dH {:+.2} dxy {:.2} (along {:+.2} across {:+.2}) dtheta {:+.1}{}",
                    m.truth,
                    m.height_mm,
                    m.horizontal_mm,
                    m.along_axis_mm,
                    m.across_axis_mm,
                    m.theta_deg,
                    self.detections.springs[m.detection]
                        .ends_shift_mm
                        .map_or(String::new(), |s| format!(" ends {s:+.2}"))
                )
            })
            .collect();
        let truths: Vec<String> = self
            .truth
            .iter()
            .map(|t| {
                format!(
                    "#{} h {:.1} theta {:.1} phi {:.1} vis {:.2}",
                    t.id, t.height_mm, t.theta_deg, t.phi_deg, t.visible_fraction
                )
            })
            .collect();
        format!(
            "scene: {} truth [{}], {} detections, matched [{}], unmatched [{}]",
            self.truth.len(),
            truths.join("; "),
            self.detections.springs.len(),
            found.join("; "),
            self.unmatched().join("; ")
        )
    }

    /// The detections no true spring was matched to, one description each.
    fn unmatched(&self) -> Vec<String> {
        self.detections
            .springs
            .iter()
            .enumerate()
            .filter(|(i, _)| self.score.matches.iter().all(|m| m.detection != *i))
            .map(|(_, d)| {
                let nearest = self
                    .truth
                    .iter()
                    .map(|t| {
                        (nalgebra::Vector3::from(d.center_mm)
                            - nalgebra::Vector3::from(t.center_mm))
                        .norm()
                    })
                    .fold(f64::MAX, f64::min);
                format!(
                    "{} {} n{} h {:.1} theta {:.1} at ({:.0}, {:.0}) nearest truth {:.1} mm",
                    d.method,
                    match d.kind {
                        SpringKind::Side => "side",
                        SpringKind::EndFace => "end",
                    },
                    d.left.highlights.len(),
                    d.height_mm,
                    d.theta_deg,
                    d.left.centroid_px[0],
                    d.left.centroid_px[1],
                    nearest
                )
            })
            .collect()
    }
}

/// Reads a scene folder's `truth.json`.
///
/// # Errors
/// [`ExperimentError::ReadTruth`] or [`ExperimentError::BadTruth`], naming the file.
pub fn read_truth(dir: &Path) -> Result<Truth, ExperimentError> {
    let path = dir.join("truth.json");
    let text = std::fs::read_to_string(&path).map_err(|source| ExperimentError::ReadTruth {
        path: path.clone(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| ExperimentError::BadTruth { path, source })
}

/// Writes a rendered scene as a scene folder: `dir/left.png`, `dir/right.png` and
/// `dir/truth.json`, creating `dir`. Each file is written atomically.
///
/// # Errors
/// [`ExperimentError::CreateFolder`], [`ExperimentError::Encode`] or
/// [`ExperimentError::Write`], naming the folder or file.
pub fn save_scene(dir: &Path, rendered: &Rendered) -> Result<(), ExperimentError> {
    std::fs::create_dir_all(dir).map_err(|source| ExperimentError::CreateFolder {
        path: dir.to_owned(),
        source,
    })?;
    for (name, image) in [("left.png", &rendered.left), ("right.png", &rendered.right)] {
        let path = dir.join(name);
        let mut bytes = Vec::new();
        if let Err(source) = image.write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        ) {
            return Err(ExperimentError::Encode { path, source });
        }
        write(&path, &bytes)?;
    }
    let path = dir.join("truth.json");
    write(
        &path,
        crate::fsutil::pretty_json(&rendered.truth)?.as_bytes(),
    )
}

/// Writes `bytes` into `path` atomically.
fn write(path: &Path, bytes: &[u8]) -> Result<(), ExperimentError> {
    crate::fsutil::write_atomically(path, bytes).map_err(|source| ExperimentError::Write {
        path: path.to_owned(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_saved_scene_read_back_is_judged_as_it_was_generated() {
        let dir = crate::fsutil::test_dir("experiment");
        let (rig, params, cell) = (StereoRig::paper_env_a(), Params::paper(), Cell::paper());
        let experiment = Experiment {
            rig: &rig,
            folders_use_rig: false,
            params: &params,
            cell: &cell,
            seed: 3,
            save_scenes: Some(&dir),
        };
        let mut lines = Vec::new();
        let generated = experiment
            .run(&Scenes::Singles { count: 1 }, |s| lines.push(s.describe()))
            .unwrap();
        assert_eq!(generated.scenes, 1);
        assert!(
            lines[0].starts_with("scene: 1 truth [#0 h "),
            "{}",
            lines[0]
        );
        let read_pair: &ReadPair = &|l: &Path, r: &Path| {
            let (l, r) = crate::camera::load_pair(l, r)?;
            Ok((l.image, r.image))
        };
        let dirs = [dir.join("single-000")];
        let read = experiment
            .run(
                &Scenes::Folders {
                    dirs: &dirs,
                    read_pair,
                },
                |_| {},
            )
            .unwrap();
        assert_eq!(read, generated);
        let missing = [dir.join("nothing")];
        let err = experiment
            .run(
                &Scenes::Folders {
                    dirs: &missing,
                    read_pair,
                },
                |_| {},
            )
            .unwrap_err();
        assert!(matches!(err, ExperimentError::ReadTruth { .. }), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
