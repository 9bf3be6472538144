//! Resource guards: the memory a model will take, estimated from its counts
//! before anything is allocated, against the memory the machine has.
//!
//! The estimate sums the engine's per-node, per-element, per-body and
//! per-collider arrays (their element sizes taken from the types themselves)
//! and a Verlet list of [`PAIRS_PER_SHAPE`] candidate pairs per collider, each
//! with its contact output. It errs on the high side: about 5.5 kB per grain
//! against the 2.1 kB the engine counts on the shipped bed under impact
//! (`Simulation::memory`), the margin being for contact lists denser than a
//! bed's. Its purpose is to
//! refuse a model that cannot fit (ten million grains, a 100 m bin, a
//! nanometre grain) with one line instead of letting the allocator kill the
//! process.
//!
//! The memory available is `DFEM_MEMORY_LIMIT` (bytes) when that variable is
//! set, else the kernel's `MemAvailable` (Linux `/proc/meminfo`); where
//! neither can be read, no limit is applied.

use crate::contact::{ContactPoint, History, Pair, Polygon};
use crate::element::quad4::Quad4;
use crate::element::tri3::Tri3;
use crate::error::InputError;
use crate::math::Vec2;
use crate::model::{Body, Collider};
use std::mem::size_of;

/// Candidate pairs per collider assumed in the Verlet list (a grain in a bed has
/// 2–3 contacts and about 6 neighbours within the skin).
pub const PAIRS_PER_SHAPE: usize = 8;

/// Counts that size a model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ModelCounts {
    /// Nodes.
    pub nodes: usize,
    /// Triangles (each a grain's collider when it is a one-element body).
    pub triangles: usize,
    /// Quads.
    pub quads: usize,
    /// Bodies.
    pub bodies: usize,
}

/// Bytes of a vector's allocation (what [`crate::solver::Simulation::memory`] adds up).
pub(crate) fn bytes<T>(v: &Vec<T>) -> usize {
    v.capacity() * size_of::<T>()
}

/// Estimated bytes of model plus simulation for `c` (saturating; never overflows).
pub fn estimate_bytes(c: ModelCounts) -> u64 {
    let v2 = size_of::<Vec2>() as u64;
    // x0, x, x_next, v, v_next, node force, node damping (7 vectors); mass, inverse mass;
    // node body, node kind, constraint (u32); the node-to-slot map (offset + slots).
    let per_node = 7 * v2 + 2 * 8 + 3 * 4 + 4 + 4 * 4;
    let elements = (c.triangles as u64).saturating_add(c.quads as u64);
    // Element record, its node list and body, inradius, slot forces and viscous forces (4 slots).
    let per_elem = 16 + 4 + 8 + 2 * 4 * v2 + 1;
    let tri = size_of::<Tri3>() as u64;
    let quad = size_of::<Quad4>() as u64 + 4 * v2;
    // A body's record, its node and element lists (a grain: 3 + 1 entries) with their two
    // offsets, its runtime info, damping and acceleration.
    let per_body = size_of::<Body>() as u64 + 4 * 4 + 2 * 4 + 96 + 3 * v2;
    // Colliders: one per triangle grain, about four segments per quad on an outline.
    let shapes = elements;
    let per_shape = size_of::<Collider>() as u64 + size_of::<Polygon>() as u64 + 32
        // Each pair: this build's and the last build's, two contact points, and their
        // history in the chunk stores of this step and the last (it is not in the pair).
        + PAIRS_PER_SHAPE as u64 * (2 * size_of::<Pair>() as u64 + 2 * size_of::<ContactPoint>() as u64 + 4 * size_of::<History>() as u64);
    let n = c.nodes as u64;
    n.saturating_mul(per_node)
        .saturating_add(elements.saturating_mul(per_elem))
        .saturating_add((c.triangles as u64).saturating_mul(tri))
        .saturating_add((c.quads as u64).saturating_mul(quad))
        .saturating_add((c.bodies as u64).saturating_mul(per_body))
        .saturating_add(shapes.saturating_mul(per_shape))
}

/// Bytes the process may still allocate: `DFEM_MEMORY_LIMIT` if set, else
/// `MemAvailable`; `None` when neither is known.
pub fn available_bytes() -> Option<u64> {
    if let Ok(v) = std::env::var("DFEM_MEMORY_LIMIT") {
        if let Ok(b) = v.trim().parse::<f64>() {
            if b.is_finite() && b >= 0.0 {
                return Some(b as u64);
            }
        }
    }
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib.saturating_mul(1024))
}

/// Bytes as GiB (or MiB below one GiB) for messages.
pub fn human(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1024.0 * 1024.0 * 1024.0 { format!("{:.3} GiB", b / 1024f64.powi(3)) } else { format!("{:.1} MiB", b / 1024f64.powi(2)) }
}

/// Refuses `need` bytes for `what` when they exceed the memory available.
pub fn check_memory(what: &str, need: u64) -> Result<(), InputError> {
    match available_bytes() {
        Some(avail) if need > avail => Err(InputError::new(format!(
            "{what}: would need about {} of memory ({need} bytes), but {} ({avail} bytes) is available: make the model smaller",
            human(need),
            human(avail)
        ))),
        _ => Ok(()),
    }
}

/// Refuses a model of counts `c` that cannot fit in memory.
pub fn check_model(c: ModelCounts) -> Result<(), InputError> {
    check_memory(
        &format!("model of {} nodes, {} triangles, {} quads, {} bodies", c.nodes, c.triangles, c.quads, c.bodies),
        estimate_bytes(c),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_estimate_grows_with_the_model_and_saturates() {
        let one = ModelCounts { nodes: 3, triangles: 1, quads: 0, bodies: 1 };
        let many = ModelCounts { nodes: 3_000, triangles: 1_000, quads: 0, bodies: 1_000 };
        assert!(estimate_bytes(many) == 1000 * estimate_bytes(one));
        // A grain takes at least its nodes' coordinates, and at most a few kilobytes.
        assert!(estimate_bytes(one) > 3 * 16 && estimate_bytes(one) < 8192);
        let huge = ModelCounts { nodes: usize::MAX, triangles: usize::MAX, quads: usize::MAX, bodies: usize::MAX };
        assert_eq!(estimate_bytes(huge), u64::MAX);
    }
}
