//! The physical cell the picking works in, whatever drives it (the simulated cell or a real
//! one): the part box, the cell frame at its floor, and the gripper on the arm.

use crate::calib::StereoRig;
use crate::config::{Check, FieldError};
use nalgebra::{Matrix3, Point3, Vector3};
use serde::{Deserialize, Serialize};

pub mod gripper;
pub use gripper::GripperConfig;

/// The part box: inner size and walls; its floor is the rig's reference plane.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartBox {
    /// Inner width (camera x) and depth (camera y), mm.
    pub inner_size_mm: [f64; 2],
    /// Height of the walls above the floor, mm.
    pub wall_height_mm: f64,
    /// Thickness of walls and floor, mm.
    pub wall_thickness_mm: f64,
    /// Centre of the box floor, as camera x and y (left camera frame), mm.
    pub center_mm: [f64; 2],
    /// Diffuse albedo of the box (0-1), matte.
    pub albedo: f64,
}

/// The largest size of a part box, and the farthest its centre may lie from the camera's
/// axis, mm.
pub const MAX_BOX_MM: f64 = 5000.0;

impl PartBox {
    /// Checks that the box has a size, walls and an albedo in range.
    ///
    /// # Errors
    /// A [`FieldError`] naming the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        Check::positive_at_most("inner_size_mm[0]", self.inner_size_mm[0], MAX_BOX_MM)?;
        Check::positive_at_most("inner_size_mm[1]", self.inner_size_mm[1], MAX_BOX_MM)?;
        Check::non_negative_at_most("wall_height_mm", self.wall_height_mm, MAX_BOX_MM)?;
        Check::positive_at_most("wall_thickness_mm", self.wall_thickness_mm, MAX_BOX_MM)?;
        Check::range("center_mm[0]", self.center_mm[0], -MAX_BOX_MM, MAX_BOX_MM)?;
        Check::range("center_mm[1]", self.center_mm[1], -MAX_BOX_MM, MAX_BOX_MM)?;
        Check::range("albedo", self.albedo, 0.0, 1.0)?;
        Ok(())
    }

    /// The wall nearest `c` (cell frame: origin at the floor's centre): how far `c` is from
    /// it, mm, and its inward normal.
    #[must_use]
    pub fn nearest_wall(&self, c: &Point3<f64>) -> (f64, Vector3<f64>) {
        let (hx, hy) = (0.5 * self.inner_size_mm[0], 0.5 * self.inner_size_mm[1]);
        [
            (hx - c.x, Vector3::new(-1.0, 0.0, 0.0)),
            (c.x + hx, Vector3::new(1.0, 0.0, 0.0)),
            (hy - c.y, Vector3::new(0.0, -1.0, 0.0)),
            (c.y + hy, Vector3::new(0.0, 1.0, 0.0)),
        ]
        .into_iter()
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .unwrap_or((f64::INFINITY, Vector3::zeros()))
    }
}

/// Transform between the left camera frame and the cell frame (origin at the box floor centre,
/// z up toward the cameras).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellFrame {
    /// Rotation taking camera vectors into the cell frame.
    pub cell_from_camera: Matrix3<f64>,
    /// Box floor centre in the camera frame.
    pub origin: Point3<f64>,
}

impl CellFrame {
    /// The cell frame of `rig` and the box `part_box`.
    #[must_use]
    pub fn new(rig: &StereoRig, part_box: &PartBox) -> Self {
        let n = rig.reference_plane.normal_vector();
        let up = -n;
        let x = (Vector3::x() - up * up.x).normalize();
        let y = up.cross(&x);
        let cell_from_camera = Matrix3::from_rows(&[x.transpose(), y.transpose(), up.transpose()]);
        // The floor point below the given camera x, y.
        let [cx, cy] = part_box.center_mm;
        let d = rig.reference_plane.distance_mm;
        let z = (d - n.x * cx - n.y * cy) / n.z;
        Self {
            cell_from_camera,
            origin: Point3::new(cx, cy, z),
        }
    }

    /// A camera-frame point in the cell frame.
    #[must_use]
    pub fn to_cell(&self, p: &Point3<f64>) -> Point3<f64> {
        Point3::from(self.cell_from_camera * (p - self.origin))
    }

    /// A cell-frame point in the camera frame.
    #[must_use]
    pub fn to_camera(&self, p: &Point3<f64>) -> Point3<f64> {
        self.origin + self.cell_from_camera.transpose() * p.coords
    }
}
