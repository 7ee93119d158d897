//! The ray tracer of the simulated cell: polished steel springs (capsule chains with
//! interpolated normals, ground end faces), a matte part box, an LED spotlight with shadows, and
//! a sensor model (exposure, gamma, noise, 8-bit quantisation and saturation, blooming).
//!
//! Highlights come out of the light, the surface normals and the viewpoint: each camera sees
//! them where the normal bisects its own view direction and the light direction, so they sit at
//! different places on the wire in the left and right images, as real ones do.

use super::bvh::{Aabb, Bvh};
use super::cell::Cell;
use crate::calib::{CameraIntrinsics, StereoRig};
use crate::spring::Centreline;
use crate::workcell::{CellFrame, PartBox};
use image::GrayImage;
use nalgebra::{Matrix3, Point3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use std::f64::consts::PI;

/// Pose of one spring: its axis midpoint and the rotation of its local frame (z = axis) into the
/// left camera frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringPose {
    /// Axis midpoint in the left camera frame, mm.
    pub center_mm: Point3<f64>,
    /// Local frame to left camera frame.
    pub rotation: UnitQuaternion<f64>,
}

impl SpringPose {
    /// The axis direction (local z) in the camera frame, flipped to point toward the cameras.
    #[must_use]
    pub fn axis_toward_cameras(&self) -> Vector3<f64> {
        let a = self.rotation * Vector3::z();
        if a.z > 0.0 { -a } else { a }
    }
}

/// An axis-aligned cuboid in the cell frame (z up from the box floor), matte.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cuboid {
    /// Lower corner, mm.
    pub min: Point3<f64>,
    /// Upper corner, mm.
    pub max: Point3<f64>,
}

#[derive(Debug, Clone, Copy)]
struct Segment {
    a: Point3<f64>,
    b: Point3<f64>,
    ta: Vector3<f64>,
    tb: Vector3<f64>,
    spring: u32,
    /// -1 / +1 when the segment reaches the lower / upper end plane, 0 otherwise.
    end: i8,
}

/// What a ray hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Surface {
    /// A spring's wire (index of the spring).
    Wire(usize),
    /// A spring's ground end face.
    EndFace(usize),
    /// The part box, a block, or the table around.
    Matte,
}

/// A ray hit: distance, point, unit normal facing the ray, surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the (unit) ray, mm.
    pub t: f64,
    /// Hit point, left camera frame.
    pub point: Point3<f64>,
    /// Unit normal, facing the incoming ray.
    pub normal: Vector3<f64>,
    /// What was hit.
    pub surface: Surface,
}

/// The geometry of a scene, ready for ray casts.
pub struct Scene {
    segments: Vec<Segment>,
    bvh: Bvh,
    /// Unit axis (local z) of each spring, camera frame.
    axes: Vec<Vector3<f64>>,
    /// Spring poses, in the order of [`Surface::Wire`] indices.
    pub springs: Vec<SpringPose>,
    half_length_mm: f64,
    wire_radius_mm: f64,
    ground: bool,
    /// Matte cuboids (box walls, floor, blocks) in the cell frame.
    pub cuboids: Vec<Cuboid>,
    /// The cell frame.
    pub frame: CellFrame,
    table_z_mm: f64,
}

fn ray_capsule(
    o: &Point3<f64>,
    d: &Vector3<f64>,
    a: &Point3<f64>,
    b: &Point3<f64>,
    r: f64,
) -> Option<f64> {
    let ba = b - a;
    let oa = o - a;
    let baba = ba.dot(&ba);
    let bard = ba.dot(d);
    let baoa = ba.dot(&oa);
    let rdoa = d.dot(&oa);
    let oaoa = oa.dot(&oa);
    let qa = baba - bard * bard;
    let qb = baba * rdoa - baoa * bard;
    let qc = baba * oaoa - baoa * baoa - r * r * baba;
    let h = qb * qb - qa * qc;
    if h < 0.0 {
        return None;
    }
    if qa > 1e-12 {
        let t = (-qb - h.sqrt()) / qa;
        let y = baoa + t * bard;
        if y > 0.0 && y < baba {
            return (t > 1e-6).then_some(t);
        }
    }
    // The spherical caps.
    let y = baoa + ((-qb - h.sqrt()) / qa.max(1e-12)) * bard;
    let oc = if y <= 0.0 { oa } else { o - b };
    let b2 = d.dot(&oc);
    let c2 = oc.dot(&oc) - r * r;
    let h2 = b2 * b2 - c2;
    if h2 > 0.0 {
        let t = -b2 - h2.sqrt();
        return (t > 1e-6).then_some(t);
    }
    None
}

/// Distance from `p` to the segment `a b`, and the segment parameter of the closest point.
fn segment_distance(p: &Point3<f64>, a: &Point3<f64>, b: &Point3<f64>) -> (f64, f64) {
    let ba = b - a;
    let s = ((p - a).dot(&ba) / ba.dot(&ba).max(1e-12)).clamp(0.0, 1.0);
    ((p - (a + ba * s)).norm(), s)
}

fn ray_cuboid(o: &Point3<f64>, d: &Vector3<f64>, c: &Cuboid) -> Option<(f64, Vector3<f64>)> {
    let mut t0 = 1e-6;
    let mut t1 = f64::MAX;
    let mut normal = Vector3::zeros();
    for axis in 0..3 {
        if d[axis].abs() < 1e-15 {
            if o[axis] < c.min[axis] || o[axis] > c.max[axis] {
                return None;
            }
            continue;
        }
        let inv = 1.0 / d[axis];
        let (mut near, mut far) = ((c.min[axis] - o[axis]) * inv, (c.max[axis] - o[axis]) * inv);
        let mut n = Vector3::zeros();
        n[axis] = -d[axis].signum();
        if near > far {
            std::mem::swap(&mut near, &mut far);
        }
        if near > t0 {
            t0 = near;
            normal = n;
        }
        t1 = t1.min(far);
        if t0 > t1 {
            return None;
        }
    }
    (normal != Vector3::zeros()).then_some((t0, normal))
}

/// The wire of every spring at `poses` as segments of `line` in the left camera frame, with
/// their bounds grown by the wire radius.
fn wire_segments(line: &Centreline, poses: &[SpringPose]) -> (Vec<Segment>, Vec<Aabb>) {
    let r = line.wire_radius_mm;
    let mut segments = Vec::with_capacity(poses.len() * line.segments());
    let mut bounds = Vec::with_capacity(segments.capacity());
    for (k, pose) in poses.iter().enumerate() {
        let rot = pose.rotation.to_rotation_matrix();
        for i in 0..line.segments() {
            let (pa, pb) = (line.points[i], line.points[i + 1]);
            let end = match end_reached(line, &pa) {
                0 => end_reached(line, &pb),
                e => e,
            };
            let a = pose.center_mm + rot * pa.coords;
            let b = pose.center_mm + rot * pb.coords;
            let s = Segment {
                a,
                b,
                ta: rot * line.tangents[i],
                tb: rot * line.tangents[i + 1],
                spring: k as u32,
                end: if line.ground { end } else { 0 },
            };
            let rv = Vector3::repeat(r);
            bounds.push(Aabb {
                min: a.inf(&b) - rv,
                max: a.sup(&b) + rv,
            });
            segments.push(s);
        }
    }
    (segments, bounds)
}

/// -1 / +1 when the tube around centreline point `p` (spring frame) reaches the lower / upper
/// end plane, 0 otherwise.
fn end_reached(line: &Centreline, p: &Point3<f64>) -> i8 {
    let r = line.wire_radius_mm;
    if p.z - r < -line.half_length_mm + 1e-9 {
        -1
    } else if p.z + r > line.half_length_mm - 1e-9 {
        1
    } else {
        0
    }
}

/// The part box as cuboids in the cell frame: the floor slab under z = 0 and the four walls.
fn box_cuboids(pb: &PartBox) -> Vec<Cuboid> {
    let (hx, hy) = (0.5 * pb.inner_size_mm[0], 0.5 * pb.inner_size_mm[1]);
    let (t, h) = (pb.wall_thickness_mm, pb.wall_height_mm);
    vec![
        Cuboid {
            min: Point3::new(-hx - t, -hy - t, -t),
            max: Point3::new(hx + t, hy + t, 0.0),
        },
        Cuboid {
            min: Point3::new(-hx - t, -hy - t, 0.0),
            max: Point3::new(-hx, hy + t, h),
        },
        Cuboid {
            min: Point3::new(hx, -hy - t, 0.0),
            max: Point3::new(hx + t, hy + t, h),
        },
        Cuboid {
            min: Point3::new(-hx, -hy - t, 0.0),
            max: Point3::new(hx, -hy, h),
        },
        Cuboid {
            min: Point3::new(-hx, hy, 0.0),
            max: Point3::new(hx, hy + t, h),
        },
    ]
}

impl Scene {
    /// Builds the scene: springs of `spec` at `poses`, the part box of `cell`, and extra matte
    /// `blocks` (cell frame).
    #[must_use]
    pub fn new(
        rig: &StereoRig,
        cell: &Cell,
        spec: &crate::spring::SpringSpec,
        poses: &[SpringPose],
        blocks: &[Cuboid],
    ) -> Self {
        let line = Centreline::new(spec, cell.render.segments_per_turn);
        let r = line.wire_radius_mm;
        let (segments, bounds) = wire_segments(&line, poses);
        let bvh = Bvh::build(&bounds);
        let axes = poses.iter().map(|p| p.rotation * Vector3::z()).collect();
        let frame = CellFrame::new(rig, &cell.part_box);
        let t = cell.part_box.wall_thickness_mm;
        let mut cuboids = box_cuboids(&cell.part_box);
        cuboids.extend_from_slice(blocks);
        Self {
            segments,
            bvh,
            axes,
            springs: poses.to_vec(),
            half_length_mm: line.half_length_mm,
            wire_radius_mm: r,
            ground: line.ground,
            cuboids,
            frame,
            table_z_mm: -t,
        }
    }

    /// Tests one segment; returns the hit distance and surface.
    fn hit_segment(
        &self,
        o: &Point3<f64>,
        d: &Vector3<f64>,
        s: &Segment,
        t_max: f64,
    ) -> Option<(f64, Surface)> {
        let k = s.spring as usize;
        let pose = &self.springs[k];
        let axis = self.axes[k];
        let half = self.half_length_mm;
        let in_slab =
            |p: &Point3<f64>| !self.ground || (p - pose.center_mm).dot(&axis).abs() <= half + 1e-9;
        let mut best: Option<(f64, Surface)> = None;
        if let Some(t) = ray_capsule(o, d, &s.a, &s.b, self.wire_radius_mm)
            && t < t_max
            && in_slab(&(o + d * t))
        {
            best = Some((t, Surface::Wire(k)));
        }
        if s.end != 0 {
            // The ground face: the end plane where it cuts this segment's tube.
            let n_out = axis * f64::from(s.end);
            let denom = d.dot(&n_out);
            if denom < -1e-12 {
                let plane_point = pose.center_mm + n_out * half;
                let t = (plane_point - o).dot(&n_out) / denom;
                if t > 1e-6 && t < best.map_or(t_max, |b| b.0) {
                    let p = o + d * t;
                    if segment_distance(&p, &s.a, &s.b).0 <= self.wire_radius_mm {
                        best = Some((t, Surface::EndFace(k)));
                    }
                }
            }
        }
        best
    }

    /// The nearest hit along a unit ray, or `None` (nothing at all: not even the table).
    #[must_use]
    pub fn cast(&self, o: &Point3<f64>, d: &Vector3<f64>) -> Option<Hit> {
        let mut nearest: Option<(f64, usize, Surface)> = None;
        let t_wire = self.bvh.traverse(o, d, f64::MAX, false, |i, t_max| {
            let (t, surface) = self.hit_segment(o, d, &self.segments[i], t_max)?;
            nearest = Some((t, i, surface));
            Some(t)
        });
        // Matte geometry in the cell frame.
        let oc = self.frame.to_cell(o);
        let dc = self.frame.cell_from_camera * d;
        let mut matte: Option<(f64, Vector3<f64>)> = None;
        for c in &self.cuboids {
            if let Some((t, n)) = ray_cuboid(&oc, &dc, c)
                && t < matte.map_or(t_wire, |m| m.0)
            {
                matte = Some((t, n));
            }
        }
        if matte.is_none() && dc.z < 0.0 {
            let t = (self.table_z_mm - oc.z) / dc.z;
            if t > 0.0 && t < t_wire {
                matte = Some((t, Vector3::z()));
            }
        }
        if let Some((t, n_cell)) = matte {
            return Some(Hit {
                t,
                point: o + d * t,
                normal: self.frame.cell_from_camera.transpose() * n_cell,
                surface: Surface::Matte,
            });
        }
        let (t, i, surface) = nearest?;
        let p = o + d * t;
        let s = &self.segments[i];
        let normal = match surface {
            Surface::EndFace(k) => self.axes[k] * f64::from(s.end),
            _ => {
                let (_, u) = segment_distance(&p, &s.a, &s.b);
                let q = s.a + (s.b - s.a) * u;
                let tangent = (s.ta * (1.0 - u) + s.tb * u).normalize();
                let radial = p - q;
                let n = radial - tangent * radial.dot(&tangent);
                if n.norm() > 1e-12 {
                    n.normalize()
                } else {
                    radial.normalize()
                }
            }
        };
        let normal = if normal.dot(d) > 0.0 { -normal } else { normal };
        Some(Hit {
            t,
            point: p,
            normal,
            surface,
        })
    }

    /// Whether anything lies on the segment from `o` (unit direction `d`) up to `t_max`.
    #[must_use]
    pub fn occluded(&self, o: &Point3<f64>, d: &Vector3<f64>, t_max: f64) -> bool {
        let t = self.bvh.traverse(o, d, t_max, true, |i, t_max| {
            self.hit_segment(o, d, &self.segments[i], t_max)
                .map(|h| h.0)
        });
        if t < t_max {
            return true;
        }
        let oc = self.frame.to_cell(o);
        let dc = self.frame.cell_from_camera * d;
        self.cuboids
            .iter()
            .any(|c| ray_cuboid(&oc, &dc, c).is_some_and(|(t, _)| t < t_max))
    }
}

/// Rays of one camera: origin and unit directions per pixel, in the left camera frame.
pub struct CameraRays {
    origin: Point3<f64>,
    to_left: Matrix3<f64>,
    intrinsics: CameraIntrinsics,
    width: u32,
    height: u32,
}

impl CameraRays {
    /// The left (`right = false`) or right camera of `rig`.
    #[must_use]
    pub fn new(rig: &StereoRig, right: bool) -> Self {
        let [width, height] = rig.image_size;
        if right {
            let r = rig.right_from_left.rotation_matrix();
            let t = rig.right_from_left.translation();
            Self {
                origin: Point3::from(-(r.transpose() * t)),
                to_left: r.transpose(),
                intrinsics: rig.right.clone(),
                width,
                height,
            }
        } else {
            Self {
                origin: Point3::origin(),
                to_left: Matrix3::identity(),
                intrinsics: rig.left.clone(),
                width,
                height,
            }
        }
    }

    /// The optical centre, left camera frame.
    #[must_use]
    pub fn origin(&self) -> Point3<f64> {
        self.origin
    }

    /// Unit direction (left camera frame) of the ray through image point `(u, v)`, undoing the
    /// lens distortion by fixed-point iteration (as OpenCV's `undistortPoints`).
    #[must_use]
    pub fn direction(&self, u: f64, v: f64) -> Vector3<f64> {
        let k = &self.intrinsics;
        let xd = (u - k.cx_px) / k.fx_px;
        let yd = (v - k.cy_px) / k.fy_px;
        let (mut x, mut y) = (xd, yd);
        if !k.is_undistorted() {
            let [k1, k2, p1, p2, k3] = k.distortion;
            for _ in 0..20 {
                let r2 = x * x + y * y;
                let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
                let dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
                let dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
                x = (xd - dx) / radial;
                y = (yd - dy) / radial;
            }
        }
        (self.to_left * Vector3::new(x, y, 1.0)).normalize()
    }

    /// Projects a left-camera-frame point into this camera's image.
    #[must_use]
    pub fn project(&self, p: &Point3<f64>) -> Option<nalgebra::Point2<f64>> {
        let local = self.to_left.transpose() * (p - self.origin);
        self.intrinsics.project(&Point3::from(local))
    }

    /// Whether an image point lies inside the image.
    #[must_use]
    pub fn inside(&self, uv: &nalgebra::Point2<f64>) -> bool {
        uv.x >= -0.5
            && uv.y >= -0.5
            && uv.x < f64::from(self.width) - 0.5
            && uv.y < f64::from(self.height) - 0.5
    }
}

/// Shading of the cell: light and materials.
struct Shader<'a> {
    cell: &'a Cell,
    light_pos: Point3<f64>,
    spot_dir: Vector3<f64>,
    cos_inner: f64,
    cos_outer: f64,
}

impl<'a> Shader<'a> {
    fn new(cell: &'a Cell) -> Self {
        let l = &cell.light;
        let pos = Point3::from(l.position_mm);
        let target = Point3::from(l.target_mm);
        Self {
            cell,
            light_pos: pos,
            spot_dir: (target - pos).normalize(),
            cos_inner: l.cone_half_angle_deg.to_radians().cos(),
            cos_outer: (l.cone_half_angle_deg + l.falloff_deg).to_radians().cos(),
        }
    }

    /// Linear radiance toward the viewer along `-view_dir` from `hit`.
    fn radiance(&self, scene: &Scene, hit: &Hit, view_dir: &Vector3<f64>) -> f64 {
        let n = hit.normal;
        let v = -view_dir;
        let to_light = self.light_pos - hit.point;
        let dist = to_light.norm();
        let l = to_light / dist;
        let n_dot_l = n.dot(&l);
        let (albedo, specular) = match hit.surface {
            Surface::Matte => (self.cell.part_box.albedo, false),
            _ => (self.cell.steel.diffuse_albedo, true),
        };
        let ambient = self.cell.light.ambient * albedo;
        if n_dot_l <= 0.0 {
            return ambient;
        }
        // Spot cone with a smooth edge.
        let c = (-l).dot(&self.spot_dir);
        let spot = if c >= self.cos_inner {
            1.0
        } else if c <= self.cos_outer {
            0.0
        } else {
            let x = (c - self.cos_outer) / (self.cos_inner - self.cos_outer);
            x * x * (3.0 - 2.0 * x)
        };
        if spot <= 0.0 {
            return ambient;
        }
        if scene.occluded(&(hit.point + n * 1e-3), &l, dist) {
            return ambient;
        }
        let irradiance = self.cell.light.intensity * spot * n_dot_l / (dist * 1e-3).powi(2);
        let mut brdf = albedo / PI;
        if specular {
            let n_dot_v = n.dot(&v).max(1e-4);
            let h = (l + v).normalize();
            let n_dot_h = n.dot(&h).max(0.0);
            let a2 = self.cell.steel.roughness.powi(2);
            let denom = n_dot_h * n_dot_h * (a2 - 1.0) + 1.0;
            let d = a2 / (PI * denom * denom);
            let f0 = self.cell.steel.f0;
            let f = f0 + (1.0 - f0) * (1.0 - v.dot(&h).max(0.0)).powi(5);
            let k = self.cell.steel.roughness / 2.0;
            let g = (n_dot_l / (n_dot_l * (1.0 - k) + k)) * (n_dot_v / (n_dot_v * (1.0 - k) + k));
            brdf += d * f * g / (4.0 * n_dot_l * n_dot_v);
        }
        ambient + brdf * irradiance
    }
}

/// Renders one camera's linear image (radiance times exposure, 1.0 = saturation).
fn render_linear(scene: &Scene, cell: &Cell, cams: &CameraRays) -> Vec<f32> {
    let shader = Shader::new(cell);
    let (w, h) = (cams.width as usize, cams.height as usize);
    let exposure = cell.sensor.exposure;
    let sample = |u: f64, v: f64| -> f64 {
        let d = cams.direction(u, v);
        scene
            .cast(&cams.origin, &d)
            .map_or(0.0, |hit| shader.radiance(scene, &hit, &d) * exposure)
    };
    let mut image = vec![0.0f32; w * h];
    image.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, px) in row.iter_mut().enumerate() {
            *px = sample(x as f64, y as f64) as f32;
        }
    });
    let samples = cell.render.aa_samples;
    if samples == 0 {
        return image;
    }
    // Extra samples where a pixel differs from a neighbour (edges, highlight borders).
    let gamma = cell.sensor.gamma;
    let level = |v: f32| 255.0 * f64::from(v).clamp(0.0, 1.0).powf(1.0 / gamma);
    let threshold = cell.render.aa_threshold;
    let needs: Vec<bool> = (0..w * h)
        .into_par_iter()
        .map(|i| {
            let (x, y) = (i % w, i / w);
            let c = level(image[i]);
            let mut differs = false;
            for (dx, dy) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                if nx >= 0 && ny >= 0 && (nx as usize) < w && (ny as usize) < h {
                    differs |= (level(image[ny as usize * w + nx as usize]) - c).abs() > threshold;
                }
            }
            differs
        })
        .collect();
    // A rotated grid of offsets within the pixel.
    let offsets: Vec<(f64, f64)> = (0..samples)
        .map(|k| {
            let a = (k as f64 + 0.5) / samples as f64;
            let b = ((k as f64 * 0.618_034 + 0.31) % 1.0).abs();
            (a - 0.5, b - 0.5)
        })
        .collect();
    image.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, px) in row.iter_mut().enumerate() {
            if !needs[y * w + x] {
                continue;
            }
            let mut sum = f64::from(*px);
            for &(dx, dy) in &offsets {
                sum += sample(x as f64 + dx, y as f64 + dy);
            }
            *px = (sum / (samples as f64 + 1.0)) as f32;
        }
    });
    image
}

/// Turns a linear image into 8 bits: blooming, gamma, noise, quantisation and saturation.
fn develop(linear: &[f32], width: u32, height: u32, cell: &Cell, seed: u64) -> GrayImage {
    let s = &cell.sensor;
    let mut light: Vec<f32> = linear.to_vec();
    if s.bloom_strength > 0.0 {
        let excess: Vec<f32> = linear.iter().map(|&v| (v - 1.0).max(0.0)).collect();
        if let Ok(src) =
            opencv::core::Mat::new_rows_cols_with_data(height as i32, width as i32, &excess)
        {
            let mut blurred = opencv::core::Mat::default();
            let ok = opencv::imgproc::gaussian_blur(
                &src,
                &mut blurred,
                opencv::core::Size::new(0, 0),
                s.bloom_sigma_px,
                s.bloom_sigma_px,
                opencv::core::BORDER_REPLICATE,
            );
            use opencv::prelude::MatTraitConstManual;
            if let (Ok(()), Ok(data)) = (ok, blurred.data_typed::<f32>()) {
                for (v, b) in light.iter_mut().zip(data) {
                    *v += (s.bloom_strength as f32) * b;
                }
            }
        }
    }
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let mut out = GrayImage::new(width, height);
    for (px, &v) in out.iter_mut().zip(&light) {
        let level = 255.0 * f64::from(v).clamp(0.0, 1.0).powf(1.0 / s.gamma);
        let sigma = (s.read_noise.powi(2) + s.shot_noise.powi(2) * level / 255.0).sqrt();
        let noise: f64 = if sigma > 0.0 {
            // Sum of uniforms: close enough to Gaussian for sensor noise, and cheap.
            let u: f64 = (0..4).map(|_| rng.random::<f64>()).sum::<f64>() - 2.0;
            u * sigma * (3.0f64).sqrt()
        } else {
            0.0
        };
        *px = (level + noise).round().clamp(0.0, 255.0) as u8;
    }
    out
}

/// Renders both cameras of `rig` looking at `scene`.
#[must_use]
pub fn render_pair(
    rig: &StereoRig,
    cell: &Cell,
    scene: &Scene,
    seed: u64,
) -> (GrayImage, GrayImage) {
    let [w, h] = rig.image_size;
    let left = CameraRays::new(rig, false);
    let right = CameraRays::new(rig, true);
    let l = render_linear(scene, cell, &left);
    let r = render_linear(scene, cell, &right);
    (
        develop(&l, w, h, cell, seed),
        develop(&r, w, h, cell, seed ^ 0x5851_f42d),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A point of light 40x over saturation in the middle of a dark 41x41 image.
    fn hot_point() -> Vec<f32> {
        let mut linear = vec![0.01_f32; 41 * 41];
        linear[20 * 41 + 20] = 40.0;
        linear
    }

    fn quiet_cell(bloom_strength: f64) -> Cell {
        let mut cell = Cell::paper();
        cell.sensor.read_noise = 0.0;
        cell.sensor.shot_noise = 0.0;
        cell.sensor.bloom_strength = bloom_strength;
        cell.sensor.bloom_sigma_px = 3.0;
        cell
    }

    #[test]
    fn blooming_spreads_light_above_saturation_around_a_highlight() {
        let plain = develop(&hot_point(), 41, 41, &quiet_cell(0.0), 1);
        let bloomed = develop(&hot_point(), 41, 41, &quiet_cell(0.5), 1);
        let at = |img: &GrayImage, dx: u32| img.get_pixel(20 + dx, 20).0[0];
        // Without blooming the highlight is one saturated pixel on a dark floor.
        assert_eq!(at(&plain, 0), 255);
        assert_eq!(at(&plain, 3), at(&plain, 15));
        // With it, a halo: saturated next to the point, fading with distance, the far floor
        // untouched. This is what grows highlights at the bright box bottom (paper Sec. VII).
        assert_eq!(at(&bloomed, 0), 255);
        assert!(at(&bloomed, 1) > at(&plain, 1) + 100, "{}", at(&bloomed, 1));
        assert!(at(&bloomed, 3) > at(&plain, 3) + 50, "{}", at(&bloomed, 3));
        assert!(at(&bloomed, 3) > at(&bloomed, 6));
        assert!(at(&bloomed, 6) > at(&bloomed, 12));
        assert_eq!(at(&bloomed, 15), at(&plain, 15));
        // A threshold of 100 sees a blob where there was one pixel.
        let lit = |img: &GrayImage| img.pixels().filter(|p| p.0[0] > 100).count();
        assert!(
            lit(&bloomed) > 5 * lit(&plain),
            "{} vs {}",
            lit(&bloomed),
            lit(&plain)
        );
    }
}
