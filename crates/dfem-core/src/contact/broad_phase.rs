//! Candidate pairs: a uniform cell grid and a Verlet list with a skin.
//!
//! Grains are equal-sized, so one cell size (the largest inflated box) fits all.
//! Each shape goes to the cell of its box centre; two boxes that overlap then
//! lie in the same or adjacent cells. The list holds every pair whose boxes,
//! grown by half the skin, overlap; it stays valid (a superset of the touching
//! pairs) until some node or obstacle has moved more than half the skin since
//! the build (the solver bounds that displacement by the sum over steps of the
//! largest node speed times the step, so no positions need keeping). Boxes are only the first filter: a pair whose polygons an edge
//! normal separates by more than the skin is left out as well (along that axis
//! neither can reach the other in time), which halves the list in a dense bed.
//! The list is kept sorted by (a, b), and the previous build's list is kept so that
//! the contact stage can carry the history of the pairs that survive a rebuild over
//! by a merge.

use rayon::prelude::*;

use super::narrow_phase::{NO_AXIS, separation};
use super::{Aabb, OBSTACLE_BIT, Pair, Polygon};
use crate::math::Vec2;
use crate::obstacle::Obstacle;
use crate::resources::bytes;

/// Shapes per parallel task in the rebuild.
const BUILD_CHUNK: usize = 512;

/// The Verlet list and its grid.
#[derive(Debug, Default)]
pub struct BroadPhase {
    /// Skin distance, m.
    pub skin: f64,
    /// Candidate pairs, sorted by (a, b).
    pub pairs: Vec<Pair>,
    /// The previous build's pairs (the caller merges their history into the new list).
    old: Vec<Pair>,
    /// Each build chunk's candidates, before they become pairs.
    chunks: Vec<Vec<Candidate>>,
    cell_start: Vec<u32>,
    cell_items: Vec<u32>,
    cell_of: Vec<u32>,
    /// Scratch: the next free slot of each cell while it is filled.
    cell_fill: Vec<u32>,
    /// Obstacle positions at the last build, m.
    pub obstacle_at_build: Vec<Vec2>,
    /// Number of builds so far.
    pub builds: u64,
}

/// A candidate pair found by a build chunk: shapes `a < b` (or `OBSTACLE_BIT | obstacle`)
/// and the separating axis found, if any.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    a: u32,
    b: u32,
    axis: u8,
}

/// What a rebuild needs to know about the shapes.
pub struct BuildInput<'a> {
    /// Current contact shapes.
    pub shapes: &'a [Polygon],
    /// Body of each shape (pairs within a body are skipped).
    pub body: &'a [u32],
    /// Obstacles.
    pub obstacles: &'a [Obstacle],
    /// Current time, s.
    pub time: f64,
}

impl BroadPhase {
    /// Bytes held by the list (its pairs, the previous build's, the build's
    /// per-chunk lists) and by the grid.
    pub fn memory(&self) -> (usize, usize) {
        let pairs = bytes(&self.pairs) + bytes(&self.old) + self.chunks.iter().map(bytes).sum::<usize>() + bytes(&self.chunks);
        (pairs, bytes(&self.cell_start) + bytes(&self.cell_items) + bytes(&self.cell_of) + bytes(&self.cell_fill) + bytes(&self.obstacle_at_build))
    }

    /// A broad phase with this skin (m).
    pub fn new(skin: f64) -> Self {
        Self { skin, ..Default::default() }
    }

    /// Whether a displacement of `max_node` (nodes) plus `max_obstacle` (obstacles), m,
    /// since the build may have invalidated the list.
    #[inline]
    pub fn needs_rebuild(&self, max_node: f64, max_obstacle: f64) -> bool {
        self.builds == 0 || max_node + max_obstacle > 0.5 * self.skin
    }

    /// Rebuilds the list from the current shapes.
    pub fn rebuild(&mut self, input: &BuildInput, pool: &rayon::ThreadPool) {
        let half = 0.5 * self.skin;
        let n = input.shapes.len();
        // Grid over the inflated boxes.
        let mut bounds = Aabb::EMPTY;
        let mut extent = 0.0f64;
        for s in input.shapes {
            let b = s.aabb.inflated(half);
            bounds = bounds.merged(&b);
            extent = extent.max(b.max.x - b.min.x).max(b.max.y - b.min.y);
        }
        let (mut nx, mut ny, mut cell) = (1usize, 1usize, 1.0);
        if n > 0 {
            cell = extent.max(1e-12);
            let size = bounds.max - bounds.min;
            // Cap the cell count (a projectile far from the bed would make the grid sparse).
            let limit = (4 * n + 1024) as f64;
            let cells = ((size.x / cell).floor() + 1.0) * ((size.y / cell).floor() + 1.0);
            if cells > limit {
                cell *= (cells / limit).sqrt();
            }
            nx = (size.x / cell).floor() as usize + 1;
            ny = (size.y / cell).floor() as usize + 1;
        }
        let cell_index = |p: Vec2| -> (usize, usize) {
            let i = (((p.x - bounds.min.x) / cell) as usize).min(nx - 1);
            let j = (((p.y - bounds.min.y) / cell) as usize).min(ny - 1);
            (i, j)
        };
        self.cell_start.clear();
        self.cell_start.resize(nx * ny + 1, 0);
        self.cell_of.clear();
        for s in input.shapes {
            let (i, j) = cell_index(0.5 * (s.aabb.min + s.aabb.max));
            let c = j * nx + i;
            self.cell_of.push(c as u32);
            self.cell_start[c + 1] += 1;
        }
        for c in 0..nx * ny {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.cell_items.clear();
        self.cell_items.resize(n, 0);
        self.cell_fill.clear();
        self.cell_fill.extend_from_slice(&self.cell_start[..nx * ny]);
        for (k, &c) in self.cell_of.iter().enumerate() {
            self.cell_items[self.cell_fill[c as usize] as usize] = k as u32;
            self.cell_fill[c as usize] += 1;
        }
        // Candidates per chunk of shapes, in parallel; each chunk's list is sorted.
        let n_chunks = n.div_ceil(BUILD_CHUNK).max(1);
        if self.chunks.len() < n_chunks {
            self.chunks.resize_with(n_chunks, Vec::new);
        }
        let (cell_start, cell_items, cell_of) = (&self.cell_start, &self.cell_items, &self.cell_of);
        pool.install(|| {
            self.chunks[..n_chunks].par_iter_mut().enumerate().for_each(|(ci, out)| {
                out.clear();
                let lo = ci * BUILD_CHUNK;
                let hi = (lo + BUILD_CHUNK).min(n);
                for a in lo..hi {
                    let start = out.len();
                    let ba = input.shapes[a].aabb.inflated(half);
                    let c = cell_of[a] as usize;
                    let (ci, cj) = ((c % nx) as isize, (c / nx) as isize);
                    for dj in -1..=1isize {
                        let j = cj + dj;
                        if j < 0 || j >= ny as isize {
                            continue;
                        }
                        for di in -1..=1isize {
                            let i = ci + di;
                            if i < 0 || i >= nx as isize {
                                continue;
                            }
                            let cc = j as usize * nx + i as usize;
                            for &b in &cell_items[cell_start[cc] as usize..cell_start[cc + 1] as usize] {
                                let b = b as usize;
                                if b > a
                                    && input.body[a] != input.body[b]
                                    && ba.overlaps(&input.shapes[b].aabb.inflated(half))
                                {
                                    // Keep the pair unless an edge normal separates the shapes by more
                                    // than the skin: along that axis neither can reach the other before
                                    // some node has moved half the skin.
                                    let (s, axis) = separation(&input.shapes[a], &input.shapes[b]);
                                    if s <= self.skin {
                                        out.push(Candidate { a: a as u32, b: b as u32, axis: if s > 0.0 { axis } else { NO_AXIS } });
                                    }
                                }
                            }
                        }
                    }
                    out[start..].sort_unstable_by_key(|p| p.b);
                    for (o, obs) in input.obstacles.iter().enumerate() {
                        if obs.near(&input.shapes[a].aabb, self.skin, input.time) {
                            out.push(Candidate { a: a as u32, b: OBSTACLE_BIT | o as u32, axis: NO_AXIS });
                        }
                    }
                }
            });
        });
        // Concatenate; the previous list stays in `old` for the history's merge (see
        // [`BroadPhase::lists_mut`]).
        std::mem::swap(&mut self.pairs, &mut self.old);
        self.pairs.clear();
        for c in &self.chunks[..n_chunks] {
            self.pairs.extend(c.iter().map(|c| Pair { a: c.a, b: c.b, axis: c.axis, ..Default::default() }));
        }
        self.obstacle_at_build.clear();
        self.obstacle_at_build.extend(input.obstacles.iter().map(|o| o.position(input.time)));
        self.builds += 1;
    }

    /// The list before the last build and the list now, both sorted by (a, b): the caller
    /// carries the history of the pairs that survive the build over (a new pair's
    /// `n_hist` is 0).
    pub fn lists_mut(&mut self) -> (&[Pair], &mut [Pair]) {
        (&self.old, &mut self.pairs)
    }

    /// Number of friction history entries held by the pairs of the list (the
    /// points of every pair). A rebuild keeps every overlapping pair, so only
    /// separated pairs, whose history is empty, drop out of it.
    pub fn total_history(&self) -> usize {
        self.pairs.iter().map(|p| p.n_hist as usize).sum()
    }
}
