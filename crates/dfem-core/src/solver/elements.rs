//! Phases 1 and 2 of a step: the element forces, one block per element in the
//! model's slot order (parallel over chunks of elements, triangles and quads through
//! one loop), and their gather onto the nodes.

use rayon::prelude::*;

use super::{ELEM_CHUNK, NODE_CHUNK, Simulation};
use crate::element::{ElasticConstants, Element, ElementLaw, ElementOptions};
use crate::error::Failure;
use crate::math::Vec2;

/// Strain and hourglass energy (J) of one chunk of elements, and its first failure.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct ElemSum {
    strain: f64,
    hourglass: f64,
    failure: Option<Failure>,
}

/// The element stage's buffers.
pub(super) struct ElementStage {
    /// Whether each element is deformable (a rigid body's elements have no forces).
    pub(super) deformable: Vec<bool>,
    /// Each element's force on each of its nodes, in the model's slot order, N.
    pub(super) slot_force: Vec<Vec2>,
    /// The bulk-viscous part of them, N (for the ledger).
    pub(super) slot_visc: Vec<Vec2>,
    /// The quads' hourglass-damping forces, 4 per quad, N (for the ledger).
    pub(super) quad_hg_visc: Vec<Vec2>,
    /// Per chunk of triangles and of quads, their energies and first failure.
    pub(super) tri_sums: Vec<ElemSum>,
    pub(super) quad_sums: Vec<ElemSum>,
}

impl ElementStage {
    /// Buffers for `nt` triangles and `nq` quads with `n_slots` force slots; `deformable`
    /// says which elements have forces.
    pub(super) fn new(deformable: Vec<bool>, n_slots: usize, nt: usize, nq: usize) -> Self {
        Self {
            deformable,
            slot_force: vec![Vec2::zeros(); n_slots],
            slot_visc: vec![Vec2::zeros(); n_slots],
            quad_hg_visc: vec![Vec2::zeros(); 4 * nq],
            tri_sums: vec![ElemSum::default(); nt.div_ceil(ELEM_CHUNK)],
            quad_sums: vec![ElemSum::default(); nq.div_ceil(ELEM_CHUNK)],
        }
    }
}

/// The forces of one chunk of elements of `N` nodes (the first of them element `first`
/// of the model) into their slots `fs`, bulk-viscous parts `vs` and, for quads,
/// hourglass-damping parts `hs`; energies and the first failure into `sum`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn element_chunk<E: Element<N>, const N: usize>(
    elements: &[E],
    first: usize,
    deformable: &[bool],
    (x, v): (&[Vec2], &[Vec2]),
    constants: &[ElasticConstants],
    opts: &ElementOptions,
    (fs, vs, mut hs): (&mut [Vec2], &mut [Vec2], Option<&mut [Vec2]>),
    sum: &mut ElemSum,
) {
    *sum = ElemSum::default();
    for k in 0..fs.len() / N {
        if !deformable[first + k] {
            continue;
        }
        let el = &elements[k];
        let nodes = el.nodes();
        let xe = nodes.map(|n| x[n as usize]);
        let ve = nodes.map(|n| v[n as usize]);
        match el.forces(&xe, &ve, &constants[el.material() as usize], opts, first + k) {
            Ok(f) => {
                fs[N * k..N * k + N].copy_from_slice(&f.force);
                if opts.bulk_viscosity {
                    vs[N * k..N * k + N].copy_from_slice(&f.viscous);
                }
                if let Some(hs) = hs.as_deref_mut() {
                    hs[N * k..N * k + N].copy_from_slice(&f.hourglass_viscous);
                }
                sum.strain += f.strain_energy;
                sum.hourglass += f.hourglass_energy;
            }
            Err(fail) => {
                sum.failure = sum.failure.or(Some(fail));
            }
        }
    }
}

/// Stress and strain of element `el` at positions `x` (see [`Element::stress_strain`]).
fn stress_strain<E: Element<N>, const N: usize>(el: &E, x: &[Vec2], c: &[ElasticConstants], law: ElementLaw) -> ([f64; 4], [f64; 4]) {
    el.stress_strain(&el.nodes().map(|n| x[n as usize]), &c[el.material() as usize], law)
}

impl Simulation {
    /// Phase 1: every deformable element's forces into its slots. Returns the strain and
    /// hourglass energies, J, or the first failure in element order.
    pub(super) fn element_pass(&mut self) -> Result<(f64, f64), Failure> {
        let m = &self.model;
        let e = &self.config.effects;
        let opts = ElementOptions {
            law: self.config.element_law,
            bulk_linear: self.config.bulk_viscosity_linear,
            bulk_quadratic: self.config.bulk_viscosity_quadratic,
            bulk_viscosity: e.bulk_viscosity,
            hourglass: e.hourglass,
            min_jacobian: self.config.min_jacobian,
        };
        let xv = (&self.x[..], &self.v[..]);
        let nt = m.tris.len();
        let st = &mut self.elements;
        let deformable = &st.deformable;
        let (tri_f, quad_f) = st.slot_force.split_at_mut(3 * nt);
        let (tri_v, quad_v) = st.slot_visc.split_at_mut(3 * nt);
        let quad_h = &mut st.quad_hg_visc;
        let hourglass_damping = e.hourglass && self.config.hourglass_damping > 0.0;
        let (tri_sums, quad_sums) = (&mut st.tri_sums, &mut st.quad_sums);
        let c = &m.constants;
        self.pool.install(|| {
            tri_f.par_chunks_mut(3 * ELEM_CHUNK).zip(tri_v.par_chunks_mut(3 * ELEM_CHUNK)).zip(tri_sums.par_iter_mut()).enumerate().for_each(
                |(ci, ((fs, vs), sum))| {
                    let first = ci * ELEM_CHUNK;
                    element_chunk(&m.tris[first..], first, deformable, xv, c, &opts, (fs, vs, None), sum);
                },
            );
            quad_f
                .par_chunks_mut(4 * ELEM_CHUNK)
                .zip(quad_v.par_chunks_mut(4 * ELEM_CHUNK))
                .zip(quad_h.par_chunks_mut(4 * ELEM_CHUNK))
                .zip(quad_sums.par_iter_mut())
                .enumerate()
                .for_each(|(ci, (((fs, vs), hs), sum))| {
                    let first = ci * ELEM_CHUNK;
                    element_chunk(&m.quads[first..], nt + first, deformable, xv, c, &opts, (fs, vs, hourglass_damping.then_some(hs)), sum);
                });
        });
        let (mut strain, mut hourglass) = (0.0, 0.0);
        for s in self.elements.tri_sums.iter().chain(self.elements.quad_sums.iter()) {
            if let Some(f) = s.failure {
                return Err(f);
            }
            strain += s.strain;
            hourglass += s.hourglass;
        }
        Ok((strain, hourglass))
    }

    /// Phase 2: each node's force, the sum of its element slots (in a fixed order).
    pub(super) fn gather(&mut self) {
        let m = &self.model;
        let slots = &self.elements.slot_force;
        self.pool.install(|| {
            self.node_force.par_chunks_mut(NODE_CHUNK).enumerate().for_each(|(ci, fs)| {
                for (k, f) in fs.iter_mut().enumerate() {
                    let i = ci * NODE_CHUNK + k;
                    let (lo, hi) = (m.node_slot_offsets[i] as usize, m.node_slot_offsets[i + 1] as usize);
                    let mut s = Vec2::zeros();
                    for &slot in &m.node_slots[lo..hi] {
                        s += slots[slot as usize];
                    }
                    *f = s;
                }
            });
        });
    }

    /// Cauchy stress and Euler–Almansi strain per element, global frame,
    /// `[xx, yy, xy, zz]` (Pa; tensor components), computed on demand from the
    /// current positions (elastic part; rigid bodies report zero).
    pub fn element_stress_strain(&self) -> Vec<([f64; 4], [f64; 4])> {
        let m = &self.model;
        let nt = m.tris.len();
        let (x, c, law) = (&self.x[..], &m.constants[..], self.config.element_law);
        (0..m.n_elements())
            .map(|e| {
                if !self.elements.deformable[e] {
                    return ([0.0; 4], [0.0; 4]);
                }
                if e < nt { stress_strain(&m.tris[e], x, c, law) } else { stress_strain(&m.quads[e - nt], x, c, law) }
            })
            .collect()
    }
}
