//! File dialogs behind a small trait, so the tests can answer them with paths.

use std::collections::VecDeque;
use std::path::PathBuf;

/// What the workbench asks the operator for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ask {
    /// A preset to load (JSON).
    OpenPreset,
    /// Where to save the preset (JSON).
    SavePreset,
    /// A calibration file to load (JSON).
    OpenCalib,
    /// The left image of a pair.
    OpenLeft,
    /// The right image of a pair.
    OpenRight,
    /// A folder of pairs.
    OpenFolder,
    /// A folder of chessboard pairs to calibrate from.
    OpenChessboards,
    /// Where to save a calibrated rig (JSON).
    SaveCalib,
    /// A parallax samples file to load (CSV).
    OpenSamples,
    /// Where to save the parallax samples (CSV).
    SaveSamples,
    /// Camera/robot point pairs (CSV).
    OpenRobotPoints,
    /// A new folder to record a picking session into.
    RecordFolder,
    /// A camera file to load (JSON).
    OpenCameraFile,
    /// Where to save the camera settings (JSON).
    SaveCameraFile,
    /// The folder captured pairs are recorded into.
    CaptureFolder,
}

/// Answers the workbench's questions for files.
pub trait FileDialogs {
    /// A path, or `None` when the operator cancelled.
    fn ask(&mut self, what: Ask) -> Option<PathBuf>;
}

/// The desktop's native dialogs (rfd).
#[derive(Debug, Default)]
pub struct NativeDialogs {
    last_dir: Option<PathBuf>,
}

impl FileDialogs for NativeDialogs {
    fn ask(&mut self, what: Ask) -> Option<PathBuf> {
        let mut d = rfd::FileDialog::new();
        if let Some(dir) = &self.last_dir {
            d = d.set_directory(dir);
        }
        let json = ["json"];
        let images = ["png", "jpg", "jpeg", "bmp", "tif", "tiff"];
        let path = match what {
            Ask::OpenPreset => d
                .set_title("Load preset")
                .add_filter("preset", &json)
                .pick_file(),
            Ask::SavePreset => d
                .set_title("Save preset")
                .add_filter("preset", &json)
                .save_file(),
            Ask::OpenCalib => d
                .set_title("Load calibration")
                .add_filter("calibration", &json)
                .pick_file(),
            Ask::OpenLeft => d
                .set_title("Left image")
                .add_filter("image", &images)
                .pick_file(),
            Ask::OpenRight => d
                .set_title("Right image")
                .add_filter("image", &images)
                .pick_file(),
            Ask::OpenFolder => d.set_title("Folder of stereo pairs").pick_folder(),
            Ask::OpenChessboards => d.set_title("Folder of chessboard pairs").pick_folder(),
            Ask::RecordFolder => d
                .set_title("New folder for the picking session")
                .pick_folder(),
            Ask::SaveCalib => d
                .set_title("Save calibration")
                .add_filter("calibration", &json)
                .save_file(),
            Ask::OpenSamples => d
                .set_title("Load parallax samples")
                .add_filter("samples", &["csv"])
                .pick_file(),
            Ask::OpenRobotPoints => d
                .set_title("Camera and robot points")
                .add_filter("points", &["csv"])
                .pick_file(),
            Ask::SaveSamples => d
                .set_title("Save parallax samples")
                .add_filter("samples", &["csv"])
                .save_file(),
            Ask::OpenCameraFile => d
                .set_title("Load camera file")
                .add_filter("camera file", &json)
                .pick_file(),
            Ask::SaveCameraFile => d
                .set_title("Save camera file")
                .add_filter("camera file", &json)
                .save_file(),
            Ask::CaptureFolder => d.set_title("Folder to record pairs into").pick_folder(),
        }?;
        self.last_dir = path.parent().map(PathBuf::from);
        Some(path)
    }
}

/// Answers from a script: each question takes the next path (tests).
#[derive(Debug, Default)]
pub struct ScriptedDialogs {
    answers: VecDeque<(Ask, PathBuf)>,
}

impl ScriptedDialogs {
    /// Queues the answer to the next question of kind `what`.
    pub fn answer(&mut self, what: Ask, path: impl Into<PathBuf>) {
        self.answers.push_back((what, path.into()));
    }
}

impl FileDialogs for ScriptedDialogs {
    fn ask(&mut self, what: Ask) -> Option<PathBuf> {
        let i = self.answers.iter().position(|(a, _)| *a == what)?;
        self.answers.remove(i).map(|(_, p)| p)
    }
}
