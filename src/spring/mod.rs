//! The spring type: its dimensions, how its ends are made, which way it winds, and the wire's
//! place along the axis turn by turn (shared by the simulator and the detector).

use crate::config::{Check, FieldError};
use serde::{Deserialize, Serialize};

mod centreline;
pub use centreline::Centreline;

/// How the ends of the spring are made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndType {
    /// Closed end turns, ground flat (the paper's spring).
    ClosedGround,
    /// Closed end turns, not ground.
    Closed,
    /// Open ends.
    Open,
}

/// Which way the coil winds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CoilHand {
    /// Right-hand helix: the wire turns counter-clockwise, seen from the end it runs toward
    /// (the usual compression spring).
    #[default]
    Right,
    /// Left-hand helix.
    Left,
}

impl CoilHand {
    /// +1 for a right-hand helix, -1 for a left-hand one.
    #[must_use]
    pub fn sign(self) -> f64 {
        match self {
            Self::Right => 1.0,
            Self::Left => -1.0,
        }
    }
}

/// The wire centre's place along the axis of a spring, from one end to the other: at turn
/// `u = i * turns / (heights_mm.len() - 1)` it lies `heights_mm[i]` from the axis midpoint.
/// The simulator winds its wire on it, and the detector reads the end turns' highlights with it.
#[derive(Debug, Clone, PartialEq)]
pub struct WireProfile {
    /// Total turns of the wire.
    pub turns: f64,
    /// Height along the axis at evenly spaced turn angles, mm (first -, last + the half height
    /// of the centreline).
    pub heights_mm: Vec<f64>,
    /// Factor from [`SpringSpec::pitch_at_mm`] to the profile's own pitch (the integral is
    /// scaled to the exact length).
    pub pitch_scale: f64,
}

impl WireProfile {
    /// Turns of closed coil (pitch = wire diameter) at each end before the pitch ramps up.
    pub const DEAD_TURNS: f64 = 0.75;
    /// Turns over which the pitch ramps from the wire diameter to the pitch.
    pub const RAMP_TURNS: f64 = 0.5;

    /// Height of the wire centre at turn `u_turns` (linear between samples), mm; `None`
    /// beyond the wire's ends.
    #[must_use]
    pub fn height_at_mm(&self, u_turns: f64) -> Option<f64> {
        let last = self.heights_mm.len().checked_sub(1)?;
        if !(0.0..=self.turns).contains(&u_turns) || last == 0 {
            return None;
        }
        let x = u_turns / self.turns * last as f64;
        let i = (x.floor() as usize).min(last - 1);
        let f = x - i as f64;
        Some(self.heights_mm[i] * (1.0 - f) + self.heights_mm[i + 1] * f)
    }
}

/// Dimensions of the spring type.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpringSpec {
    /// Outer diameter of the coil, in millimetres.
    pub outer_diameter_mm: f64,
    /// Diameter of the wire, in millimetres.
    pub wire_diameter_mm: f64,
    /// Free (unloaded) length, in millimetres.
    pub free_length_mm: f64,
    /// Pitch of the active turns, in millimetres.
    pub pitch_mm: f64,
    /// End shape: closed turns ground flat (end faces), closed turns, or open ends.
    pub end_type: EndType,
    /// Which way the coil winds. The helix tilts each turn's wire by the lead angle, which
    /// moves a highlight around the coil on an inclined spring (`vision::optics::axis_center`).
    #[serde(default)]
    pub hand: CoilHand,
}

impl SpringSpec {
    /// The paper's spring (Table II), with a 2.0 mm wire.
    #[must_use]
    pub fn paper() -> Self {
        Self {
            outer_diameter_mm: 18.0,
            wire_diameter_mm: 2.0,
            free_length_mm: 34.0,
            pitch_mm: 5.0,
            end_type: EndType::ClosedGround,
            hand: CoilHand::Right,
        }
    }

    /// Radius of the helix that the wire centre follows, in millimetres.
    #[must_use]
    pub fn coil_radius_mm(&self) -> f64 {
        0.5 * (self.outer_diameter_mm - self.wire_diameter_mm)
    }

    /// Pitch, mm per turn, at turn `u_turns` of a wire of `total_turns` turns: closed ends
    /// touch (the wire diameter) for [`WireProfile::DEAD_TURNS`], then ramp up to the pitch over
    /// [`WireProfile::RAMP_TURNS`].
    #[must_use]
    pub fn pitch_at_mm(&self, u_turns: f64, total_turns: f64) -> f64 {
        let d = self.wire_diameter_mm;
        let p = self.pitch_mm;
        if self.end_type == EndType::Open {
            return p;
        }
        let from_end = u_turns.min(total_turns - u_turns);
        if from_end < WireProfile::DEAD_TURNS {
            d
        } else if from_end < WireProfile::DEAD_TURNS + WireProfile::RAMP_TURNS {
            d + (p - d) * (from_end - WireProfile::DEAD_TURNS) / WireProfile::RAMP_TURNS
        } else {
            p
        }
    }

    /// Where the wire's centre lies along the axis, turn by turn, from one end to the other
    /// (`segments` straight pieces; see [`WireProfile`]).
    #[must_use]
    pub fn wire_profile(&self, segments_per_turn: usize) -> WireProfile {
        let d = self.wire_diameter_mm;
        let ground = self.end_type == EndType::ClosedGround;
        // Ground ends: the end turn is ground flat over about three quarters of a turn, down
        // to a sliver at its tip, so its centreline starts a quarter wire beyond the end plane
        // (the tube is clipped there). Unground ends rest on the wire.
        let inset = if ground { -0.25 * d } else { 0.5 * d };
        let height = self.free_length_mm - 2.0 * inset;
        let turns = if self.end_type == EndType::Open {
            height / self.pitch_mm
        } else {
            let ends =
                WireProfile::DEAD_TURNS * d + WireProfile::RAMP_TURNS * 0.5 * (d + self.pitch_mm);
            let middle = ((height - 2.0 * ends) / self.pitch_mm).max(0.0);
            middle + 2.0 * (WireProfile::DEAD_TURNS + WireProfile::RAMP_TURNS)
        };
        let n = ((turns * segments_per_turn as f64).ceil() as usize).max(2);
        let du = turns / n as f64;
        // Integrate the pitch profile for z(u), then scale to the exact height.
        let mut z = vec![0.0; n + 1];
        for i in 1..=n {
            let u_mid = (i as f64 - 0.5) * du;
            z[i] = z[i - 1] + self.pitch_at_mm(u_mid, turns) * du;
        }
        let scale = if z[n] > 0.0 { height / z[n] } else { 1.0 };
        WireProfile {
            turns,
            heights_mm: z.iter().map(|zi| -0.5 * height + zi * scale).collect(),
            pitch_scale: scale,
        }
    }

    /// Checks the values.
    ///
    /// # Errors
    /// The first field with a bad value.
    pub fn validate(&self) -> Result<(), FieldError> {
        Check::range(
            "outer_diameter_mm",
            self.outer_diameter_mm,
            Self::MIN_SIZE_MM,
            Self::MAX_SIZE_MM,
        )?;
        Check::range(
            "wire_diameter_mm",
            self.wire_diameter_mm,
            Self::MIN_WIRE_MM,
            Self::MAX_SIZE_MM,
        )?;
        Check::range(
            "free_length_mm",
            self.free_length_mm,
            Self::MIN_SIZE_MM,
            Self::MAX_SIZE_MM,
        )?;
        Check::range(
            "pitch_mm",
            self.pitch_mm,
            Self::MIN_WIRE_MM,
            Self::MAX_SIZE_MM,
        )?;
        if self.wire_diameter_mm * 2.0 >= self.outer_diameter_mm {
            return Err(FieldError {
                field: "wire_diameter_mm".to_owned(),
                problem: "must be less than half of outer_diameter_mm".to_owned(),
            });
        }
        if self.pitch_mm < self.wire_diameter_mm {
            return Err(FieldError {
                field: "pitch_mm".to_owned(),
                problem: "must not be smaller than wire_diameter_mm".to_owned(),
            });
        }
        if self.free_length_mm < self.wire_diameter_mm {
            return Err(FieldError {
                field: "free_length_mm".to_owned(),
                problem: "must not be smaller than wire_diameter_mm".to_owned(),
            });
        }
        let turns = self.free_length_mm / self.pitch_mm;
        if turns > Self::MAX_TURNS {
            return Err(FieldError {
                field: "free_length_mm".to_owned(),
                problem: format!(
                    "gives {turns:.0} turns of pitch {} mm; a spring has at most {} turns",
                    self.pitch_mm,
                    Self::MAX_TURNS
                ),
            });
        }
        Ok(())
    }

    /// The smallest outer diameter and free length accepted, mm: below it the cameras of a
    /// bin-picking cell see no turns.
    pub const MIN_SIZE_MM: f64 = 1.0;
    /// The largest size of any dimension accepted, mm: more than any bin holds.
    pub const MAX_SIZE_MM: f64 = 1000.0;
    /// The thinnest wire (and smallest pitch) accepted, mm.
    pub const MIN_WIRE_MM: f64 = 0.1;
    /// The most turns a spring may have (free length over pitch): the wire's model is sampled
    /// per turn, so this bounds the work and memory of the simulator and the end turns.
    pub const MAX_TURNS: f64 = 200.0;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn implausible_springs_are_refused_naming_the_field() {
        let refused = |change: &dyn Fn(&mut SpringSpec), field: &str| {
            let mut s = SpringSpec::paper();
            change(&mut s);
            let err = s.validate().unwrap_err();
            assert_eq!(err.field, field, "{err}");
        };
        refused(&|s| s.free_length_mm = 1e308, "free_length_mm");
        refused(&|s| s.free_length_mm = 1e6, "free_length_mm");
        refused(&|s| s.wire_diameter_mm = 1e-6, "wire_diameter_mm");
        refused(&|s| s.pitch_mm = f64::NAN, "pitch_mm");
        // 34 mm at a pitch of 0.1 mm is 340 turns: more than a spring has.
        refused(
            &|s| {
                s.wire_diameter_mm = 0.1;
                s.pitch_mm = 0.1;
            },
            "free_length_mm",
        );
        refused(&|s| s.free_length_mm = 1.0, "free_length_mm");
        SpringSpec::paper().validate().unwrap();
        // The turn limit bounds the wire's model.
        let mut long = SpringSpec::paper();
        long.free_length_mm = long.pitch_mm * SpringSpec::MAX_TURNS;
        long.validate().unwrap();
        assert!(long.wire_profile(720).heights_mm.len() < 200_000);
    }
}
