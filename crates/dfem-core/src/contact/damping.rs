//! The normal dashpot of one contact manifold.
//!
//! **Sizing.** Over a contact's duration the force moves the bodies, not one
//! node: the dashpot is sized on the effective mass of the manifold's points as
//! rigid bodies see it. For points `p, q` the Delassus matrix is
//!
//! `W_pq = sum over both bodies of (n_p . n_q) / M + (r_p x n_p)(r_q x n_q) / I`
//!
//! (`r`: the point from the body's centre of mass, `M`, `I`: its mass and polar
//! inertia; obstacles add nothing). With every point on the same spring `k_n`,
//! the normal motions decouple in the eigenvectors `q_i` of `W` (eigenvalues
//! `lambda_i`, modal masses `1 / lambda_i`), and the dashpot
//! `C = sum_i 2 zeta sqrt(k_n / lambda_i) q_i q_i^T` gives each mode the damping
//! ratio `zeta` that the target restitution asks for (closed form in `law`).
//! One point: `c = 2 zeta sqrt(k_n m_eff)`, `1/m_eff = 1/M + (r x n)^2 / I` per
//! body, so a vertex impact rebounds as the set restitution says. Two points
//! (face on face) are solved exactly (2x2); three or more use the diagonal.
//!
//! **Where it acts.** The dashpot damps the bodies' relative normal velocity at
//! the point from their rigid motion (centre velocity and spin; mass-weighted
//! for a deformable body), and its force acts on each body as a whole: spread
//! over its nodes as the rigid motion it would give (`m_n (F / M + tau / J
//! perp(r_n))`, `J = sum m_n |r_n|^2`), with the force and torque a point force
//! would have. For a one-element grain that is close to a force at its vertex;
//! for the 32-quad disk it is what makes its rebound the set one: on a 13 g
//! boundary node, a dashpot sized on the 0.5 kg disk either freezes the node
//! (the impact then stored in the disk's elasticity and returned: e = 0.62 for
//! a set 0.5) or, explicitly, throws it. Its power is exactly `F . v_rigid` at
//! the point, so it only dissipates, and no light node has to carry it.
//!
//! **The nodes' own motion.** Acting on the bodies alone, the dashpot leaves the
//! contact nodes' ringing against each other undamped (a column of grains rang at
//! 1 mm/s rms; the disk's boundary nodes fed its hourglass modes). A second,
//! local dashpot `2 zeta_local sqrt(k_n m_node)` (`1/m_node` the lumped inverse
//! masses through the shape functions, deformable sides only) damps what the
//! nodes' approach adds to the bodies': it pushes the contact nodes and pulls
//! the bodies' rigid motion back by as much, so it changes neither body's
//! momentum, spin nor rebound, and its power is `-c u^2` (`u` that extra
//! approach). It is a numerical damper, like the hourglass one: `zeta_local`
//! (`Config::local_damping`, 0.05) is small because it acts on modes near the
//! stability limit, where a lagged dashpot of a quarter of the contact's own
//! ratio already kept a grain rocking on a sliver; the stable step carries its
//! factor `sqrt(1 + zeta^2) - zeta`.
//!
//! **Integration.** The damped velocity is the last half step's, as in most
//! explicit codes: it needs no differencing of old velocities (an extrapolation
//! from the two last half steps amplifies the highest modes: a column of grains
//! then rang at 0.5 mm/s rms instead of settling). Its half-step delay lowers
//! the rebound to first order in `dt` (e = 0.2 gave 0.176 at 10 steps per
//! contact); each mode's dashpot is corrected for it, `c (1 - 0.4 zeta omega dt)`
//! with `omega` the mode's contact frequency. The 0.4 is fitted on the discrete
//! one-point contact over the phase of first touch within a step: with it
//! e = 0.2 / 0.5 / 0.9 come within 1.5 % at 10 steps per contact and converge
//! as the step falls. With `y` the largest fraction of a point's relative
//! normal velocity that one step of the forces removes together (`dt W f / v`),
//! the forces are applied as they are while `y <= 1/2` and capped smoothly
//! above, `y -> 1/2 + (1 - exp(-2 (y - 1/2))) / 2 < 1`: the dashpot cannot
//! reverse the approach it damps.
//!
//! **Onset.** Unlike the spring's, the dashpot's force jumps at first touch: a
//! point whose contact began `tau = depth / |v| < dt` ago gets `1/2 + tau/dt`
//! of the step's impulse (the part of the step it was in contact, plus the half
//! step before this sample that no sample covered): without it the rebound
//! depends, to first order in `dt`, on where in a step the touch falls.

use super::MAX_POINTS;

/// The delay correction of the dashpot (see the module docs), fitted.
const LAG: f64 = 0.4;

/// What the dashpot needs of a manifold's points.
#[derive(Clone, Copy, Debug, Default)]
pub struct ManifoldMobility {
    /// Number of points.
    pub n: usize,
    /// Body-level Delassus matrix `W` (1/kg), see the module docs.
    pub w: [[f64; MAX_POINTS]; MAX_POINTS],
}

/// Force of the local dashpot on A (N): `-2 zeta sqrt(k_n m) u` for the nodes' own
/// approach `u` (m/s) and their inverse mass `inv_m` (1/kg), with the delay correction
/// and capped like the bodies' dashpot (see the module docs).
#[inline(always)]
pub fn local_damping(u: f64, inv_m: f64, zeta: f64, kn: f64, dt: f64) -> f64 {
    let c = point_dashpot(inv_m, zeta, kn, dt);
    let y = c * dt * inv_m;
    let f = -c * u;
    if y > 0.5 { f * capped(y) / y } else { f }
}

/// The diagonal dashpot of a point of mobility `w` (1/kg, its `W_pp`), N s/m, with the
/// delay correction (see the module docs).
#[inline(always)]
pub fn point_dashpot(w: f64, zeta: f64, kn: f64, dt: f64) -> f64 {
    // 2 zeta sqrt(k/w) (1 - LAG zeta sqrt(k w) dt), with sqrt(k/w) sqrt(k w) = k: one root.
    if w > 0.0 { (2.0 * zeta * ((kn / w).sqrt() - LAG * zeta * kn * dt)).max(0.0) } else { 0.0 }
}

/// Normal damping forces on A (N, along the normal from B to A) at the points of
/// a manifold with overlaps `depth` (m), normal velocities `v` of A relative to B
/// at the last half step (m/s, positive when separating), elastic normal forces
/// `spring` (N), damping ratio `zeta`, penalty `kn` (N/m) and step `dt` (s).
pub fn manifold_damping(m: &ManifoldMobility, depth: &[f64; MAX_POINTS], v: &[f64; MAX_POINTS], zeta: f64, kn: f64, dt: f64) -> [f64; MAX_POINTS] {
    let mut f = [0.0; MAX_POINTS];
    if zeta <= 0.0 || m.n == 0 {
        return f;
    }
    // Dashpot of a mode of mobility `l` (1/kg), corrected for the half-step delay.
    let dashpot = |l: f64| point_dashpot(l, zeta, kn, dt);
    let vd = *v;
    if m.n == 1 {
        if m.w[0][0] > 0.0 {
            f[0] = -dashpot(m.w[0][0]) * vd[0];
        }
    } else if m.n == 2 {
        let (a, b, d) = (m.w[0][0], m.w[0][1], m.w[1][1]);
        let mid = 0.5 * (a + d);
        let disc = (0.25 * (a - d) * (a - d) + b * b).sqrt();
        let l1 = mid + disc;
        let l2 = mid - disc;
        // Unit eigenvector of l1; the other is its perpendicular.
        let (mut qx, mut qy) = if b.abs() > 1e-14 * l1 { (l1 - d, b) } else if a >= d { (1.0, 0.0) } else { (0.0, 1.0) };
        let norm = (qx * qx + qy * qy).sqrt();
        qx /= norm;
        qy /= norm;
        for (l, (ex, ey)) in [(l1, (qx, qy)), (l2, (-qy, qx))] {
            // A mode of (numerically) zero mobility cannot move: nothing to damp.
            if l > 1e-12 * l1 {
                let c = dashpot(l);
                let u = ex * vd[0] + ey * vd[1];
                f[0] -= c * u * ex;
                f[1] -= c * u * ey;
            }
        }
    } else {
        for p in 0..m.n {
            if m.w[p][p] > 0.0 {
                f[p] = -dashpot(m.w[p][p]) * vd[p];
            }
        }
    }
    // Onset (see the module docs).
    for p in 0..m.n {
        if vd[p] < 0.0 && depth[p] <= -vd[p] * dt * (1.0 + 1e-9) {
            f[p] *= 0.5 + (depth[p] / (-vd[p] * dt)).min(1.0);
        }
    }
    // Never more than the nodes' own relative motion in one step: the velocity change
    // the forces make together, dt W_node f, against the velocity they damp.
    let mut y_max = 0.0f64;
    for p in 0..m.n {
        let dv: f64 = (0..m.n).map(|q| m.w[p][q] * f[q]).sum::<f64>() * dt;
        if vd[p] != 0.0 {
            y_max = y_max.max((dv / vd[p]).abs());
        }
    }
    if y_max > 0.5 {
        let scale = capped(y_max) / y_max;
        for fp in f.iter_mut().take(m.n) {
            *fp *= scale;
        }
    }
    f
}

/// The fraction `y` of a velocity that one explicit damping step removes, capped
/// smoothly below 1 (identity up to 1/2, same slope there).
#[inline(always)]
pub fn capped(y: f64) -> f64 {
    if y <= 0.5 { y } else { 0.5 + 0.5 * (1.0 - (-2.0 * (y - 0.5)).exp()) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::law::{damping_ratio_for_restitution, restitution_of_damping_ratio};

    /// Integrates one point mass `m` on the spring-dashpot from first touch to separation
    /// with the central-difference scheme of the solver, the touch falling at 20 phases
    /// within a step; returns the mean rebound ratio.
    fn rebound(m: f64, e: f64, steps_per_contact: f64) -> f64 {
        (0..20).map(|k| rebound_at(m, e, steps_per_contact, k as f64 / 20.0)).sum::<f64>() / 20.0
    }

    fn rebound_at(m: f64, e: f64, steps_per_contact: f64, phase: f64) -> f64 {
        let kn = 1e6;
        let zeta = damping_ratio_for_restitution(e);
        let dt = std::f64::consts::PI * (m / kn).sqrt() / steps_per_contact;
        let mob = ManifoldMobility { n: 1, w: [[1.0 / m, 0.0, 0.0, 0.0]; MAX_POINTS] };
        // x is the gap (negative = overlap); v at half steps.
        let (mut x, mut v) = (phase * dt, -1.0);
        let mut touched = false;
        for _ in 0..100_000 {
            let depth = -x;
            let mut fnt = 0.0;
            if depth > 0.0 {
                touched = true;
                let fd = manifold_damping(&mob, &[depth; MAX_POINTS], &[v; MAX_POINTS], zeta, kn, dt)[0];
                fnt = (kn * depth + fd).max(0.0);
            } else if touched {
                return v;
            }
            v += dt * fnt / m;
            x += dt * v;
        }
        panic!("no separation");
    }

    #[test]
    fn a_point_mass_rebounds_with_the_set_restitution() {
        // Within 3 % at the solver's 10 steps per contact for e >= 0.2 (e = 0.1, the
        // heaviest damping, is 11 % high there), within 1.5 % at 40.
        for e in [0.1, 0.2, 0.5, 0.9] {
            let (coarse, fine) = (rebound(1.0, e, 10.0), rebound(1.0, e, 40.0));
            let tol = if e < 0.15 { 0.15 } else { 0.03 };
            assert!((coarse - e).abs() < tol * e, "e {e}: {coarse} at 10 steps per contact");
            assert!((fine - e).abs() < 0.015 * e, "e {e}: {fine} at 40 steps per contact");
            assert!((restitution_of_damping_ratio(damping_ratio_for_restitution(e)) - e).abs() < 1e-9);
        }
    }

    #[test]
    fn heavy_damping_never_reverses_the_approach() {
        // A dashpot that, applied explicitly, would remove four times the approach
        // velocity in one step: capped, it slows the approach and never reverses it.
        let (kn, zeta, m): (f64, f64, f64) = (1e6, 0.9, 1.0);
        let dt = 4.0 * m / (2.0 * zeta * (kn * m).sqrt());
        let mob = ManifoldMobility { n: 1, w: [[1.0 / m, 0.0, 0.0, 0.0]; MAX_POINTS] };
        let mut v: f64 = -1.0;
        for _ in 0..50 {
            let f = manifold_damping(&mob, &[1.0; MAX_POINTS], &[v; MAX_POINTS], zeta, kn, dt)[0];
            let before = v;
            v += dt * f / m;
            assert!(v <= 0.0 && v.abs() < before.abs().max(1e-300), "{before} -> {v}");
        }
    }

    #[test]
    fn two_symmetric_points_damp_the_translation_as_one_body() {
        // A flat rigid body (M = 2 kg) on two points at +-r: its bounce mode has modal mass
        // M / 2 per point coordinate, so the total damping force on a pure translation is
        // that of one dashpot 2 zeta sqrt(2 k_n M) on the body.
        let (mm, inertia, r, kn, zeta) = (2.0, 0.5, 0.3, 1e6, 0.4);
        let a = 1.0 / mm + r * r / inertia;
        let b = 1.0 / mm - r * r / inertia;
        let mut w = [[0.0; MAX_POINTS]; MAX_POINTS];
        w[0][0] = a;
        w[1][1] = a;
        w[0][1] = b;
        w[1][0] = b;
        let mob = ManifoldMobility { n: 2, w };
        let f = manifold_damping(&mob, &[1.0; MAX_POINTS], &[-1.0; MAX_POINTS], zeta, kn, 1e-9);
        let expected = 2.0 * zeta * (2.0 * kn * mm).sqrt();
        // (less the delay correction, 0.4 zeta omega dt ~ 1e-7 at this dt)
        assert!((f[0] + f[1] - expected).abs() < 1e-6 * expected, "{:?} vs {expected}", f);
        assert!((f[0] - f[1]).abs() < 1e-9 * expected);
    }
}
