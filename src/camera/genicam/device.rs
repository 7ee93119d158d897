//! One GenICam camera, opened by serial, id or address and set up from its
//! [`CameraSettings`]: pixel format, region, exposure, gain and trigger, each read back and
//! checked against the camera's limits. Frames arrive as 8-bit gray with the device's and the
//! host's timestamps.

use super::settings::{CameraSettings, PixelFormatChoice, TriggerChoice};
use super::{GenicamError, resolve, with_aravis};
use aravis::prelude::*;
use aravis::{BufferStatus, Camera, Stream};
use image::GrayImage;
use std::time::{Duration, Instant};

/// Buffers queued on a camera's stream.
const STREAM_BUFFERS: usize = 4;
/// Incomplete frames in a row after which a grab gives up.
const MAX_INCOMPLETE_IN_A_ROW: u32 = 3;

/// A frame as it arrived.
#[derive(Debug, Clone)]
pub struct GrabbedFrame {
    /// The pixels, 8-bit gray.
    pub image: GrayImage,
    /// The camera's timestamp, ns (its own clock).
    pub device_timestamp_ns: u64,
    /// When the frame reached this computer, ns (the host's clock).
    pub host_timestamp_ns: u64,
    /// The camera's frame counter.
    pub frame_id: u64,
}

/// One open camera with its stream running.
pub struct GenicamCamera {
    side: &'static str,
    /// The name it was opened by (serial, id or address), for messages.
    device: String,
    camera: Camera,
    stream: Stream,
    format: PixelFormatChoice,
    serial: String,
    model: String,
    /// Frames received whole.
    pub frames: u64,
    /// Frames received incomplete (missing packets, timeouts inside the frame).
    pub incomplete: u64,
}

impl std::fmt::Debug for GenicamCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.describe())
    }
}

impl GenicamCamera {
    /// Opens the device `settings.device` names, applies the settings and the trigger, and
    /// starts acquisition.
    ///
    /// # Errors
    /// [`GenicamError`] naming the side, the device and the setting that failed.
    pub fn open(
        side: &'static str,
        settings: &CameraSettings,
        trigger: &TriggerChoice,
    ) -> Result<Self, GenicamError> {
        let id = resolve(side, &settings.device)?;
        let camera = with_aravis(|| Camera::new(Some(&id))).map_err(|e| GenicamError::Open {
            side,
            device: settings.device.clone(),
            message: e.to_string(),
        })?;
        take_control(&camera).map_err(|message| GenicamError::Open {
            side,
            device: settings.device.clone(),
            message,
        })?;
        // A camera left acquiring by an application that ended without stopping it keeps
        // sending to that application's address; stopping first makes the start below set
        // this one's stream up. (A camera that is not acquiring may refuse the stop.)
        let _ = camera.stop_acquisition();
        let feature = |feature: &str, e: &dyn std::fmt::Display| GenicamError::Feature {
            side,
            device: settings.device.clone(),
            feature: feature.to_owned(),
            message: e.to_string(),
        };
        let format = choose_format(&camera, settings.pixel_format)
            .map_err(|m| feature("PixelFormat", &m))?;
        camera
            .set_pixel_format_from_string(format.name())
            .map_err(|e| feature("PixelFormat", &e))?;
        if let Some(roi) = settings.roi {
            set_region(&camera, roi).map_err(|m| feature("Region", &m))?;
        }
        if let Some(us) = settings.exposure_us {
            set_exposure(&camera, us).map_err(|m| feature("ExposureTime", &m))?;
        }
        if let Some(g) = settings.gain {
            set_gain(&camera, g).map_err(|m| feature("Gain", &m))?;
        }
        match trigger {
            TriggerChoice::Software => camera.set_trigger("Software"),
            TriggerChoice::Line(line) => camera.set_trigger(line),
            TriggerChoice::FreeRun => camera
                .clear_triggers()
                .and_then(|()| camera.set_acquisition_mode(aravis::AcquisitionMode::Continuous)),
        }
        .map_err(|e| feature("Trigger", &e))?;
        let payload = camera.payload().map_err(|e| feature("PayloadSize", &e))?;
        let stream = camera.create_stream().map_err(|e| feature("stream", &e))?;
        for _ in 0..STREAM_BUFFERS {
            stream.push_buffer(aravis::Buffer::new_allocate(payload as usize));
        }
        camera
            .start_acquisition()
            .map_err(|e| feature("AcquisitionStart", &e))?;
        let serial = camera
            .device_serial_number()
            .map(|s| s.to_string())
            .unwrap_or_else(|_| settings.device.clone());
        let model = camera
            .model_name()
            .map(|s| s.to_string())
            .unwrap_or_default();
        Ok(Self {
            side,
            device: settings.device.clone(),
            camera,
            stream,
            format,
            serial,
            model,
            frames: 0,
            incomplete: 0,
        })
    }

    /// `left camera 21345678 (acA1300-60gm, Mono12 scaled to 8 bits)`.
    #[must_use]
    pub fn describe(&self) -> String {
        let format = if self.format == PixelFormatChoice::Mono8 {
            "Mono8".to_owned()
        } else {
            format!("{} scaled to 8 bits", self.format.name())
        };
        format!(
            "{} camera {} ({}, {format})",
            self.side, self.serial, self.model
        )
    }

    /// The exposure now, µs.
    ///
    /// # Errors
    /// When the camera has no exposure control.
    pub fn exposure_us(&self) -> Result<f64, GenicamError> {
        self.camera
            .exposure_time()
            .map_err(|e| self.feature_error("ExposureTime", &e))
    }

    /// The gain now.
    ///
    /// # Errors
    /// When the camera has no gain control.
    pub fn gain(&self) -> Result<f64, GenicamError> {
        self.camera
            .gain()
            .map_err(|e| self.feature_error("Gain", &e))
    }

    /// The camera's exposure limits, µs.
    ///
    /// # Errors
    /// When the camera has no exposure control.
    pub fn exposure_bounds_us(&self) -> Result<(f64, f64), GenicamError> {
        self.camera
            .exposure_time_bounds()
            .map_err(|e| self.feature_error("ExposureTime", &e))
    }

    /// The camera's gain limits.
    ///
    /// # Errors
    /// When the camera has no gain control.
    pub fn gain_bounds(&self) -> Result<(f64, f64), GenicamError> {
        self.camera
            .gain_bounds()
            .map_err(|e| self.feature_error("Gain", &e))
    }

    /// Sets the exposure, µs, within the camera's limits.
    ///
    /// # Errors
    /// A value outside the limits, or a camera that refuses it.
    pub fn set_exposure_us(&self, us: f64) -> Result<(), GenicamError> {
        set_exposure(&self.camera, us).map_err(|m| self.feature_error("ExposureTime", &m))
    }

    /// Sets the gain within the camera's limits.
    ///
    /// # Errors
    /// A value outside the limits, or a camera that refuses it.
    pub fn set_gain(&self, gain: f64) -> Result<(), GenicamError> {
        set_gain(&self.camera, gain).map_err(|m| self.feature_error("Gain", &m))
    }

    fn feature_error(&self, feature: &str, e: &dyn std::fmt::Display) -> GenicamError {
        GenicamError::Feature {
            side: self.side,
            device: self.device.clone(),
            feature: feature.to_owned(),
            message: e.to_string(),
        }
    }

    /// Sends the software trigger.
    ///
    /// # Errors
    /// [`GenicamError::Lost`] when the camera does not take the command.
    pub fn software_trigger(&self) -> Result<(), GenicamError> {
        self.camera
            .software_trigger()
            .map_err(|e| GenicamError::Lost {
                side: self.side,
                device: self.device.clone(),
                message: format!("TriggerSoftware: {e}"),
            })
    }

    /// Hands every frame waiting in the stream back unread (frames older than the next
    /// trigger); returns how many there were.
    pub fn drain(&mut self) -> usize {
        let mut n = 0;
        while let Some(buffer) = self.stream.try_pop_buffer() {
            self.stream.push_buffer(buffer);
            n += 1;
        }
        n
    }

    /// Whether the camera still answers a register read.
    ///
    /// # Errors
    /// [`GenicamError::Lost`] with Aravis' message.
    pub fn check_alive(&self) -> Result<(), GenicamError> {
        self.camera
            .integer("Width")
            .map(|_| ())
            .map_err(|e| GenicamError::Lost {
                side: self.side,
                device: self.device.clone(),
                message: e.to_string(),
            })
    }

    /// The next whole frame, waiting at most `timeout`. Incomplete frames are counted and
    /// skipped, up to [`MAX_INCOMPLETE_IN_A_ROW`] in a row.
    ///
    /// # Errors
    /// [`GenicamError::Timeout`], [`GenicamError::Lost`] (the camera no longer answers) or
    /// [`GenicamError::Incomplete`].
    pub fn grab(
        &mut self,
        timeout: Duration,
        waiting_for: &str,
    ) -> Result<GrabbedFrame, GenicamError> {
        let deadline = Instant::now() + timeout;
        let mut bad_in_a_row = 0;
        loop {
            let left_us = deadline
                .saturating_duration_since(Instant::now())
                .as_micros();
            let popped = (left_us > 0)
                .then(|| {
                    self.stream
                        .timeout_pop_buffer(u64::try_from(left_us).unwrap_or(u64::MAX))
                })
                .flatten();
            let Some(buffer) = popped else {
                self.check_alive()?;
                return Err(GenicamError::Timeout {
                    side: self.side,
                    device: self.device.clone(),
                    timeout_ms: u64::try_from(timeout.as_millis()).unwrap_or(u64::MAX),
                    why: waiting_for.to_owned(),
                });
            };
            let status = buffer.status();
            if status != BufferStatus::Success {
                self.incomplete += 1;
                bad_in_a_row += 1;
                self.stream.push_buffer(buffer);
                if bad_in_a_row >= MAX_INCOMPLETE_IN_A_ROW {
                    return Err(GenicamError::Incomplete {
                        side: self.side,
                        device: self.device.clone(),
                        count: bad_in_a_row,
                        status: format!("{status:?}"),
                    });
                }
                continue;
            }
            let frame = to_gray(&buffer, self.format).map(|image| GrabbedFrame {
                image,
                device_timestamp_ns: buffer.timestamp(),
                host_timestamp_ns: buffer.system_timestamp(),
                frame_id: buffer.frame_id(),
            });
            self.stream.push_buffer(buffer);
            let frame = frame.map_err(|m| self.feature_error("image", &m))?;
            self.frames += 1;
            return Ok(frame);
        }
    }
}

impl Drop for GenicamCamera {
    fn drop(&mut self) {
        let _ = self.camera.stop_acquisition();
    }
}

/// How long to try for control of a GigE Vision camera another application holds: one that
/// ended without letting go holds it until the camera's heartbeat timeout (a few seconds).
const CONTROL_WAIT: Duration = Duration::from_secs(6);

/// Makes sure this application controls a GigE Vision camera (Aravis opens one that another
/// application controls read-only, and its settings and triggers would then do nothing).
fn take_control(camera: &Camera) -> Result<(), String> {
    use aravis::glib::prelude::Cast;
    let Some(gv) = camera
        .device()
        .and_then(|d| d.downcast::<aravis::GvDevice>().ok())
    else {
        return Ok(());
    };
    let deadline = Instant::now() + CONTROL_WAIT;
    loop {
        if gv.is_controller() || gv.take_control().is_ok() {
            return Ok(());
        }
        if Instant::now() >= deadline {
            return Err(format!(
                "another application controls it (an application that ended without letting \
                 go holds it for the camera's heartbeat timeout); still held after {} s",
                CONTROL_WAIT.as_secs()
            ));
        }
        std::thread::sleep(Duration::from_millis(250));
    }
}

/// The format asked for, or the first monochrome one the camera offers.
fn choose_format(
    camera: &Camera,
    wanted: Option<PixelFormatChoice>,
) -> Result<PixelFormatChoice, String> {
    let offered: Vec<String> = camera
        .dup_available_pixel_formats_as_strings()
        .map(|v| v.iter().map(ToString::to_string).collect())
        .unwrap_or_default();
    if let Some(w) = wanted {
        if offered.is_empty() || offered.iter().any(|o| o == w.name()) {
            return Ok(w);
        }
        return Err(format!(
            "{} is not offered; the camera has {}",
            w.name(),
            offered.join(", ")
        ));
    }
    let preference = [
        PixelFormatChoice::Mono8,
        PixelFormatChoice::Mono12,
        PixelFormatChoice::Mono10,
        PixelFormatChoice::Mono16,
    ];
    if offered.is_empty() {
        return Ok(PixelFormatChoice::Mono8);
    }
    preference
        .into_iter()
        .find(|p| offered.iter().any(|o| o == p.name()))
        .ok_or_else(|| {
            format!(
                "no monochrome format (Mono8/10/12/16) among {}: coilpick reads gray images",
                offered.join(", ")
            )
        })
}

fn set_exposure(camera: &Camera, us: f64) -> Result<(), String> {
    let (lo, hi) = camera.exposure_time_bounds().map_err(|e| e.to_string())?;
    if !(lo..=hi).contains(&us) {
        return Err(format!("{us} µs is outside the camera's {lo}..{hi} µs"));
    }
    camera.set_exposure_time(us).map_err(|e| e.to_string())
}

fn set_gain(camera: &Camera, gain: f64) -> Result<(), String> {
    let (lo, hi) = camera.gain_bounds().map_err(|e| e.to_string())?;
    if !(lo..=hi).contains(&gain) {
        return Err(format!("{gain} is outside the camera's {lo}..{hi}"));
    }
    camera.set_gain(gain).map_err(|e| e.to_string())
}

fn set_region(camera: &Camera, roi: super::Roi) -> Result<(), String> {
    let as_i32 = |v: u32| i32::try_from(v).map_err(|_| format!("{v} px is too large"));
    let want = (
        as_i32(roi.x_px)?,
        as_i32(roi.y_px)?,
        as_i32(roi.width_px)?,
        as_i32(roi.height_px)?,
    );
    let (wlo, whi) = camera.width_bounds().map_err(|e| e.to_string())?;
    let (hlo, hhi) = camera.height_bounds().map_err(|e| e.to_string())?;
    if !(wlo..=whi).contains(&want.2) || !(hlo..=hhi).contains(&want.3) {
        return Err(format!(
            "{}x{} px: the camera takes widths {wlo}..{whi} and heights {hlo}..{hhi}",
            want.2, want.3
        ));
    }
    camera
        .set_region(want.0, want.1, want.2, want.3)
        .map_err(|e| e.to_string())?;
    let got = camera.region().map_err(|e| e.to_string())?;
    if got != want {
        return Err(format!(
            "asked for {}x{} at ({}, {}), the camera set {}x{} at ({}, {}): use sizes and offsets \
             the camera's increments allow",
            want.2, want.3, want.0, want.1, got.2, got.3, got.0, got.1
        ));
    }
    Ok(())
}

/// The buffer's pixels as 8-bit gray: Mono8 as it is, 10/12/16-bit little-endian samples by
/// their top 8 bits.
fn to_gray(buffer: &aravis::Buffer, format: PixelFormatChoice) -> Result<GrayImage, String> {
    let (w, h) = (buffer.image_width(), buffer.image_height());
    let (w, h) = (
        u32::try_from(w).map_err(|_| format!("width {w}"))?,
        u32::try_from(h).map_err(|_| format!("height {h}"))?,
    );
    if w == 0 || h == 0 || w > super::settings::MAX_SIDE_PX || h > super::settings::MAX_SIDE_PX {
        return Err(format!("a frame of {w}x{h} px"));
    }
    let data = buffer.image_data();
    let bytes_per_px = if format == PixelFormatChoice::Mono8 {
        1
    } else {
        2
    };
    let row = w as usize * bytes_per_px;
    let (x_pad, _) = buffer.image_padding();
    let stride = row + usize::try_from(x_pad).unwrap_or(0);
    if data.len() < stride * (h as usize - 1) + row {
        return Err(format!(
            "{} bytes for a {w}x{h} {} frame",
            data.len(),
            format.name()
        ));
    }
    let shift = format.bits() - 8;
    let mut out = Vec::with_capacity(w as usize * h as usize);
    for y in 0..h as usize {
        let line = &data[y * stride..y * stride + row];
        if bytes_per_px == 1 {
            out.extend_from_slice(line);
        } else {
            out.extend(line.chunks_exact(2).map(|p| {
                let v = u16::from_le_bytes([p[0], p[1]]) >> shift;
                u8::try_from(v).unwrap_or(u8::MAX)
            }));
        }
    }
    GrayImage::from_raw(w, h, out).ok_or_else(|| format!("a frame of {w}x{h} px"))
}
