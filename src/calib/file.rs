//! Reading and writing the JSON calibration format (`docs/formats.md`).

use super::{CalibError, StereoRig};
use std::path::Path;

/// Loads and validates a stereo rig from a JSON calibration file.
///
/// # Errors
/// [`CalibError`] naming the file and, for bad values, the field.
pub fn load_rig(path: &Path) -> Result<StereoRig, CalibError> {
    let text = std::fs::read_to_string(path).map_err(|source| CalibError::Io {
        path: path.to_owned(),
        source,
    })?;
    let rig: StereoRig = serde_json::from_str(&text).map_err(|e| CalibError::Parse {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    rig.validate(path)?;
    Ok(rig)
}

/// Writes a rig as pretty JSON: first to a temporary file beside `path`, then renamed over it,
/// so a crash never leaves a half-written calibration.
///
/// # Errors
/// [`CalibError::Io`] when the file cannot be written.
pub fn save_rig(rig: &StereoRig, path: &Path) -> Result<(), CalibError> {
    rig.validate(path)?;
    let text = crate::fsutil::pretty_json(rig).map_err(|e| CalibError::Parse {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    crate::fsutil::write_atomically(path, format!("{text}\n").as_bytes()).map_err(|source| {
        CalibError::Io {
            path: path.to_owned(),
            source,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_errors() {
        let dir = crate::fsutil::test_dir("calib-file");
        let path = dir.join("rig.json");
        let rig = StereoRig::paper_env_a();
        save_rig(&rig, &path).unwrap();
        assert_eq!(load_rig(&path).unwrap(), rig);

        std::fs::write(&path, "{ \"name\": 3 }").unwrap();
        let msg = load_rig(&path).unwrap_err().to_string();
        assert!(msg.starts_with(&path.display().to_string()), "{msg}");
        assert!(msg.contains("line 1"), "{msg}");

        let mut value = serde_json::to_value(&rig).unwrap();
        value["left"]["focal"] = serde_json::json!(1.0);
        std::fs::write(&path, value.to_string()).unwrap();
        let msg = load_rig(&path).unwrap_err().to_string();
        assert!(msg.contains("unknown field `focal`"), "{msg}");

        let missing = dir.join("nope.json");
        let msg = load_rig(&missing).unwrap_err().to_string();
        assert!(msg.contains("nope.json"), "{msg}");
    }
}
