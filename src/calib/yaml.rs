//! Import and export of OpenCV FileStorage calibration files in the layout of OpenCV's
//! `stereo_calib` sample: `intrinsics.yml` (`M1`, `D1`, `M2`, `D2`) and `extrinsics.yml` (`R`,
//! `T`, and on export also `R1`, `R2`, `P1`, `P2`, `Q` of `stereoRectify`).

use super::{CalibError, CameraIntrinsics, Plane, RightFromLeft, StereoRig};
use opencv::core::{FileStorage, FileStorage_Mode, Mat};
use opencv::prelude::*;
use std::path::Path;

/// What the OpenCV files do not say and the user must.
#[derive(Debug, Clone)]
pub struct ImportOptions {
    /// Name of the new rig.
    pub name: String,
    /// Image width and height in pixels.
    pub image_size: [u32; 2],
    /// Millimetres per unit of `T` (the square size that `stereo_calib` was run with; its
    /// default of 1 means `T` is in squares).
    pub mm_per_unit: f64,
    /// Distance from the left camera to the bin floor, in millimetres.
    pub floor_distance_mm: f64,
}

fn read_matrix(fs: &FileStorage, key: &str, path: &Path) -> Result<Mat, CalibError> {
    let invalid = |problem: String| CalibError::Invalid {
        path: path.to_owned(),
        field: key.to_owned(),
        problem,
    };
    let node = fs.get(key).map_err(|e| invalid(e.to_string()))?;
    if node.empty().map_err(|e| invalid(e.to_string()))? {
        return Err(invalid("is missing".to_owned()));
    }
    let mat = node.mat().map_err(|e| invalid(e.to_string()))?;
    // Integer matrices saturate (a focal length of 530 read as `dt: u` is 255): calibration
    // numbers are floating point.
    let depth = mat.depth();
    if depth != opencv::core::CV_64F && depth != opencv::core::CV_32F {
        let dt = ["u", "c", "w", "s", "i", "f", "d", "h"]
            .get(usize::try_from(depth).unwrap_or(usize::MAX))
            .copied()
            .unwrap_or("?");
        return Err(invalid(format!(
            "must be a floating-point matrix (`dt: d` or `dt: f`), got `dt: {dt}`"
        )));
    }
    let mut as_f64 = Mat::default();
    mat.convert_to(&mut as_f64, opencv::core::CV_64F, 1.0, 0.0)
        .map_err(|e| invalid(e.to_string()))?;
    Ok(as_f64)
}

fn values(mat: &Mat, key: &str, path: &Path, expected: &[usize]) -> Result<Vec<f64>, CalibError> {
    let data = mat
        .data_typed::<f64>()
        .map_err(|e| CalibError::Invalid {
            path: path.to_owned(),
            field: key.to_owned(),
            problem: e.to_string(),
        })?
        .to_vec();
    if !expected.contains(&data.len()) {
        return Err(CalibError::Invalid {
            path: path.to_owned(),
            field: key.to_owned(),
            problem: format!(
                "has {} values, expected {}{}",
                data.len(),
                expected
                    .iter()
                    .map(ToString::to_string)
                    .collect::<Vec<_>>()
                    .join(" or "),
                if key.starts_with('D') && data.len() > 5 {
                    " (OpenCV's rational and thin-prism models are not supported: calibrate \
                     with the five-coefficient model)"
                } else {
                    ""
                }
            ),
        });
    }
    Ok(data)
}

fn open(path: &Path) -> Result<FileStorage, CalibError> {
    if !path.is_file() {
        return Err(CalibError::Io {
            path: path.to_owned(),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
        });
    }
    let name = path.to_string_lossy().into_owned();
    let fs = FileStorage::new_def(&name, FileStorage_Mode::READ as i32).map_err(|e| {
        CalibError::Parse {
            path: path.to_owned(),
            message: e.to_string(),
        }
    })?;
    if !fs.is_opened().unwrap_or(false) {
        return Err(CalibError::Parse {
            path: path.to_owned(),
            message: "not an OpenCV FileStorage file".to_owned(),
        });
    }
    Ok(fs)
}

fn intrinsics(k: &[f64], d: &[f64]) -> CameraIntrinsics {
    let mut distortion = [0.0; 5];
    for (dst, src) in distortion.iter_mut().zip(d) {
        *dst = *src;
    }
    CameraIntrinsics {
        fx_px: k[0],
        fy_px: k[4],
        cx_px: k[2],
        cy_px: k[5],
        distortion,
    }
}

/// One camera's intrinsics from the matrices `keys` (camera matrix, distortion) of `fs`.
fn read_camera(
    fs: &FileStorage,
    (m, d): (&str, &str),
    path: &Path,
) -> Result<CameraIntrinsics, CalibError> {
    let k = values(&read_matrix(fs, m, path)?, m, path, &[9])?;
    let dist = values(&read_matrix(fs, d, path)?, d, path, &[4, 5])?;
    Ok(intrinsics(&k, &dist))
}

/// Builds a rig from OpenCV's `intrinsics.yml` and `extrinsics.yml`.
///
/// Distortion vectors with more than five coefficients are refused (the rational model is not
/// supported); fewer are padded with zeros.
///
/// # Errors
/// [`CalibError`] naming the file and the key that is missing or malformed.
pub fn import_opencv_yaml(
    intrinsics_path: &Path,
    extrinsics_path: &Path,
    options: &ImportOptions,
) -> Result<StereoRig, CalibError> {
    let fs = open(intrinsics_path)?;
    let left = read_camera(&fs, ("M1", "D1"), intrinsics_path)?;
    let right = read_camera(&fs, ("M2", "D2"), intrinsics_path)?;
    let fs = open(extrinsics_path)?;
    let r = values(
        &read_matrix(&fs, "R", extrinsics_path)?,
        "R",
        extrinsics_path,
        &[9],
    )?;
    let t = values(
        &read_matrix(&fs, "T", extrinsics_path)?,
        "T",
        extrinsics_path,
        &[3],
    )?;
    let s = options.mm_per_unit;
    if !(s.is_finite() && s > 0.0) {
        return Err(CalibError::Invalid {
            path: extrinsics_path.to_owned(),
            field: "T".to_owned(),
            problem: format!("the scale to millimetres must be a positive number, got {s}"),
        });
    }
    // The intrinsics are checked against the file they came from.
    for (key, cam) in [("M1", &left), ("M2", &right)] {
        super::check_camera(cam, options.image_size).map_err(|(field, problem)| {
            CalibError::Invalid {
                path: intrinsics_path.to_owned(),
                field: format!("{key} ({field})"),
                problem,
            }
        })?;
    }
    let rig = StereoRig {
        name: options.name.clone(),
        description: format!(
            "imported from {} and {}",
            intrinsics_path.display(),
            extrinsics_path.display()
        ),
        image_size: options.image_size,
        pixel_size_um: None,
        left,
        right,
        right_from_left: RightFromLeft {
            rotation: [[r[0], r[1], r[2]], [r[3], r[4], r[5]], [r[6], r[7], r[8]]],
            translation_mm: [t[0] * s, t[1] * s, t[2] * s],
        },
        reference_plane: Plane {
            normal: [0.0, 0.0, 1.0],
            distance_mm: options.floor_distance_mm,
        },
        robot_from_camera: None,
    };
    rig.validate(extrinsics_path)?;
    Ok(rig)
}

fn mat_of(values: &[f64], rows: i32) -> opencv::Result<Mat> {
    Mat::from_slice(values)?.reshape(1, rows)?.try_clone()
}

fn write_storage(path: &Path, mats: &[(&str, &Mat)]) -> Result<(), CalibError> {
    let build = || -> opencv::Result<String> {
        let mode = FileStorage_Mode::WRITE as i32
            | FileStorage_Mode::MEMORY as i32
            | FileStorage_Mode::FORMAT_YAML as i32;
        let mut fs = FileStorage::new_def(".yml", mode)?;
        for (name, mat) in mats {
            fs.write_mat(name, *mat)?;
        }
        fs.release_and_get_string()
    };
    let text = build().map_err(|source| CalibError::OpenCv {
        context: format!("{}: writing OpenCV FileStorage", path.display()),
        source,
    })?;
    crate::fsutil::write_atomically(path, text.as_bytes()).map_err(|source| CalibError::Io {
        path: path.to_owned(),
        source,
    })
}

/// Writes a rig as OpenCV's `stereo_calib` would: `intrinsics.yml` with `M1 D1 M2 D2` and
/// `extrinsics.yml` with `R T R1 R2 P1 P2 Q` (`T` in millimetres, so import it with
/// `mm_per_unit = 1`). Each file is written atomically. The image size, the reference plane,
/// the name and `robot_from_camera` are not part of these files.
///
/// # Errors
/// [`CalibError`] naming the file that could not be written, or OpenCV's error.
pub fn export_opencv_yaml(
    rig: &StereoRig,
    intrinsics_path: &Path,
    extrinsics_path: &Path,
) -> Result<(), CalibError> {
    rig.validate(Path::new(&rig.name))?;
    let m = super::rectify::stereo_rectify(rig).map_err(|source| CalibError::OpenCv {
        context: "rectifying the stereo rig for export".to_owned(),
        source,
    })?;
    let dist = |d: &[f64; 5]| mat_of(d, 1);
    let (d1, d2) = (dist(&rig.left.distortion), dist(&rig.right.distortion));
    let t = mat_of(&rig.right_from_left.translation_mm, 3);
    // The rotation as stored (not re-orthonormalised), so that import gives it back exactly.
    let r = super::rectify::mat3(&rig.right_from_left.stored_rotation());
    let (d1, d2, t, r) = match (d1, d2, t, r) {
        (Ok(d1), Ok(d2), Ok(t), Ok(r)) => (d1, d2, t, r),
        (Err(source), _, _, _)
        | (_, Err(source), _, _)
        | (_, _, Err(source), _)
        | (_, _, _, Err(source)) => {
            return Err(CalibError::OpenCv {
                context: "building matrices for export".to_owned(),
                source,
            });
        }
    };
    write_storage(
        intrinsics_path,
        &[("M1", &m.k1), ("D1", &d1), ("M2", &m.k2), ("D2", &d2)],
    )?;
    write_storage(
        extrinsics_path,
        &[
            ("R", &r),
            ("T", &t),
            ("R1", &m.r1),
            ("R2", &m.r2),
            ("P1", &m.p1),
            ("P2", &m.p2),
            ("Q", &m.q),
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const INTRINSICS: &str = "%YAML:1.0\n---\nM1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 5.3e+02, 0., 3.2e+02, 0., 5.3e+02, 2.4e+02, 0., 0., 1. ]\nD1: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ -0.28, 0.09, 0.001, -0.0002, 0. ]\nM2: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 5.3e+02, 0., 3.3e+02, 0., 5.3e+02, 2.5e+02, 0., 0., 1. ]\nD2: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ -0.27, 0.08, 0., 0.0001, 0. ]\n";
    const EXTRINSICS: &str = "%YAML:1.0\n---\nR: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]\nT: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: [ -3.33, 0.04, -0.01 ]\n";

    #[test]
    fn imports_stereo_calib_sample_files() {
        let dir = crate::fsutil::test_dir("yaml-import");
        let (i, e) = (dir.join("intrinsics.yml"), dir.join("extrinsics.yml"));
        std::fs::write(&i, INTRINSICS).unwrap();
        std::fs::write(&e, EXTRINSICS).unwrap();
        let options = ImportOptions {
            name: "lab".to_owned(),
            image_size: [640, 480],
            mm_per_unit: 30.0,
            floor_distance_mm: 600.0,
        };
        let rig = import_opencv_yaml(&i, &e, &options).unwrap();
        assert_eq!(rig.left.cx_px, 320.0);
        assert_eq!(rig.right.cy_px, 250.0);
        assert_eq!(rig.left.distortion[0], -0.28);
        assert!((rig.right_from_left.translation_mm[0] + 99.9).abs() < 1e-9);
        assert!(!rig.is_ideal());

        std::fs::write(&e, EXTRINSICS.replace("T:", "X:")).unwrap();
        let msg = import_opencv_yaml(&i, &e, &options)
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("extrinsics.yml") && msg.contains("`T`"),
            "{msg}"
        );
    }

    #[test]
    fn export_then_import_gives_the_rig_back() {
        let dir = crate::fsutil::test_dir("yaml-export");
        let (i, e) = (dir.join("intrinsics.yml"), dir.join("extrinsics.yml"));
        let mut rig = crate::calib::StereoRig::paper_env_a();
        let angle: f64 = 0.013;
        rig.right_from_left.rotation = [
            [angle.cos(), 0.0, angle.sin()],
            [0.0, 1.0, 0.0],
            [-angle.sin(), 0.0, angle.cos()],
        ];
        rig.right_from_left.translation_mm = [-50.7, 0.31, -0.12];
        rig.left.distortion = [-0.21, 0.13, 1.1e-3, -4e-4, -0.02];
        rig.right.fx_px += 3.25;
        rig.right.cy_px -= 1.5;
        export_opencv_yaml(&rig, &i, &e).unwrap();
        let text = std::fs::read_to_string(&e).unwrap();
        for key in ["R:", "T:", "R1:", "R2:", "P1:", "P2:", "Q:"] {
            assert!(text.contains(key), "{key} missing: {text}");
        }
        let options = ImportOptions {
            name: rig.name.clone(),
            image_size: rig.image_size,
            mm_per_unit: 1.0,
            floor_distance_mm: rig.reference_plane.distance_mm,
        };
        let mut back = import_opencv_yaml(&i, &e, &options).unwrap();
        back.description.clone_from(&rig.description);
        back.pixel_size_um = rig.pixel_size_um;
        assert_eq!(back, rig);
    }

    #[test]
    fn bad_intrinsics_are_blamed_on_their_own_file_and_key() {
        let dir = crate::fsutil::test_dir("yaml-bad");
        let (i, e) = (dir.join("intrinsics.yml"), dir.join("extrinsics.yml"));
        std::fs::write(&e, EXTRINSICS).unwrap();
        let options = ImportOptions {
            name: "lab".to_owned(),
            image_size: [640, 480],
            mm_per_unit: 30.0,
            floor_distance_mm: 600.0,
        };
        let m1 = "data: [ 5.3e+02, 0., 3.2e+02,";
        for (text, words) in [
            // An integer matrix saturates 530 to 255: refused, not read.
            (INTRINSICS.replacen("dt: d", "dt: u", 1), "`dt: u`"),
            (
                INTRINSICS.replace(m1, "data: [ .nan, 0., 3.2e+02,"),
                "M1 (fx_px)",
            ),
            (
                INTRINSICS.replace(m1, "data: [ 0., 0., 3.2e+02,"),
                "M1 (fx_px)",
            ),
            (
                INTRINSICS.replace(
                    "cols: 5\n   dt: d\n   data: [ -0.28, 0.09, 0.001, -0.0002, 0. ]",
                    "cols: 8\n   dt: d\n   data: [ -0.28, 0.09, 0.001, -0.0002, 0., 0., 0., 0. ]",
                ),
                "rational",
            ),
        ] {
            std::fs::write(&i, &text).unwrap();
            let msg = import_opencv_yaml(&i, &e, &options)
                .unwrap_err()
                .to_string();
            assert!(
                msg.contains("intrinsics.yml") && msg.contains(words),
                "{msg}"
            );
        }
        std::fs::write(&i, INTRINSICS).unwrap();
        let negative = ImportOptions {
            mm_per_unit: -30.0,
            ..options
        };
        let msg = import_opencv_yaml(&i, &e, &negative)
            .unwrap_err()
            .to_string();
        assert!(msg.contains("positive number, got -30"), "{msg}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
