//! A bounding volume hierarchy over the wire segments (capsules) of a scene, for ray casts.

use nalgebra::{Point3, Vector3};

/// An axis-aligned box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Lower corner.
    pub min: Point3<f64>,
    /// Upper corner.
    pub max: Point3<f64>,
}

impl Aabb {
    /// The empty box.
    #[must_use]
    pub fn empty() -> Self {
        Self {
            min: Point3::new(f64::MAX, f64::MAX, f64::MAX),
            max: Point3::new(f64::MIN, f64::MIN, f64::MIN),
        }
    }

    /// Grows the box to hold `other`.
    pub fn merge(&mut self, other: &Self) {
        self.min = self.min.inf(&other.min);
        self.max = self.max.sup(&other.max);
    }

    /// Entry distance of a ray (origin, inverse direction) into the box, if it enters before
    /// `t_max`.
    #[inline]
    #[must_use]
    pub fn hit(&self, origin: &Point3<f64>, inv_dir: &Vector3<f64>, t_max: f64) -> Option<f64> {
        let mut t0: f64 = 0.0;
        let mut t1 = t_max;
        for axis in 0..3 {
            let a = (self.min[axis] - origin[axis]) * inv_dir[axis];
            let b = (self.max[axis] - origin[axis]) * inv_dir[axis];
            let (near, far) = if a < b { (a, b) } else { (b, a) };
            t0 = t0.max(near);
            t1 = t1.min(far);
            if t0 > t1 {
                return None;
            }
        }
        Some(t0)
    }

    fn center(&self) -> Point3<f64> {
        nalgebra::center(&self.min, &self.max)
    }
}

/// One node: a box and either two children or a range of primitives.
#[derive(Debug, Clone, Copy)]
struct Node {
    bounds: Aabb,
    /// For a leaf, index of the first primitive in `order`; else index of the left child.
    first: u32,
    /// Number of primitives (0 for an inner node; its right child is `first + 1`... no, stored).
    count: u32,
    /// Right child of an inner node.
    right: u32,
}

/// The hierarchy: primitives are referred to by index.
#[derive(Debug, Clone, Default)]
pub struct Bvh {
    nodes: Vec<Node>,
    order: Vec<u32>,
}

const LEAF_SIZE: usize = 2;

impl Bvh {
    /// Builds the hierarchy over primitives with the given bounds (median split on the widest
    /// axis of the centroids).
    #[must_use]
    pub fn build(bounds: &[Aabb]) -> Self {
        let mut order: Vec<u32> = (0..bounds.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * bounds.len() / LEAF_SIZE + 1);
        if !bounds.is_empty() {
            Self::build_range(bounds, &mut order, 0, bounds.len(), &mut nodes);
        }
        Self { nodes, order }
    }

    fn build_range(
        bounds: &[Aabb],
        order: &mut [u32],
        start: usize,
        end: usize,
        nodes: &mut Vec<Node>,
    ) -> u32 {
        let mut b = Aabb::empty();
        let mut centers = Aabb::empty();
        for &i in &order[start..end] {
            b.merge(&bounds[i as usize]);
            let c = bounds[i as usize].center();
            centers.merge(&Aabb { min: c, max: c });
        }
        let index = nodes.len() as u32;
        nodes.push(Node {
            bounds: b,
            first: start as u32,
            count: (end - start) as u32,
            right: 0,
        });
        if end - start <= LEAF_SIZE {
            return index;
        }
        let mid = Self::split(bounds, order, start, end, &centers).unwrap_or((start + end) / 2);
        let left = Self::build_range(bounds, order, start, mid, nodes);
        let right = Self::build_range(bounds, order, mid, end, nodes);
        nodes[index as usize] = Node {
            bounds: b,
            first: left,
            count: 0,
            right,
        };
        index
    }

    /// Partitions `order[start..end]` by the binned surface-area heuristic; returns the split
    /// index, or `None` to fall back to a median split.
    fn split(
        bounds: &[Aabb],
        order: &mut [u32],
        start: usize,
        end: usize,
        centers: &Aabb,
    ) -> Option<usize> {
        const BINS: usize = 12;
        let extent = centers.max - centers.min;
        let axis = if extent.x >= extent.y && extent.x >= extent.z {
            0
        } else if extent.y >= extent.z {
            1
        } else {
            2
        };
        let (lo, span) = (centers.min[axis], extent[axis]);
        if span <= 1e-12 {
            order[start..end].sort_unstable_by(|&a, &b| {
                bounds[a as usize].center()[axis].total_cmp(&bounds[b as usize].center()[axis])
            });
            return None;
        }
        let bin_of = |i: u32| -> usize {
            let c = bounds[i as usize].center()[axis];
            (((c - lo) / span) * BINS as f64)
                .floor()
                .clamp(0.0, (BINS - 1) as f64) as usize
        };
        let mut bin_box = [Aabb::empty(); BINS];
        let mut bin_count = [0usize; BINS];
        for &i in &order[start..end] {
            let b = bin_of(i);
            bin_box[b].merge(&bounds[i as usize]);
            bin_count[b] += 1;
        }
        let area = |b: &Aabb| {
            let d = b.max - b.min;
            if d.x < 0.0 {
                0.0
            } else {
                d.x * d.y + d.y * d.z + d.z * d.x
            }
        };
        let mut best = (f64::MAX, 0usize);
        for cut in 1..BINS {
            let (mut lb, mut rb) = (Aabb::empty(), Aabb::empty());
            let (mut ln, mut rn) = (0usize, 0usize);
            for k in 0..cut {
                lb.merge(&bin_box[k]);
                ln += bin_count[k];
            }
            for k in cut..BINS {
                rb.merge(&bin_box[k]);
                rn += bin_count[k];
            }
            if ln == 0 || rn == 0 {
                continue;
            }
            let cost = area(&lb) * ln as f64 + area(&rb) * rn as f64;
            if cost < best.0 {
                best = (cost, cut);
            }
        }
        if best.0 == f64::MAX {
            return None;
        }
        let slice = &mut order[start..end];
        let mut left = 0;
        for k in 0..slice.len() {
            if bin_of(slice[k]) < best.1 {
                slice.swap(left, k);
                left += 1;
            }
        }
        (left > 0 && left < slice.len()).then_some(start + left)
    }

    /// Visits the primitives whose boxes the ray enters before the current `t_max`, nearer
    /// boxes first. `visit(primitive, t_max)` returns a new, smaller `t_max` when it found a
    /// hit; returning `None` keeps the current one. With `any`, stops at the first hit.
    pub fn traverse(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        mut t_max: f64,
        any: bool,
        mut visit: impl FnMut(usize, f64) -> Option<f64>,
    ) -> f64 {
        if self.nodes.is_empty() {
            return t_max;
        }
        let inv = Vector3::new(1.0 / dir.x, 1.0 / dir.y, 1.0 / dir.z);
        let mut stack: [(u32, f64); 64] = [(0, 0.0); 64];
        let mut top = 0usize;
        let Some(t_root) = self.nodes[0].bounds.hit(origin, &inv, t_max) else {
            return t_max;
        };
        stack[top] = (0, t_root);
        top += 1;
        while top > 0 {
            top -= 1;
            let (index, t_entry) = stack[top];
            if t_entry > t_max {
                continue;
            }
            let node = &self.nodes[index as usize];
            if node.count > 0 {
                let first = node.first as usize;
                for &p in &self.order[first..first + node.count as usize] {
                    if let Some(t) = visit(p as usize, t_max) {
                        t_max = t_max.min(t);
                        if any {
                            return t_max;
                        }
                    }
                }
                continue;
            }
            let (l, r) = (node.first, node.right);
            let tl = self.nodes[l as usize].bounds.hit(origin, &inv, t_max);
            let tr = self.nodes[r as usize].bounds.hit(origin, &inv, t_max);
            // Push the farther child first so the nearer one is visited first.
            match (tl, tr) {
                (Some(a), Some(b)) if top + 2 <= stack.len() => {
                    let (near, far) = if a <= b {
                        ((l, a), (r, b))
                    } else {
                        ((r, b), (l, a))
                    };
                    stack[top] = far;
                    stack[top + 1] = near;
                    top += 2;
                }
                (Some(a), _) if top < stack.len() => {
                    stack[top] = (l, a);
                    top += 1;
                }
                (_, Some(b)) if top < stack.len() => {
                    stack[top] = (r, b);
                    top += 1;
                }
                _ => {}
            }
        }
        t_max
    }
}
