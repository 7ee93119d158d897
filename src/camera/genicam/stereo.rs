//! The stereo pair of GenICam cameras: both armed, one trigger (software, a hardware line, or
//! free-running frames), both frames taken with their timestamps, and a pair whose frames are
//! further apart than the camera file's limit refused. A camera that stops answering is named
//! and closed; the next capture opens it again and says so in the log.

use super::GenicamError;
use super::device::{GenicamCamera, GrabbedFrame};
use super::settings::{SkewClock, StereoCameraSettings, TriggerChoice};
use crate::camera::source::PairSource;
use image::GrayImage;
use std::time::{Duration, Instant};

/// How many times a pair refused for its skew is taken before the capture fails.
pub const SKEW_TRIES: u32 = 3;

/// A captured pair.
#[derive(Debug, Clone)]
pub struct StereoFrame {
    /// Left image, 8-bit gray.
    pub left: GrayImage,
    /// Right image, 8-bit gray.
    pub right: GrayImage,
    /// Time between the two frames on the camera file's clock, ms.
    pub skew_ms: f64,
    /// The left camera's frame counter.
    pub left_frame_id: u64,
    /// The right camera's frame counter.
    pub right_frame_id: u64,
}

/// What the pair has done since it was opened.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct CaptureStats {
    /// Pairs delivered.
    pub pairs: u64,
    /// Pairs refused for their skew (each taken again, up to [`SKEW_TRIES`] times).
    pub refused_skew: u64,
    /// Frames that arrived incomplete and were skipped, both cameras.
    pub incomplete_frames: u64,
    /// Frames older than the trigger, discarded unread, both cameras.
    pub stale_frames: u64,
    /// Waits that ran out.
    pub timeouts: u64,
    /// Times a camera was opened again after it stopped answering.
    pub reconnects: u64,
    /// The last pair's skew, ms.
    pub last_skew_ms: Option<f64>,
    /// The largest skew of a delivered pair, ms.
    pub max_skew_ms: f64,
    /// Pairs a second over the last few captures.
    pub pair_rate_hz: f64,
}

/// Two GenICam cameras as one stereo source.
pub struct GenicamStereo {
    settings: StereoCameraSettings,
    left: Option<GenicamCamera>,
    right: Option<GenicamCamera>,
    stats: CaptureStats,
    last_pair: Option<Instant>,
    log: Vec<String>,
}

impl std::fmt::Debug for GenicamStereo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.describe())
    }
}

impl GenicamStereo {
    /// Opens and arms both cameras.
    ///
    /// # Errors
    /// Invalid settings ([`GenicamError::Settings`]), or the first camera
    /// that cannot be opened or set up.
    pub fn open(settings: StereoCameraSettings) -> Result<Self, GenicamError> {
        settings.validate().map_err(GenicamError::Settings)?;
        let left = GenicamCamera::open("left", &settings.left, &settings.trigger)?;
        let right = GenicamCamera::open("right", &settings.right, &settings.trigger)?;
        let log = vec![format!(
            "opened {} and {}",
            left.describe(),
            right.describe()
        )];
        Ok(Self {
            settings,
            left: Some(left),
            right: Some(right),
            stats: CaptureStats::default(),
            last_pair: None,
            log,
        })
    }

    /// The camera file in use (exposure and gain as last set).
    #[must_use]
    pub fn settings(&self) -> &StereoCameraSettings {
        &self.settings
    }

    /// What has happened so far.
    #[must_use]
    pub fn stats(&self) -> &CaptureStats {
        &self.stats
    }

    /// The log lines since the last call: opened, lost, reconnected.
    pub fn take_log(&mut self) -> Vec<String> {
        std::mem::take(&mut self.log)
    }

    /// The open camera of a side, if it is open.
    #[must_use]
    pub fn camera(&self, side: Side) -> Option<&GenicamCamera> {
        match side {
            Side::Left => self.left.as_ref(),
            Side::Right => self.right.as_ref(),
        }
    }

    /// Sets one camera's exposure, µs.
    ///
    /// # Errors
    /// A closed camera, a value outside its limits, or a camera that refuses it.
    pub fn set_exposure_us(&mut self, side: Side, us: f64) -> Result<(), GenicamError> {
        let cam = self.open_side(side)?;
        cam.set_exposure_us(us)?;
        self.side_settings(side).exposure_us = Some(us);
        Ok(())
    }

    /// Sets one camera's gain.
    ///
    /// # Errors
    /// A closed camera, a value outside its limits, or a camera that refuses it.
    pub fn set_gain(&mut self, side: Side, gain: f64) -> Result<(), GenicamError> {
        let cam = self.open_side(side)?;
        cam.set_gain(gain)?;
        self.side_settings(side).gain = Some(gain);
        Ok(())
    }

    fn side_settings(&mut self, side: Side) -> &mut super::CameraSettings {
        match side {
            Side::Left => &mut self.settings.left,
            Side::Right => &mut self.settings.right,
        }
    }

    /// The side's camera, opened again if it was lost.
    fn open_side(&mut self, side: Side) -> Result<&mut GenicamCamera, GenicamError> {
        let (slot, cam_settings) = match side {
            Side::Left => (&mut self.left, &self.settings.left),
            Side::Right => (&mut self.right, &self.settings.right),
        };
        if slot.is_none() {
            let cam = GenicamCamera::open(side.name(), cam_settings, &self.settings.trigger)?;
            self.stats.reconnects += 1;
            self.log.push(format!("{} reconnected", cam.describe()));
            *slot = Some(cam);
        }
        slot.as_mut().ok_or_else(|| GenicamError::Lost {
            side: side.name(),
            device: cam_settings.device.clone(),
            message: "not open".to_owned(),
        })
    }

    /// Triggers and takes one pair.
    ///
    /// # Errors
    /// [`GenicamError`] naming the camera that failed; [`GenicamError::Skew`] for a pair whose
    /// frames are not of one instant; [`GenicamError::SizeMismatch`].
    pub fn capture(&mut self) -> Result<StereoFrame, GenicamError> {
        let mut tries = 1;
        loop {
            match self.capture_once() {
                Err(GenicamError::Skew { skew_ms, .. }) if tries < SKEW_TRIES => {
                    self.log.push(format!(
                        "pair {} ms apart refused; taking it again ({} of {SKEW_TRIES})",
                        (skew_ms * 10.0).round() / 10.0,
                        tries + 1
                    ));
                    tries += 1;
                }
                other => return other,
            }
        }
    }

    /// One attempt at a pair.
    fn capture_once(&mut self) -> Result<StereoFrame, GenicamError> {
        self.open_side(Side::Left)?;
        self.open_side(Side::Right)?;
        let timeout = Duration::from_millis(self.settings.frame_timeout_ms);
        let waiting_for = match &self.settings.trigger {
            TriggerChoice::Software => "the camera did not answer the software trigger".to_owned(),
            TriggerChoice::Line(l) => format!("no trigger pulse arrived on {l}"),
            TriggerChoice::FreeRun => "the free-running camera sent no frame".to_owned(),
        };
        let software = self.settings.trigger == TriggerChoice::Software;
        let (Some(left), Some(right)) = (self.left.as_mut(), self.right.as_mut()) else {
            return Err(GenicamError::Lost {
                side: "left",
                device: self.settings.left.device.clone(),
                message: "not open".to_owned(),
            });
        };
        // Each camera is triggered and read on its own thread, so neither camera's trigger
        // waits for the other's acknowledgement or frame.
        let (l, r) = std::thread::scope(|scope| {
            let other = scope.spawn(|| shoot(right, software, timeout, &waiting_for));
            let l = shoot(left, software, timeout, &waiting_for);
            let r = other.join().unwrap_or_else(|_| Shot {
                stale: 0,
                incomplete: 0,
                frame: Err(GenicamError::Lost {
                    side: "right",
                    device: String::new(),
                    message: "the capture thread failed".to_owned(),
                }),
            });
            (l, r)
        });
        for shot in [&l, &r] {
            self.stats.stale_frames += shot.stale;
            self.stats.incomplete_frames += shot.incomplete;
            if matches!(shot.frame, Err(GenicamError::Timeout { .. })) {
                self.stats.timeouts += 1;
            }
        }
        let left = self.settle(Side::Left, l.frame);
        let right = self.settle(Side::Right, r.frame);
        self.pair(left?, right?)
    }

    /// Closes a side whose camera is lost, logging it; passes the result on.
    fn settle<T>(
        &mut self,
        side: Side,
        result: Result<T, GenicamError>,
    ) -> Result<T, GenicamError> {
        if let Err(e @ GenicamError::Lost { .. }) = &result {
            self.log
                .push(format!("{e}; closed, opened again at the next capture"));
            match side {
                Side::Left => self.left = None,
                Side::Right => self.right = None,
            }
        }
        result
    }

    /// Checks the two frames against each other and counts the pair.
    fn pair(
        &mut self,
        left: GrabbedFrame,
        right: GrabbedFrame,
    ) -> Result<StereoFrame, GenicamError> {
        if left.image.dimensions() != right.image.dimensions() {
            return Err(GenicamError::SizeMismatch {
                left_width: left.image.width(),
                left_height: left.image.height(),
                right_width: right.image.width(),
                right_height: right.image.height(),
            });
        }
        let (a, b, clock) = match self.settings.skew_clock {
            SkewClock::Host => (left.host_timestamp_ns, right.host_timestamp_ns, "host"),
            SkewClock::Device => (
                left.device_timestamp_ns,
                right.device_timestamp_ns,
                "device",
            ),
        };
        let skew_ms = a.abs_diff(b) as f64 / 1e6;
        if skew_ms > self.settings.max_skew_ms {
            self.stats.refused_skew += 1;
            return Err(GenicamError::Skew {
                skew_ms,
                limit_ms: self.settings.max_skew_ms,
                clock,
            });
        }
        self.stats.pairs += 1;
        self.stats.last_skew_ms = Some(skew_ms);
        self.stats.max_skew_ms = self.stats.max_skew_ms.max(skew_ms);
        let now = Instant::now();
        if let Some(last) = self.last_pair.replace(now) {
            let hz = 1.0 / now.duration_since(last).as_secs_f64().max(1e-6);
            self.stats.pair_rate_hz = if self.stats.pair_rate_hz > 0.0 {
                0.8 * self.stats.pair_rate_hz + 0.2 * hz
            } else {
                hz
            };
        }
        Ok(StereoFrame {
            left: left.image,
            right: right.image,
            skew_ms,
            left_frame_id: left.frame_id,
            right_frame_id: right.frame_id,
        })
    }

    /// `GenICam LEFT1 / RIGHT1 (software trigger)`.
    #[must_use]
    pub fn describe(&self) -> String {
        format!(
            "GenICam {} / {} ({} trigger)",
            self.settings.left.device,
            self.settings.right.device,
            self.settings.trigger.label()
        )
    }
}

/// One camera's part of a pair.
struct Shot {
    stale: u64,
    incomplete: u64,
    frame: Result<GrabbedFrame, GenicamError>,
}

/// Discards the frames older than this pair, triggers (in software mode) and takes the frame.
fn shoot(cam: &mut GenicamCamera, software: bool, timeout: Duration, waiting_for: &str) -> Shot {
    let stale = cam.drain() as u64;
    let before = cam.incomplete;
    let frame = if software {
        cam.software_trigger()
            .and_then(|()| cam.grab(timeout, waiting_for))
    } else {
        cam.grab(timeout, waiting_for)
    };
    Shot {
        stale,
        incomplete: cam.incomplete - before,
        frame,
    }
}

impl PairSource for GenicamStereo {
    fn next_pair(&mut self) -> Result<(GrayImage, GrayImage), String> {
        self.capture()
            .map(|f| (f.left, f.right))
            .map_err(|e| e.to_string())
    }

    fn describe(&self) -> String {
        GenicamStereo::describe(self)
    }
}

/// A camera of the pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The left camera.
    Left,
    /// The right camera.
    Right,
}

impl Side {
    /// `left` or `right`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Left => "left",
            Self::Right => "right",
        }
    }
}
