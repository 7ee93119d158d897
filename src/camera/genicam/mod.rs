//! GenICam cameras (GigE Vision and USB3 Vision) through Aravis: discovery, one camera set up
//! from its [`CameraSettings`] ([`device`]), and the triggered stereo pair with its time checks
//! ([`stereo`]). Every wait is bounded by the camera file's frame timeout; every failure names
//! the camera (side, device and address).

pub mod device;
pub mod settings;
pub mod stereo;

pub use device::{GenicamCamera, GrabbedFrame};
pub use settings::{
    CameraSettings, PixelFormatChoice, Roi, SkewClock, StereoCameraSettings, TriggerChoice,
};
pub use stereo::{CaptureStats, GenicamStereo, Side, StereoFrame};

use aravis::prelude::*;
use std::sync::Mutex;

/// Errors of the GenICam cameras.
#[derive(Debug, thiserror::Error)]
pub enum GenicamError {
    /// No discovered device matches the name given.
    #[error("{side} camera `{device}`: no such device; {found}")]
    NotFound {
        /// `left` or `right`.
        side: &'static str,
        /// The name given.
        device: String,
        /// What discovery found, as a sentence.
        found: String,
    },
    /// The device was found but could not be opened.
    #[error("{side} camera `{device}`: cannot open: {message}")]
    Open {
        /// `left` or `right`.
        side: &'static str,
        /// The name given.
        device: String,
        /// Aravis' message.
        message: String,
    },
    /// The camera settings are invalid.
    #[error("the camera settings: {0}")]
    Settings(crate::config::FieldError),
    /// A setting could not be applied.
    #[error("{side} camera `{device}`: {feature}: {message}")]
    Feature {
        /// `left` or `right`.
        side: &'static str,
        /// The name given.
        device: String,
        /// The feature (`ExposureTime`).
        feature: String,
        /// What went wrong.
        message: String,
    },
    /// No frame arrived in time.
    #[error("{side} camera `{device}`: no frame within {timeout_ms} ms ({why})")]
    Timeout {
        /// `left` or `right`.
        side: &'static str,
        /// The name given.
        device: String,
        /// The wait, ms.
        timeout_ms: u64,
        /// What is known about the reason.
        why: String,
    },
    /// The camera stopped answering: unplugged, powered off, or its address changed.
    #[error(
        "{side} camera `{device}` does not answer any more (unplugged, powered off or its address changed): {message}"
    )]
    Lost {
        /// `left` or `right`.
        side: &'static str,
        /// The name given.
        device: String,
        /// Aravis' message.
        message: String,
    },
    /// Frames kept arriving incomplete.
    #[error(
        "{side} camera `{device}`: {count} frames in a row arrived incomplete ({status}); check the link and the packet size"
    )]
    Incomplete {
        /// `left` or `right`.
        side: &'static str,
        /// The name given.
        device: String,
        /// How many in a row.
        count: u32,
        /// The last buffer's status.
        status: String,
    },
    /// The two frames of a pair are not of one instant.
    #[error(
        "pair refused: the frames are {skew_ms:.1} ms apart ({clock} clock), more than the limit of {limit_ms} ms"
    )]
    Skew {
        /// The time between the frames, ms.
        skew_ms: f64,
        /// The limit, ms.
        limit_ms: f64,
        /// `host` or `device`.
        clock: &'static str,
    },
    /// The frames of a pair differ in size.
    #[error(
        "left frame is {left_width}x{left_height} but right frame is {right_width}x{right_height}: set one region on both cameras"
    )]
    SizeMismatch {
        /// Width of the left frame.
        left_width: u32,
        /// Height of the left frame.
        left_height: u32,
        /// Width of the right frame.
        right_width: u32,
        /// Height of the right frame.
        right_height: u32,
    },
}

/// A device discovery found.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct DeviceInfo {
    /// The GenICam id (`Vendor-Model-Serial`), by which Aravis opens it.
    pub id: String,
    /// Serial number.
    pub serial: String,
    /// Vendor.
    pub vendor: String,
    /// Model.
    pub model: String,
    /// Network address (GigE Vision) or bus id (USB3 Vision).
    pub address: String,
    /// `GigEVision` or `USB3Vision`.
    pub protocol: String,
}

impl DeviceInfo {
    /// Whether `name` names this device: its serial, id or address.
    #[must_use]
    pub fn answers_to(&self, name: &str) -> bool {
        [&self.serial, &self.id, &self.address]
            .iter()
            .any(|v| !v.is_empty() && v.as_str() == name)
    }
}

/// Discovery and opening go through Aravis' global device lists, one caller at a time.
static ARAVIS_LOCK: Mutex<()> = Mutex::new(());

/// Runs `f` holding the lock on Aravis' global state.
fn with_aravis<T>(f: impl FnOnce() -> T) -> T {
    let _guard = ARAVIS_LOCK
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    f()
}

/// The last discovery and when it was made.
static DISCOVERED: Mutex<Option<(std::time::Instant, Vec<DeviceInfo>)>> = Mutex::new(None);
/// How long a discovery is used to resolve names.
const DISCOVERY_REUSE: std::time::Duration = std::time::Duration::from_secs(10);

/// The GenICam devices reachable now: GigE Vision on every network interface (a broadcast
/// that takes about a second) and USB3 Vision.
#[must_use]
pub fn discover() -> Vec<DeviceInfo> {
    let devices = discover_now();
    *DISCOVERED
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner) =
        Some((std::time::Instant::now(), devices.clone()));
    devices
}

fn discover_now() -> Vec<DeviceInfo> {
    with_aravis(|| {
        let mut out = Vec::new();
        let interfaces = [
            (aravis::GvInterface::instance(), "GigEVision"),
            (aravis::UvInterface::instance(), "USB3Vision"),
        ];
        for (interface, protocol) in interfaces {
            let Some(interface) = interface else { continue };
            interface.update_device_list();
            for i in 0..interface.n_devices() {
                let text =
                    |v: Option<aravis::glib::GString>| v.map(|s| s.to_string()).unwrap_or_default();
                out.push(DeviceInfo {
                    id: text(interface.device_id(i)),
                    serial: text(interface.device_serial_nbr(i)),
                    vendor: text(interface.device_vendor(i)),
                    model: text(interface.device_model(i)),
                    address: text(interface.device_address(i)),
                    protocol: protocol.to_owned(),
                });
            }
        }
        out
    })
}

/// What discovery found, as the end of a "no such device" message.
#[must_use]
pub fn found_sentence(devices: &[DeviceInfo]) -> String {
    if devices.is_empty() {
        return "discovery found no GenICam device (GigE Vision on every interface, USB3 Vision); \
                check cables, power and that the camera is on this computer's subnet"
            .to_owned();
    }
    let list: Vec<String> = devices
        .iter()
        .map(|d| format!("{} ({} {}, {})", d.serial, d.vendor, d.model, d.address))
        .collect();
    format!("found: {}", list.join(", "))
}

/// The name Aravis opens a device by: an IPv4 address is opened directly (no broadcast
/// needed); a serial, id or address is looked up in discovery.
///
/// # Errors
/// [`GenicamError::NotFound`] naming what discovery found.
pub fn resolve(side: &'static str, name: &str) -> Result<String, GenicamError> {
    if name.parse::<std::net::Ipv4Addr>().is_ok() {
        return Ok(name.to_owned());
    }
    // The last discovery is used while it is recent, so the second camera of a pair costs no
    // second broadcast; a name it does not know is looked for again.
    let recent = {
        let cache = DISCOVERED
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        cache
            .as_ref()
            .filter(|(when, _)| when.elapsed() < DISCOVERY_REUSE)
            .and_then(|(_, devices)| devices.iter().find(|d| d.answers_to(name)).cloned())
    };
    if let Some(d) = recent {
        return Ok(d.id);
    }
    let devices = discover();
    devices
        .iter()
        .find(|d| d.answers_to(name))
        .map(|d| d.id.clone())
        .ok_or_else(|| GenicamError::NotFound {
            side,
            device: name.to_owned(),
            found: found_sentence(&devices),
        })
}
