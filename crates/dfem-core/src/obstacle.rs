//! Rigid obstacles: the bin (floor and walls) and moving plates, with a
//! prescribed velocity schedule. They meet elements through the same contact
//! law as bodies do, and report the force the bodies exert on them.

use crate::contact::{Aabb, MAX_VERTICES, Polygon};
use crate::error::InputError;
use crate::load::Schedule;
use crate::material::Interaction;
use crate::math::{Vec2, polygon_area};

/// Geometry of an obstacle, in its own frame (translated by its position).
#[derive(Clone, Debug, PartialEq)]
pub enum ObstacleShape {
    /// The region `(x - position) . normal >= 0` is free; the rest is solid.
    HalfPlane {
        /// Unit normal pointing into the free region.
        normal: Vec2,
    },
    /// A convex polygon (3 or 4 vertices, counter-clockwise) that is solid.
    Polygon {
        /// Vertices relative to the position, m.
        vertices: Vec<Vec2>,
    },
}

/// A rigid obstacle moving with a prescribed velocity.
#[derive(Clone, Debug, PartialEq)]
pub struct Obstacle {
    /// Name used in reports (`floor`, `left_wall`, `plate`…).
    pub name: String,
    /// Geometry.
    pub shape: ObstacleShape,
    /// Position at t = 0, m.
    pub origin: Vec2,
    /// Velocity as a function of time, m/s.
    pub velocity: Schedule,
    /// Contact properties with every material (default: the table's obstacle row).
    pub interaction: Option<Interaction>,
}

impl Obstacle {
    /// A fixed half-plane through `point` with free side along `normal` (normalised here).
    pub fn half_plane(name: &str, point: Vec2, normal: Vec2) -> Result<Self, InputError> {
        let l = normal.norm();
        if !(l.is_finite() && l > 0.0 && point.x.is_finite() && point.y.is_finite()) {
            return Err(InputError::new(format!("obstacle '{name}': point and normal must be finite, normal non-zero")));
        }
        Ok(Self {
            name: name.into(),
            shape: ObstacleShape::HalfPlane { normal: normal / l },
            origin: point,
            velocity: Schedule::constant(Vec2::zeros()),
            interaction: None,
        })
    }

    /// A convex polygon obstacle with vertices `vertices` (absolute, at t = 0).
    pub fn polygon(name: &str, vertices: &[Vec2]) -> Result<Self, InputError> {
        if vertices.len() < 3 || vertices.len() > MAX_VERTICES {
            return Err(InputError::new(format!(
                "obstacle '{name}': has {} vertices, must have 3 or 4",
                vertices.len()
            )));
        }
        if vertices.iter().any(|v| !(v.x.is_finite() && v.y.is_finite())) {
            return Err(InputError::new(format!("obstacle '{name}': vertices must be finite")));
        }
        let n = vertices.len();
        for i in 0..n {
            let (a, b, c) = (vertices[i], vertices[(i + 1) % n], vertices[(i + 2) % n]);
            if crate::math::cross(b - a, c - b) <= 0.0 {
                return Err(InputError::new(format!(
                    "obstacle '{name}': vertices must be convex and counter-clockwise (corner {} is not)",
                    (i + 1) % n
                )));
            }
        }
        debug_assert!(polygon_area(vertices) > 0.0);
        let origin = vertices[0];
        Ok(Self {
            name: name.into(),
            shape: ObstacleShape::Polygon { vertices: vertices.iter().map(|v| v - origin).collect() },
            origin,
            velocity: Schedule::constant(Vec2::zeros()),
            interaction: None,
        })
    }

    /// An axis-aligned box from `min` to `max` (m).
    pub fn rectangle(name: &str, min: Vec2, max: Vec2) -> Result<Self, InputError> {
        if !(max.x > min.x && max.y > min.y) {
            return Err(InputError::new(format!("obstacle '{name}': box max must exceed min in x and y")));
        }
        Self::polygon(name, &[min, Vec2::new(max.x, min.y), max, Vec2::new(min.x, max.y)])
    }

    /// Position at time `t`, m.
    pub fn position(&self, t: f64) -> Vec2 {
        self.origin + self.velocity.integral(t)
    }

    /// The solid polygon at time `t` (polygon obstacles only).
    pub fn polygon_at(&self, t: f64) -> Option<Polygon> {
        match &self.shape {
            ObstacleShape::Polygon { vertices } => {
                let p = self.position(t);
                let mut v = [Vec2::zeros(); MAX_VERTICES];
                for (k, x) in vertices.iter().enumerate() {
                    v[k] = x + p;
                }
                Some(Polygon::new(&v[..vertices.len()]))
            }
            ObstacleShape::HalfPlane { .. } => None,
        }
    }

    /// Whether a box comes within `gap` (m) of the obstacle at time `t`.
    pub fn near(&self, b: &Aabb, gap: f64, t: f64) -> bool {
        match &self.shape {
            ObstacleShape::HalfPlane { normal } => {
                let o = self.position(t);
                let c = [b.min, b.max, Vec2::new(b.min.x, b.max.y), Vec2::new(b.max.x, b.min.y)];
                c.iter().map(|x| (x - o).dot(normal)).fold(f64::INFINITY, f64::min) < gap
            }
            ObstacleShape::Polygon { .. } => self.polygon_at(t).map(|p| p.aabb.inflated(gap).overlaps(b)).unwrap_or(false),
        }
    }
}
