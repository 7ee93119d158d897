//! Piles with rigid-body physics (rapier3d): springs as compounds of capsules along their helix,
//! so they can nest and lean like real ones, poured into the part box and settled.
//! Deterministic for a given seed (rapier is deterministic on one machine and build).
//!
//! Physics runs in metres in the cell frame (z up from the box floor); poses are handed back
//! in millimetres in the left camera frame.

use super::cell::Cell;
use super::render::{CellFrame, SpringPose};
use super::spring::Centreline;
use super::wire::{self, Wire};
use crate::calib::StereoRig;
use crate::params::SpringSpec;
use nalgebra::{Matrix3, Point3, Quaternion, Rotation3, UnitQuaternion};
use rand::{Rng, SeedableRng};
use rapier3d::prelude::*;

/// How a pile was made, for reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SettleStats {
    /// Physics steps taken.
    pub steps: usize,
    /// Simulated time, s.
    pub simulated_s: f64,
    /// Whether every spring came to rest before the time limit.
    pub settled: bool,
    /// Wall-clock time, s.
    pub wall_s: f64,
}

/// Settings of the pouring and settling.
#[derive(Debug, Clone, PartialEq)]
pub struct PourSettings {
    /// Time step, s.
    pub dt_s: f64,
    /// Give up after this much simulated time, s.
    pub max_time_s: f64,
    /// Capsules per turn of the physics model (coarser than the renderer's).
    pub segments_per_turn: usize,
    /// Friction coefficient steel on steel and on the box.
    pub friction: f64,
    /// Linear and angular damping, 1/s: the springs sink into the box at under half a metre
    /// per second, about a wire radius per step.
    pub damping: f64,
}

impl Default for PourSettings {
    fn default() -> Self {
        Self {
            dt_s: 1.0 / 480.0,
            max_time_s: 4.0,
            segments_per_turn: 8,
            friction: 0.4,
            damping: 20.0,
        }
    }
}

const MM: f32 = 1e-3;

fn v(x: f64, y: f64, z: f64) -> Vector {
    Vector::new(x as f32 * MM, y as f32 * MM, z as f32 * MM)
}

/// Pours `count` springs into the part box of `cell` and lets them settle.
#[must_use]
pub fn pour(
    rig: &StereoRig,
    cell: &Cell,
    spec: &SpringSpec,
    count: usize,
    seed: u64,
    settings: &PourSettings,
) -> (Vec<SpringPose>, SettleStats) {
    let start = std::time::Instant::now();
    let frame = CellFrame::new(rig, cell);
    let mut world = PhysicsWorld {
        gravity: Vector::new(0.0, 0.0, -9.81),
        ..PhysicsWorld::default()
    };
    world.integration_parameters.dt = settings.dt_s as f32;
    world.integration_parameters.length_unit = 0.01;

    // The box: floor and walls, the walls taller than drawn so nothing is thrown out.
    let b = &cell.part_box;
    let (hx, hy) = (0.5 * b.inner_size_mm[0], 0.5 * b.inner_size_mm[1]);
    let t = b.wall_thickness_mm;
    let wall_h = b.wall_height_mm.max(250.0);
    let fixed: [(Vector, [f64; 3]); 5] = [
        (v(0.0, 0.0, -0.5 * t), [hx + t, hy + t, 0.5 * t]),
        (
            v(-hx - 0.5 * t, 0.0, 0.5 * wall_h),
            [0.5 * t, hy + t, 0.5 * wall_h],
        ),
        (
            v(hx + 0.5 * t, 0.0, 0.5 * wall_h),
            [0.5 * t, hy + t, 0.5 * wall_h],
        ),
        (
            v(0.0, -hy - 0.5 * t, 0.5 * wall_h),
            [hx, 0.5 * t, 0.5 * wall_h],
        ),
        (
            v(0.0, hy + 0.5 * t, 0.5 * wall_h),
            [hx, 0.5 * t, 0.5 * wall_h],
        ),
    ];
    for (at, half) in fixed {
        let h = v(half[0], half[1], half[2]);
        world.insert(
            RigidBodyBuilder::fixed().translation(at),
            ColliderBuilder::cuboid(h.x, h.y, h.z).friction(settings.friction as f32),
        );
    }

    // One compound shape for every spring.
    let line = Centreline::new(spec, settings.segments_per_turn);
    let r = line.wire_radius_mm as f32 * MM;
    // Keep the capsules inside the end planes (the renderer clips the tube there).
    let limit = line.half_length_mm - line.wire_radius_mm;
    let clip = |p: Point3<f64>| Point3::new(p.x, p.y, p.z.clamp(-limit, limit));
    let parts: Vec<(Pose, SharedShape)> = (0..line.segments())
        .map(|i| {
            let (a, c) = (clip(line.points[i]), clip(line.points[i + 1]));
            (
                Pose::IDENTITY,
                SharedShape::capsule(v(a.x, a.y, a.z), v(c.x, c.y, c.z), r),
            )
        })
        .collect();
    let shape = SharedShape::compound(parts);

    // Spawn on a grid of cells above the box, one spring per cell, random orientations.
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let reach = 0.5 * spec.free_length_mm.hypot(spec.outer_diameter_mm) + 1.0;
    let cell_size = 2.0 * reach;
    let nx = ((2.0 * hx) / cell_size).floor().max(1.0) as usize;
    let ny = ((2.0 * hy) / cell_size).floor().max(1.0) as usize;
    let mut handles = Vec::with_capacity(count);
    for k in 0..count {
        let layer = k / (nx * ny);
        let (ix, iy) = ((k % (nx * ny)) % nx, (k % (nx * ny)) / nx);
        let jitter = 0.25 * cell_size;
        let x = -hx + cell_size * (ix as f64 + 0.5) + rng.random_range(-jitter..jitter) * 0.5;
        let y = -hy + cell_size * (iy as f64 + 0.5) + rng.random_range(-jitter..jitter) * 0.5;
        let z = reach + 5.0 + layer as f64 * (cell_size + 2.0);
        // Uniform random orientation.
        let q = UnitQuaternion::from_quaternion(Quaternion::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ));
        let rot = Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32);
        let body = RigidBodyBuilder::dynamic()
            .pose(Pose::from_parts(v(x, y, z), rot))
            .linear_damping(settings.damping as f32)
            .angular_damping(settings.damping as f32)
            .ccd_enabled(true);
        let collider = ColliderBuilder::new(shape.clone())
            .density(7850.0)
            .friction(settings.friction as f32)
            .restitution(0.05);
        handles.push(world.insert(body, collider).0);
    }

    let max_steps = (settings.max_time_s / settings.dt_s).ceil() as usize;
    let mut steps = 0;
    let mut settled = false;
    while steps < max_steps {
        world.step();
        steps += 1;
        // At rest: every spring asleep, or slower than 2 mm/s and 0.05 rad/s.
        if steps % 24 == 0
            && handles.iter().all(|h| {
                let body = &world.bodies[*h];
                body.is_sleeping()
                    || (body.linvel().length() < 2e-3 && body.angvel().length() < 0.05)
            })
        {
            settled = true;
            break;
        }
    }

    let camera_from_cell: Matrix3<f64> = frame.cell_from_camera.transpose();
    let poses = handles
        .iter()
        .map(|h| {
            let p = world.bodies[*h].position();
            let (tr, q) = (p.translation, p.rotation);
            let center_cell = Point3::new(
                f64::from(tr.x) / 1e-3,
                f64::from(tr.y) / 1e-3,
                f64::from(tr.z) / 1e-3,
            );
            let q_cell = UnitQuaternion::from_quaternion(Quaternion::new(
                f64::from(q.w),
                f64::from(q.x),
                f64::from(q.y),
                f64::from(q.z),
            ));
            let r_cam =
                Rotation3::from_matrix_unchecked(camera_from_cell) * q_cell.to_rotation_matrix();
            SpringPose {
                center_mm: frame.to_camera(&center_cell),
                rotation: UnitQuaternion::from_rotation_matrix(&r_cam),
            }
        })
        .collect();
    (
        poses,
        SettleStats {
            steps,
            simulated_s: steps as f64 * settings.dt_s,
            settled,
            wall_s: start.elapsed().as_secs_f64(),
        },
    )
}

/// The smallest clearance between the wires of two different springs at `poses`, mm: the gap
/// between the closest wire surfaces, negative where two springs interpenetrate. The wire is the
/// rendered one: `segments_per_turn` pieces per turn (the cell's `render.segments_per_turn`),
/// the tube cut by the ground end planes; see [`wire::clearance_mm`]. `f64::MAX` for fewer
/// than two springs.
#[must_use]
pub fn min_clearance_mm(spec: &SpringSpec, segments_per_turn: usize, poses: &[SpringPose]) -> f64 {
    let wire = Wire::new(spec, segments_per_turn);
    let mut best = f64::MAX;
    for i in 0..poses.len() {
        for j in i + 1..poses.len() {
            if (poses[i].center_mm - poses[j].center_mm).norm()
                > spec.free_length_mm.hypot(spec.outer_diameter_mm) + spec.wire_diameter_mm
            {
                continue;
            }
            best = best.min(wire::clearance_mm(&wire, &poses[i], &poses[j]));
        }
    }
    best
}
