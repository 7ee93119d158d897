//! A simulated arm: a pose that moves toward its target at a limited speed (so a move takes
//! time proportional to its length), a gripper, servo power and a stop. No kinematics: joint
//! and linear moves both interpolate the pose linearly. A time scale makes tests fast
//! (0.01 runs a one-second move in ten milliseconds).
//!
//! The arm records what it did ([`SimEvent`]); the picking simulation will judge grasps from
//! those events against the simulated cell.

use super::{Driver, Gripper, Pose, RobotError, RobotState};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Speeds and timing of the simulated arm.
#[derive(Debug, Clone, PartialEq)]
pub struct SimArmConfig {
    /// Cartesian speed at 100 % override, millimetres per (simulated) second.
    pub max_speed_mm_s: f64,
    /// Rotation speed at 100 % override, degrees per (simulated) second.
    pub max_rotation_speed_deg_s: f64,
    /// Real seconds per simulated second (1 = real time, 0.01 = a hundred times faster).
    pub time_scale: f64,
    /// Real time between two updates of the pose during a move, seconds.
    pub tick_s: f64,
    /// The home pose, and the pose at start.
    pub home: Pose,
}

impl Default for SimArmConfig {
    fn default() -> Self {
        Self {
            max_speed_mm_s: 1000.0,
            max_rotation_speed_deg_s: 180.0,
            time_scale: 1.0,
            tick_s: 0.005,
            home: Pose::new(400.0, 0.0, 400.0, 180.0, 0.0, 180.0),
        }
    }
}

/// Something the simulated arm did, for judging picks later.
#[derive(Debug, Clone, PartialEq)]
pub enum SimEvent {
    /// A move ended at `pose`; `reached` is false when it was stopped on the way.
    MoveEnded {
        /// Where the arm stopped.
        pose: Pose,
        /// Whether it reached its target.
        reached: bool,
    },
    /// The gripper changed to `gripper` at `pose`.
    Gripper {
        /// Open or closed.
        gripper: Gripper,
        /// Where the tool was.
        pose: Pose,
    },
}

#[derive(Debug)]
struct SimState {
    pose: Pose,
    gripper: Gripper,
    servo_on: bool,
    moving: bool,
    override_percent: f64,
    events: Vec<SimEvent>,
}

/// The simulated arm. Shared between threads as `Arc<SimArm>`; `stop` interrupts a move in
/// progress on another thread within one tick.
#[derive(Debug)]
pub struct SimArm {
    config: SimArmConfig,
    state: Mutex<SimState>,
    stop_requested: AtomicBool,
    /// Incremented by every stop; a move ends when it changes.
    stop_count: AtomicU64,
    connected: AtomicBool,
}

impl SimArm {
    /// A simulated arm at its home pose, servo off, gripper open, override 10 %.
    #[must_use]
    pub fn new(config: SimArmConfig) -> Self {
        let state = SimState {
            pose: config.home,
            gripper: Gripper::Open,
            servo_on: false,
            moving: false,
            override_percent: 10.0,
            events: Vec::new(),
        };
        Self {
            config,
            state: Mutex::new(state),
            stop_requested: AtomicBool::new(false),
            stop_count: AtomicU64::new(0),
            connected: AtomicBool::new(false),
        }
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &SimArmConfig {
        &self.config
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, SimState> {
        // A panic while holding the lock leaves plain data behind; keep using it.
        self.state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Everything the arm did so far, oldest first.
    #[must_use]
    pub fn events(&self) -> Vec<SimEvent> {
        self.lock().events.clone()
    }

    /// The current pose (without the connection check of [`Driver::state`]).
    #[must_use]
    pub fn pose(&self) -> Pose {
        self.lock().pose
    }

    /// Whether a move is in progress.
    #[must_use]
    pub fn is_moving(&self) -> bool {
        self.lock().moving
    }

    /// Simulated seconds a move from the current pose to `target` takes at the current override.
    #[must_use]
    pub fn move_duration_s(&self, target: &Pose) -> f64 {
        let st = self.lock();
        self.duration_s(&st.pose, target, st.override_percent)
    }

    fn duration_s(&self, from: &Pose, to: &Pose, override_percent: f64) -> f64 {
        let f = (override_percent / 100.0).max(1e-3);
        let t_lin = from.distance_mm(to) / (self.config.max_speed_mm_s * f);
        let t_rot = from.rotation_deg(to) / (self.config.max_rotation_speed_deg_s * f);
        t_lin.max(t_rot)
    }

    /// Starts a move and runs it to its end on the calling thread.
    fn run_move(&self, target: &Pose) -> Result<(), RobotError> {
        self.check_connected()?;
        let stops_before = self.stop_count.load(Ordering::SeqCst);
        let (start, duration_s) = {
            let mut st = self.lock();
            if !st.servo_on {
                return Err(RobotError::NotReady("the servo is off".to_owned()));
            }
            if st.moving {
                return Err(RobotError::NotReady("a move is in progress".to_owned()));
            }
            st.moving = true;
            (
                st.pose,
                self.duration_s(&st.pose, target, st.override_percent),
            )
        };
        self.stop_requested.store(false, Ordering::SeqCst);
        let real_s = duration_s * self.config.time_scale.max(0.0);
        let t0 = Instant::now();
        let tick = Duration::from_secs_f64(self.config.tick_s.max(1e-4));
        loop {
            let stopped = self.stop_requested.load(Ordering::SeqCst)
                || self.stop_count.load(Ordering::SeqCst) != stops_before;
            let elapsed_s = t0.elapsed().as_secs_f64();
            let s = if real_s <= 0.0 {
                1.0
            } else {
                (elapsed_s / real_s).min(1.0)
            };
            let a = start.to_array();
            let b = target.to_array();
            let mut v = [0.0; 6];
            for i in 0..6 {
                v[i] = a[i] + (b[i] - a[i]) * s;
            }
            let pose = if s >= 1.0 {
                *target
            } else {
                Pose::from_array(v)
            };
            let mut st = self.lock();
            st.pose = pose;
            if stopped || s >= 1.0 {
                st.moving = false;
                let reached = s >= 1.0 && !stopped;
                st.events.push(SimEvent::MoveEnded { pose, reached });
                return if reached {
                    Ok(())
                } else {
                    Err(RobotError::Stopped { target: *target })
                };
            }
            drop(st);
            std::thread::sleep(tick);
        }
    }

    fn check_connected(&self) -> Result<(), RobotError> {
        if self.connected.load(Ordering::SeqCst) {
            Ok(())
        } else {
            Err(RobotError::NotConnected)
        }
    }
}

impl Driver for SimArm {
    fn name(&self) -> String {
        "sim".to_owned()
    }

    fn connect(&self) -> Result<(), RobotError> {
        self.connected.store(true, Ordering::SeqCst);
        Ok(())
    }

    fn disconnect(&self) -> Result<(), RobotError> {
        self.connected.store(false, Ordering::SeqCst);
        Ok(())
    }

    fn state(&self) -> Result<RobotState, RobotError> {
        self.check_connected()?;
        let st = self.lock();
        Ok(RobotState {
            pose: st.pose,
            gripper: st.gripper,
            servo_on: st.servo_on,
            moving: st.moving,
            override_percent: st.override_percent,
            error: None,
        })
    }

    fn set_servo(&self, on: bool) -> Result<(), RobotError> {
        self.check_connected()?;
        if !on {
            self.stop_requested.store(true, Ordering::SeqCst);
        }
        self.lock().servo_on = on;
        Ok(())
    }

    fn set_override(&self, percent: f64) -> Result<(), RobotError> {
        self.check_connected()?;
        if !(percent.is_finite() && percent > 0.0 && percent <= 100.0) {
            return Err(RobotError::NotReady(format!(
                "override {percent} % is outside (0, 100]"
            )));
        }
        self.lock().override_percent = percent;
        Ok(())
    }

    fn move_joint(&self, target: &Pose) -> Result<(), RobotError> {
        self.run_move(target)
    }

    fn move_linear(&self, target: &Pose) -> Result<(), RobotError> {
        self.run_move(target)
    }

    fn set_gripper(&self, gripper: Gripper) -> Result<(), RobotError> {
        self.check_connected()?;
        let mut st = self.lock();
        st.gripper = gripper;
        let pose = st.pose;
        st.events.push(SimEvent::Gripper { gripper, pose });
        Ok(())
    }

    fn home(&self) -> Result<(), RobotError> {
        self.run_move(&self.config.home)
    }

    fn home_pose(&self) -> Pose {
        self.config.home
    }

    fn stop(&self) -> Result<(), RobotError> {
        self.stop_requested.store(true, Ordering::SeqCst);
        self.stop_count.fetch_add(1, Ordering::SeqCst);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    fn fast() -> SimArm {
        SimArm::new(SimArmConfig {
            time_scale: 0.01,
            tick_s: 0.001,
            ..SimArmConfig::default()
        })
    }

    #[test]
    fn move_takes_time_proportional_to_distance() {
        let arm = fast();
        arm.connect().unwrap();
        assert!(matches!(
            arm.move_linear(&Pose::default()),
            Err(RobotError::NotReady(_))
        ));
        arm.set_servo(true).unwrap();
        arm.set_override(100.0).unwrap();
        let home = arm.home_pose();
        let target = home.raised(-300.0); // 300 mm at 1000 mm/s: 0.3 s simulated, 3 ms real
        assert!((arm.move_duration_s(&target) - 0.3).abs() < 1e-9);
        arm.set_override(10.0).unwrap(); // 3 s simulated, 30 ms real
        let t0 = Instant::now();
        arm.move_linear(&target).unwrap();
        let real_s = t0.elapsed().as_secs_f64();
        assert!(real_s >= 0.029, "{real_s}");
        assert_eq!(arm.state().unwrap().pose, target);
        arm.set_gripper(Gripper::Closed).unwrap();
        assert_eq!(
            arm.events().last(),
            Some(&SimEvent::Gripper {
                gripper: Gripper::Closed,
                pose: target
            })
        );
    }

    #[test]
    fn stop_from_another_thread_ends_the_move_on_the_way() {
        let arm = Arc::new(SimArm::new(SimArmConfig {
            time_scale: 0.1,
            tick_s: 0.001,
            ..SimArmConfig::default()
        }));
        arm.connect().unwrap();
        arm.set_servo(true).unwrap();
        arm.set_override(10.0).unwrap();
        let target = arm.home_pose().raised(-300.0); // 3 s simulated, 0.3 s real
        let mover = {
            let arm = Arc::clone(&arm);
            std::thread::spawn(move || arm.move_linear(&target))
        };
        std::thread::sleep(Duration::from_millis(50));
        arm.stop().unwrap();
        let result = mover.join().unwrap();
        assert!(
            matches!(result, Err(RobotError::Stopped { .. })),
            "{result:?}"
        );
        let z = arm.pose().z_mm;
        assert!(z < 400.0 && z > 100.0, "{z}");
        assert!(!arm.is_moving());
    }
}
