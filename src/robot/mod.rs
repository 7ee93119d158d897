//! The robot side of picking: one [`Driver`] trait over every arm, safety limits applied
//! independently of the driver ([`safety`]), a simulated arm ([`sim`]), a client of the
//! Mitsubishi MELFA Ethernet "R3" text protocol ([`melfa`]) and an emulator of that protocol
//! backed by the simulated arm ([`emu`]).
//!
//! Poses are in the robot's base frame: position in millimetres, orientation as the
//! controller's A, B, C angles in degrees (degrees because they are what the controller and
//! the operator speak; nothing here composes rotations).
//!
//! Threading: every [`Driver`] method takes `&self` and drivers are `Send + Sync`, so one
//! driver is shared as `Arc<D>` between the thread that moves and the thread (UI, watchdog)
//! that may have to stop it. [`Driver::stop`] is always accepted, also while another thread
//! is blocked in a move, and is processed before any further request of that move.

pub mod emu;
pub mod melfa;
pub mod safety;
pub mod sim;

pub use safety::{SafeDriver, Safety};

use serde::{Deserialize, Serialize};

/// A Cartesian pose of the tool in the robot's base frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    /// Position x, millimetres.
    pub x_mm: f64,
    /// Position y, millimetres.
    pub y_mm: f64,
    /// Position z, millimetres.
    pub z_mm: f64,
    /// Rotation A (about x), degrees.
    pub a_deg: f64,
    /// Rotation B (about y), degrees.
    pub b_deg: f64,
    /// Rotation C (about z), degrees.
    pub c_deg: f64,
}

impl Pose {
    /// A pose from position (mm) and A, B, C (deg).
    #[must_use]
    pub fn new(x_mm: f64, y_mm: f64, z_mm: f64, a_deg: f64, b_deg: f64, c_deg: f64) -> Self {
        Self {
            x_mm,
            y_mm,
            z_mm,
            a_deg,
            b_deg,
            c_deg,
        }
    }

    /// The six values in the order x, y, z, a, b, c.
    #[must_use]
    pub fn to_array(&self) -> [f64; 6] {
        [
            self.x_mm, self.y_mm, self.z_mm, self.a_deg, self.b_deg, self.c_deg,
        ]
    }

    /// A pose from the six values in the order x, y, z, a, b, c.
    #[must_use]
    pub fn from_array(v: [f64; 6]) -> Self {
        Self::new(v[0], v[1], v[2], v[3], v[4], v[5])
    }

    /// Distance between the positions of two poses, millimetres.
    #[must_use]
    pub fn distance_mm(&self, other: &Pose) -> f64 {
        ((self.x_mm - other.x_mm).powi(2)
            + (self.y_mm - other.y_mm).powi(2)
            + (self.z_mm - other.z_mm).powi(2))
        .sqrt()
    }

    /// Largest difference of the A, B, C angles of two poses, degrees, each taken the short
    /// way round (179 and -179 are 2 apart).
    #[must_use]
    pub fn rotation_deg(&self, other: &Pose) -> f64 {
        let d = |a: f64, b: f64| {
            let x = (a - b).rem_euclid(360.0);
            x.min(360.0 - x)
        };
        d(self.a_deg, other.a_deg)
            .max(d(self.b_deg, other.b_deg))
            .max(d(self.c_deg, other.c_deg))
    }

    /// The same pose with `dz_mm` added to z.
    #[must_use]
    pub fn raised(&self, dz_mm: f64) -> Self {
        Self {
            z_mm: self.z_mm + dz_mm,
            ..*self
        }
    }
}

impl std::fmt::Display for Pose {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "({:.2}, {:.2}, {:.2} mm; {:.2}, {:.2}, {:.2} deg)",
            self.x_mm, self.y_mm, self.z_mm, self.a_deg, self.b_deg, self.c_deg
        )
    }
}

/// The state of the gripper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Gripper {
    /// Open (released).
    #[default]
    Open,
    /// Closed (gripping).
    Closed,
}

/// What a driver reports about the arm.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RobotState {
    /// The current tool pose.
    pub pose: Pose,
    /// The gripper.
    pub gripper: Gripper,
    /// Whether the servo power is on.
    pub servo_on: bool,
    /// Whether a motion is in progress.
    pub moving: bool,
    /// Speed override, percent.
    pub override_percent: f64,
    /// The controller's current error (number and text), if any.
    pub error: Option<String>,
}

/// One axis of a jog.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JogAxis {
    /// Along x (step in mm).
    X,
    /// Along y (step in mm).
    Y,
    /// Along z (step in mm).
    Z,
    /// About A (step in deg).
    A,
    /// About B (step in deg).
    B,
    /// About C (step in deg).
    C,
}

impl JogAxis {
    /// Whether the axis is a rotation (step in degrees) rather than a translation (mm).
    #[must_use]
    pub fn is_rotation(self) -> bool {
        matches!(self, Self::A | Self::B | Self::C)
    }

    /// The lower-case name used in messages (`x`, ..., `c`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::X => "x",
            Self::Y => "y",
            Self::Z => "z",
            Self::A => "a",
            Self::B => "b",
            Self::C => "c",
        }
    }
}

/// A jog: one step along or about one axis, relative to the current pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Jog {
    /// The axis.
    pub axis: JogAxis,
    /// The signed step: millimetres for x, y, z, degrees for a, b, c.
    pub step: f64,
}

impl Jog {
    /// The pose `from` moved by this jog.
    #[must_use]
    pub fn apply(&self, from: &Pose) -> Pose {
        let mut v = from.to_array();
        let i = match self.axis {
            JogAxis::X => 0,
            JogAxis::Y => 1,
            JogAxis::Z => 2,
            JogAxis::A => 3,
            JogAxis::B => 4,
            JogAxis::C => 5,
        };
        v[i] += self.step;
        Pose::from_array(v)
    }
}

/// Errors of every robot driver.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobotError {
    /// The controller could not be reached.
    #[error("cannot connect to the robot controller at {addr}: {message}")]
    ConnectionRefused {
        /// Address tried.
        addr: String,
        /// The operating system's reason.
        message: String,
    },
    /// The connection broke (closed by the controller, cable, reset).
    #[error("the connection to the robot controller was dropped during `{command}`: {message}")]
    ConnectionDropped {
        /// The request in flight.
        command: String,
        /// What the socket reported.
        message: String,
    },
    /// A request was made without a connection (never connected, or dropped earlier).
    #[error("not connected to the robot controller (connect first)")]
    NotConnected,
    /// No reply within the configured time; the connection is closed afterwards.
    #[error("no reply from the robot controller to `{command}` within {timeout_s:.2} s")]
    Timeout {
        /// The request that got no reply.
        command: String,
        /// The configured time, seconds.
        timeout_s: f64,
    },
    /// The controller refused a request with an error number (and its text).
    #[error("the robot controller refused `{command}`: error {number}: {text}")]
    Controller {
        /// The request refused.
        command: String,
        /// The controller's error number.
        number: u32,
        /// The controller's text for it (ERRORMES), or why it is unknown.
        text: String,
    },
    /// A reply that does not follow the protocol.
    #[error("unexpected reply from the robot controller to `{command}`: `{reply}`")]
    Protocol {
        /// The request.
        command: String,
        /// The reply as received.
        reply: String,
    },
    /// A target or step outside the safety limits; nothing was sent.
    #[error("refused by the safety limits: {0}")]
    OutsideLimits(String),
    /// The arm is not ready for the request (servo off, busy, not connected).
    #[error("the robot is not ready: {0}")]
    NotReady(String),
    /// The motion was stopped before it reached its target.
    #[error("the motion was stopped before reaching {target}")]
    Stopped {
        /// The target that was not reached.
        target: Pose,
    },
}

/// An arm: the simulated one, a MELFA controller over TCP, or a wrapper such as [`SafeDriver`].
///
/// Every method takes `&self`; implementations keep their connection behind a lock so that the
/// driver can be shared (`Arc<D>`) between threads. [`Driver::stop`] must be callable from any
/// thread at any time, also while another thread is blocked in a move, and must take effect
/// before the moving thread sends anything further. Moves block until the target is reached,
/// the motion is stopped ([`RobotError::Stopped`]) or an error occurs.
pub trait Driver: Send + Sync {
    /// A short description for logs (`sim`, `melfa 192.168.0.20:10001`).
    fn name(&self) -> String;

    /// Connects (or reconnects after an error) and takes control of the arm.
    ///
    /// # Errors
    /// [`RobotError::ConnectionRefused`] and any error of the opening requests.
    fn connect(&self) -> Result<(), RobotError>;

    /// Gives control back and closes the connection.
    ///
    /// # Errors
    /// Errors of the closing requests (the connection is closed anyway).
    fn disconnect(&self) -> Result<(), RobotError>;

    /// The current state: pose, gripper, servo, motion, override, error.
    ///
    /// # Errors
    /// Communication errors.
    fn state(&self) -> Result<RobotState, RobotError>;

    /// Switches the servo power on or off.
    ///
    /// # Errors
    /// Communication and controller errors.
    fn set_servo(&self, on: bool) -> Result<(), RobotError>;

    /// Sets the speed override, percent of the arm's maximum speed.
    ///
    /// # Errors
    /// Communication and controller errors; a value outside (0, 100].
    fn set_override(&self, percent: f64) -> Result<(), RobotError>;

    /// Moves to `target` by joint interpolation (fastest; the path is not a straight line).
    ///
    /// # Errors
    /// Communication and controller errors, [`RobotError::Stopped`].
    fn move_joint(&self, target: &Pose) -> Result<(), RobotError>;

    /// Moves to `target` along a straight line.
    ///
    /// # Errors
    /// Communication and controller errors, [`RobotError::Stopped`].
    fn move_linear(&self, target: &Pose) -> Result<(), RobotError>;

    /// One Cartesian step or rotation from the current pose, along a straight line.
    ///
    /// # Errors
    /// As [`Driver::state`] and [`Driver::move_linear`].
    fn jog(&self, jog: Jog) -> Result<(), RobotError> {
        let from = self.state()?.pose;
        self.move_linear(&jog.apply(&from))
    }

    /// Opens or closes the gripper.
    ///
    /// # Errors
    /// Communication and controller errors.
    fn set_gripper(&self, gripper: Gripper) -> Result<(), RobotError>;

    /// Moves to the home pose by joint interpolation.
    ///
    /// # Errors
    /// As [`Driver::move_joint`].
    fn home(&self) -> Result<(), RobotError>;

    /// The home pose this driver moves to.
    fn home_pose(&self) -> Pose;

    /// Stops any motion at once. Callable from any thread, always; see the trait's notes.
    ///
    /// # Errors
    /// Communication errors of sending the stop (the motion may still be stopping).
    fn stop(&self) -> Result<(), RobotError>;
}

impl<D: Driver + ?Sized> Driver for std::sync::Arc<D> {
    fn name(&self) -> String {
        (**self).name()
    }
    fn connect(&self) -> Result<(), RobotError> {
        (**self).connect()
    }
    fn disconnect(&self) -> Result<(), RobotError> {
        (**self).disconnect()
    }
    fn state(&self) -> Result<RobotState, RobotError> {
        (**self).state()
    }
    fn set_servo(&self, on: bool) -> Result<(), RobotError> {
        (**self).set_servo(on)
    }
    fn set_override(&self, percent: f64) -> Result<(), RobotError> {
        (**self).set_override(percent)
    }
    fn move_joint(&self, target: &Pose) -> Result<(), RobotError> {
        (**self).move_joint(target)
    }
    fn move_linear(&self, target: &Pose) -> Result<(), RobotError> {
        (**self).move_linear(target)
    }
    fn jog(&self, jog: Jog) -> Result<(), RobotError> {
        (**self).jog(jog)
    }
    fn set_gripper(&self, gripper: Gripper) -> Result<(), RobotError> {
        (**self).set_gripper(gripper)
    }
    fn home(&self) -> Result<(), RobotError> {
        (**self).home()
    }
    fn home_pose(&self) -> Pose {
        (**self).home_pose()
    }
    fn stop(&self) -> Result<(), RobotError> {
        (**self).stop()
    }
}
