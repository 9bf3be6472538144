//! Contact between bodies, and between bodies and rigid obstacles, through
//! their outer boundaries: colliders ([`Polygon`]: a one-element body's own
//! triangle or quad, or one boundary segment of a multi-element body),
//! geometry ([`narrow_phase`], [`parry_manifold`]), candidate pairs
//! ([`broad_phase`]) and the force law ([`law`], [`damping`]).
//!
//! Conventions: a manifold between shapes A and B has a unit normal pointing
//! from B to A; the force on A is `+F`, on B `-F`. Each point is a node of one
//! shape inside the other (node to face): it carries where it lies on each
//! shape's boundary (a vertex, or two vertices and a weight), so the force is
//! spread to the nodes by the face's shape functions, and a key naming the
//! vertex that makes the contact (its owner, A or B, and its local index) on
//! which the friction history is matched from step to step.

pub mod broad_phase;
pub mod circle;
pub mod damping;
pub mod law;
pub mod narrow_phase;
pub mod parry_manifold;
pub(crate) mod pipeline;

use crate::math::Vec2;

/// Most vertices of a contact shape (triangles, quads, box obstacles).
pub const MAX_VERTICES: usize = 4;
/// Most points in one manifold (node to face: the nodes of either shape inside the other).
pub const MAX_POINTS: usize = 4;
/// Bit of [`Pair::b`] marking an obstacle instead of an element.
pub const OBSTACLE_BIT: u32 = 1 << 31;

/// Axis-aligned bounding box, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Lower-left corner.
    pub min: Vec2,
    /// Upper-right corner.
    pub max: Vec2,
}

impl Aabb {
    /// The empty box.
    pub const EMPTY: Aabb = Aabb { min: Vec2::new(f64::INFINITY, f64::INFINITY), max: Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY) };

    /// Whether the two boxes overlap (touching counts).
    #[inline]
    pub fn overlaps(&self, o: &Aabb) -> bool {
        self.min.x <= o.max.x && o.min.x <= self.max.x && self.min.y <= o.max.y && o.min.y <= self.max.y
    }

    /// The box grown by `d` on every side.
    #[inline]
    pub fn inflated(&self, d: f64) -> Aabb {
        Aabb { min: self.min - Vec2::new(d, d), max: self.max + Vec2::new(d, d) }
    }

    /// Smallest box holding both.
    #[inline]
    pub fn merged(&self, o: &Aabb) -> Aabb {
        Aabb { min: self.min.inf(&o.min), max: self.max.sup(&o.max) }
    }
}

/// A collider: a convex polygon with at most [`MAX_VERTICES`] counter-clockwise
/// vertices and its outward unit edge normals (edge `i` runs from vertex `i` to
/// `i + 1`), or (`n == 2`) one segment of a multi-element body's boundary, or
/// (`n == 1`) a disk grain's circle: centre `v[0]`, radius `radius`.
///
/// A segment runs from `v[0]` to `v[1]` with the body on its left; `v[2]` is the
/// start of the previous boundary segment and `v[3]` the end of the next, so a
/// segment knows the lines of its two neighbours (`normal[1]`, `normal[2]`) and
/// can tell which of them is nearer to a point inside the body. A segment owns
/// its start node: that node makes the body's contacts, so each boundary node
/// makes one, never two.
#[derive(Clone, Copy, Debug)]
pub struct Polygon {
    /// Number of vertices (3 or 4; 2 for a boundary segment).
    pub n: usize,
    /// Vertices, m (segments: start, end, previous start, next end).
    pub v: [Vec2; MAX_VERTICES],
    /// Outward unit normals of the edges (segments: its own, the previous, the next).
    pub normal: [Vec2; MAX_VERTICES],
    /// Bounding box (of the segment alone for segments).
    pub aabb: Aabb,
    /// Global node index of each vertex (`u32::MAX` for obstacles; a circle: its triangle's).
    pub nodes: [u32; MAX_VERTICES],
    /// Radius of a circle, m (0 otherwise).
    pub radius: f64,
}

impl Default for Polygon {
    fn default() -> Self {
        Self { n: 0, v: [Vec2::zeros(); MAX_VERTICES], normal: [Vec2::zeros(); MAX_VERTICES], aabb: Aabb::EMPTY, nodes: [u32::MAX; MAX_VERTICES], radius: 0.0 }
    }
}

impl Polygon {
    /// The polygon through `v` (counter-clockwise, convex, 3 or 4 vertices).
    #[inline]
    pub fn new(v: &[Vec2]) -> Self {
        let mut p = Polygon::default();
        p.set_vertices(v);
        p
    }

    /// Makes this the polygon through `v` (as [`Polygon::new`], in place: the step's
    /// shapes are updated without a copy). Only the first `v.len()` vertices and normals
    /// are written: a collider keeps its vertex count, so the rest stay as built.
    #[inline]
    pub fn set_vertices(&mut self, v: &[Vec2]) {
        let n = v.len();
        let mut aabb = Aabb::EMPTY;
        for (i, &x) in v.iter().enumerate() {
            self.v[i] = x;
            aabb.min = aabb.min.inf(&x);
            aabb.max = aabb.max.sup(&x);
        }
        for i in 0..n {
            let e = self.v[if i + 1 == n { 0 } else { i + 1 }] - self.v[i];
            let inv = 1.0 / e.norm();
            self.normal[i] = Vec2::new(e.y * inv, -e.x * inv);
        }
        (self.n, self.aabb) = (n, aabb);
    }

    /// The boundary segment from `start` to `end` (body on the left), between the
    /// previous segment from `prev` to `start` and the next from `end` to `next`.
    #[inline]
    pub fn segment(start: Vec2, end: Vec2, prev: Vec2, next: Vec2) -> Self {
        let out = |a: Vec2, b: Vec2| {
            let e = b - a;
            let inv = 1.0 / e.norm();
            Vec2::new(e.y * inv, -e.x * inv)
        };
        Polygon {
            n: 2,
            v: [start, end, prev, next],
            normal: [out(start, end), out(prev, start), out(end, next), Vec2::zeros()],
            aabb: Aabb { min: start.inf(&end), max: start.sup(&end) },
            nodes: [u32::MAX; MAX_VERTICES],
            radius: 0.0,
        }
    }

    /// The circle of centre `centre` and radius `radius` (m).
    #[inline]
    pub fn circle(centre: Vec2, radius: f64) -> Self {
        let mut v = [Vec2::zeros(); MAX_VERTICES];
        v[0] = centre;
        let r = Vec2::new(radius, radius);
        Polygon { n: 1, v, aabb: Aabb { min: centre - r, max: centre + r }, radius, ..Default::default() }
    }

    /// Whether this is a circle.
    #[inline(always)]
    pub fn is_circle(&self) -> bool {
        self.n == 1
    }

    /// Whether this is a boundary segment.
    #[inline(always)]
    pub fn is_segment(&self) -> bool {
        self.n == 2
    }

    /// Number of faces whose outward normal bounds the shape (1 for a segment).
    #[inline(always)]
    pub fn faces(&self) -> usize {
        if self.n == 2 { 1 } else { self.n }
    }
}

/// Where a contact point lies on a shape's boundary: between local vertices
/// `i` and `j` at weight `t` (the point is `(1 - t) v_i + t v_j`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EdgeWeights {
    /// First local vertex.
    pub i: u8,
    /// Second local vertex (equal to `i` at a vertex).
    pub j: u8,
    /// Weight of `j`, in [0, 1] (beyond it only for the separating-axis point of `narrow_phase`).
    pub t: f64,
}

/// One point of a contact manifold.
#[derive(Clone, Copy, Debug, Default)]
pub struct ManifoldPoint {
    /// Unit normal from B to A.
    pub normal: Vec2,
    /// Overlap along the normal, m (> 0).
    pub depth: f64,
    /// Location on A's boundary.
    pub on_a: EdgeWeights,
    /// Location on B's boundary.
    pub on_b: EdgeWeights,
    /// The vertex that makes this contact: `owner << 3 | local index`, owner 0 = A, 1 = B.
    pub key: u8,
    /// Factor on the pair's penalty at this point (1 but for a clip end, see `narrow_phase`).
    pub stiffness: f64,
}

/// Up to [`MAX_POINTS`] points between two shapes. Built once per candidate pair
/// and step, so it is not zero-filled: only the points pushed are ever read.
#[derive(Clone, Copy, Debug)]
pub struct Manifold {
    len: usize,
    points: [std::mem::MaybeUninit<ManifoldPoint>; MAX_POINTS],
}

impl Default for Manifold {
    fn default() -> Self {
        Self::new()
    }
}

impl Manifold {
    /// The empty manifold.
    #[inline(always)]
    pub const fn new() -> Self {
        Self { len: 0, points: [std::mem::MaybeUninit::uninit(); MAX_POINTS] }
    }

    /// Appends a point (ignored when full).
    #[inline(always)]
    pub fn push(&mut self, p: ManifoldPoint) {
        if self.len < MAX_POINTS {
            self.points[self.len].write(p);
            self.len += 1;
        }
    }

    /// Number of points.
    #[inline(always)]
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there is no point.
    #[inline(always)]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The points in use.
    #[inline(always)]
    pub fn as_slice(&self) -> &[ManifoldPoint] {
        // SAFETY: the first `len` points were written by `push` (the only way `len` grows).
        unsafe { std::slice::from_raw_parts(self.points.as_ptr() as *const ManifoldPoint, self.len) }
    }
}

/// History of one contact point: the tangential spring elongation `xi`, and the
/// overlap and its last change (for [`law::crossing_scale`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct History {
    /// The vertex key of the contact (see [`ManifoldPoint::key`]).
    pub key: u8,
    /// Tangential spring elongation, m (in the current tangent plane).
    pub xi: Vec2,
    /// Overlap at the last step, m (NaN: unknown, from a state before version 7).
    pub depth: f64,
    /// Its change over the step before, m.
    pub rate: f64,
}

/// A candidate pair of the Verlet list. Shapes are named by their index in the model's
/// contact-element list. The history of its points lives in the contact stage's store
/// of the pair's chunk (`hist` entries from `hist_at`), where the narrow phase wrote it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pair {
    /// Contact shape A (the smaller index of a shape pair).
    pub a: u32,
    /// Contact shape B, or `OBSTACLE_BIT | obstacle index`.
    pub b: u32,
    /// Where its history entries start in its chunk's store.
    pub hist_at: u32,
    /// Number of history entries in use.
    pub n_hist: u8,
    /// Last separating axis found (a speed-up only; see `narrow_phase`).
    pub axis: u8,
}

/// A pair and the history of its points, as a checkpoint stores it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SavedPair {
    /// Contact shape A.
    pub a: u32,
    /// Contact shape B, or `OBSTACLE_BIT | obstacle index`.
    pub b: u32,
    /// Number of history entries in use.
    pub n_hist: u8,
    /// History entries.
    pub hist: [History; MAX_POINTS],
}

impl Pair {
    /// Whether B is an obstacle.
    #[inline]
    pub fn with_obstacle(&self) -> bool {
        self.b & OBSTACLE_BIT != 0
    }
}

/// A node set and weights through which a point force reaches a body.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NodeWeights {
    /// Global node indices (`u32::MAX` when unused, e.g. on an obstacle).
    pub nodes: [u32; 2],
    /// Weights, summing to 1.
    pub w: [f64; 2],
}

/// An active contact point after the force law: everything the force scatter,
/// the energy ledger and the output need.
///
/// The elastic and friction force `F` acts on A through `on_a` and `-F` on B through
/// `on_b`; the dashpot's normal force acts on the two bodies as a whole (spread over
/// their nodes as a rigid motion, see `contact::damping`). On the side
/// whose weights span a face (two nodes), a couple `+couple n` on its first node and
/// `-couple n` on its second moves the tangential force's line of action onto the
/// node of the other side, so the pair exerts no net torque: friction conserves
/// angular momentum exactly (the normal force needs no couple: spread by the face's
/// shape functions it is the exact gradient of the overlap energy).
#[derive(Clone, Copy, Debug, Default)]
pub struct ContactPoint {
    /// Element A (for a boundary segment, the element that owns it).
    pub a: u32,
    /// Element B or `OBSTACLE_BIT | obstacle`.
    pub b: u32,
    /// Arm of the normal about A's centre of mass, `(p_a - c_a) x n`, m: the dashpot's
    /// normal force `f` acts at the point on A, so its torque on A is `f arm_a`.
    pub arm_a: f64,
    /// The same for B about its centre, at the point on B (zero for an obstacle), m.
    pub arm_b: f64,
    /// Nodes of A carrying the force.
    pub on_a: NodeWeights,
    /// Nodes of B carrying the opposite force (unused for obstacles).
    pub on_b: NodeWeights,
    /// Unit normal from B to A.
    pub normal: Vec2,
    /// Overlap, m.
    pub depth: f64,
    /// Elastic part of the normal force, N: `k_n d` times `elastic_scale`.
    pub fn_elastic: f64,
    /// The factor on `k_n d` in a step where the overlap crosses zero (`law::crossing_scale`).
    pub elastic_scale: f32,
    /// Total normal force (elastic + damping, clamped >= 0), N.
    pub fn_total: f64,
    /// Normal force of the local dashpot on A's contact nodes, N (its opposite acts on
    /// A's rigid motion, so it is internal to each body; see `contact::damping`).
    pub fn_local: f64,
    /// Tangential (friction) force on A, N.
    pub ft: Vec2,
    /// Normal force of the torque-free couple on the face side, N (see the type's docs).
    pub couple: f64,
    /// Whether the couple acts on A's face (else on B's).
    pub couple_on_a: bool,
    /// Energy of the tangential spring `|f_t|^2 / (2 k_t)` after this step's update, J.
    pub spring_energy: f64,
}

impl ContactPoint {
    /// Total force on A, N.
    #[inline]
    pub fn force(&self) -> Vec2 {
        self.fn_total * self.normal + self.ft
    }

    /// The contact point (midway between the two surfaces) for node positions `x`, m.
    pub fn point(&self, x: &[Vec2]) -> Vec2 {
        let mut p = Vec2::zeros();
        for k in 0..2 {
            if self.on_a.w[k] != 0.0 {
                p += self.on_a.w[k] * x[self.on_a.nodes[k] as usize];
            }
        }
        p + 0.5 * self.depth * self.normal
    }

    /// Energy of the normal spring `k_n d^2 / 2 = f_elastic d / (2 elastic_scale)`, J.
    #[inline]
    pub fn normal_energy(&self) -> f64 {
        0.5 * self.fn_elastic * self.depth / self.elastic_scale as f64
    }

    /// Normal force of the dashpot on A, N (on the bodies as a whole).
    #[inline]
    pub fn damping_force(&self) -> f64 {
        self.fn_total - self.fn_elastic
    }
}
