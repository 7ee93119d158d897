//! The calibration windows: the parallax correction a, b, c (`fit`), the stereo calibration
//! from chessboard pairs (`calib`) and the camera-to-robot transform (`robot_calib`).

mod calib;
mod fit;
mod robot_calib;

pub use calib::{CalibAction, CalibPanel, calib_window_ui};
pub use fit::{FitAction, FitInputs, FitPanel, fit_window_ui};
pub use robot_calib::{RobotCalibAction, RobotCalibPanel, robot_calib_window_ui};
