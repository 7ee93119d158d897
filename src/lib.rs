//! coilpick: recognition, stereo localisation and picking of coil springs from a pile,
//! after "Detection, Localization and Picking Up of Coil Springs from a Pile".
//!
//! The library's core is headless: only the `gui` module (the workbench, behind the default
//! `gui` feature) imports egui. See `docs/architecture.md` for what each module owns.

pub mod calib;
pub mod camera;
pub mod config;
pub mod csvfile;
pub mod cv;
pub mod eval;
pub mod fit;
pub mod fsutil;
pub mod geom;
#[cfg(feature = "gui")]
pub mod gui;
pub mod overlay;
pub mod params;
pub mod params_docs;
pub mod pick;
pub mod robot;
pub mod serve;
pub mod sim;
pub mod spring;
pub mod vision;
pub mod workcell;

pub use calib::StereoRig;
pub use params::Params;
pub use vision::{Detections, Pipeline};
