//! Import of OpenCV FileStorage calibration files as written by OpenCV's `stereo_calib` sample:
//! `intrinsics.yml` (`M1`, `D1`, `M2`, `D2`) and `extrinsics.yml` (`R`, `T`).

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
            problem: format!("has {} values, expected {expected:?}", data.len()),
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
    let k1 = values(
        &read_matrix(&fs, "M1", intrinsics_path)?,
        "M1",
        intrinsics_path,
        &[9],
    )?;
    let d1 = values(
        &read_matrix(&fs, "D1", intrinsics_path)?,
        "D1",
        intrinsics_path,
        &[4, 5],
    )?;
    let k2 = values(
        &read_matrix(&fs, "M2", intrinsics_path)?,
        "M2",
        intrinsics_path,
        &[9],
    )?;
    let d2 = values(
        &read_matrix(&fs, "D2", intrinsics_path)?,
        "D2",
        intrinsics_path,
        &[4, 5],
    )?;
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
    let rig = StereoRig {
        name: options.name.clone(),
        description: format!(
            "imported from {} and {}",
            intrinsics_path.display(),
            extrinsics_path.display()
        ),
        image_size: options.image_size,
        pixel_size_um: None,
        left: intrinsics(&k1, &d1),
        right: intrinsics(&k2, &d2),
        right_from_left: RightFromLeft {
            rotation: [[r[0], r[1], r[2]], [r[3], r[4], r[5]], [r[6], r[7], r[8]]],
            translation_mm: [t[0] * s, t[1] * s, t[2] * s],
        },
        reference_plane: Plane {
            normal: [0.0, 0.0, 1.0],
            distance_mm: options.floor_distance_mm,
        },
    };
    rig.validate(extrinsics_path)?;
    Ok(rig)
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
}
