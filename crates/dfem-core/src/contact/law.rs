//! The contact force law at one point: linear penalty spring plus a normal
//! dashpot chosen from a target restitution, and Coulomb friction with a
//! tangential spring (Cundall–Strack) whose elongation persists while the
//! contact lasts and is rotated into each new tangent plane.

use crate::math::Vec2;

/// Force-law constants of one pair of materials.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairLaw {
    /// Normal penalty stiffness per point, N/m.
    pub kn: f64,
    /// Tangential spring stiffness per point, N/m.
    pub kt: f64,
    /// Coulomb friction coefficient.
    pub friction: f64,
    /// Damping ratio of the normal dashpot (0 = elastic).
    pub damping_ratio: f64,
}

/// Coefficient of restitution of a linear spring–dashpot contact with damping
/// ratio `zeta` whose force never pulls (the contact ends when `k d + c d' = 0`,
/// not when the overlap closes; Schwager & Pöschel 2007). Closed form for the
/// under- and over-damped oscillator `x'' + 2 zeta x' + x = 0`, `x(0) = 0`, `x'(0) = 1`.
pub fn restitution_of_damping_ratio(zeta: f64) -> f64 {
    if zeta <= 0.0 {
        return 1.0;
    }
    if (zeta - 1.0).abs() < 1e-9 {
        return restitution_of_damping_ratio(1.0 - 2e-9);
    }
    if zeta < 1.0 {
        let w = (1.0 - zeta * zeta).sqrt();
        // Force ~ (1 - 2 zeta^2) sin(w t) / w + 2 zeta cos(w t) vanishes at phi = w t:
        let phi = (2.0 * zeta).atan2(-(1.0 - 2.0 * zeta * zeta) / w);
        let t = phi / w;
        -(-zeta * t).exp() * (phi.cos() - zeta / w * phi.sin())
    } else {
        let s = (zeta * zeta - 1.0).sqrt();
        let (r1, r2) = (-zeta + s, -zeta - s);
        let t = ((1.0 + 2.0 * zeta * r2) / (1.0 + 2.0 * zeta * r1)).ln() / (r1 - r2);
        -(r1 * (r1 * t).exp() - r2 * (r2 * t).exp()) / (r1 - r2)
    }
}

/// Smallest restitution the non-pulling dashpot can reach in [`damping_ratio_for_restitution`]'s range.
pub fn min_restitution() -> f64 {
    restitution_of_damping_ratio(MAX_ZETA)
}

const MAX_ZETA: f64 = 20.0;

/// Damping ratio giving restitution `e` (inverse of [`restitution_of_damping_ratio`], by bisection).
pub fn damping_ratio_for_restitution(e: f64) -> f64 {
    if e >= 1.0 {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0, MAX_ZETA);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if restitution_of_damping_ratio(mid) > e {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The factor on the spring force `k_n d` of a point whose overlap crosses zero within
/// a step: `(1 + d / dx) / 2`, `dx` the step's normal motion (m), when the point is new
/// (`previous` None) and approaching by more than its overlap `d` (m), or when it recedes
/// by more than `d` and its overlap, extrapolated with its last two changes, passes zero
/// within the next step (`previous`: last overlap and its change before, m); else 1.
///
/// The force of a penalty spring has a kink at zero overlap, and central difference
/// integrates its work with the trapezoid rule: a contact that starts within a step, at a
/// gap `g = dx - d` before it, takes `k d (d + g) / 2` of kinetic energy for the `k d^2 / 2`
/// it stores, and a release gives back more than it held in the same way (about
/// `(omega dt)^2 / 6` of the contact's energy per event). With the factor, the two steps
/// around the crossing do exactly the spring's work at a constant approach speed. It acts
/// only on real crossings: a contact vibrating without opening turns back before zero.
#[inline(always)]
pub fn crossing_scale(depth: f64, approach: f64, previous: Option<(f64, f64)>) -> f64 {
    let dx = match previous {
        None => approach,
        Some((last, rate)) => {
            let change = depth - last;
            // receding, and past zero within the next step by its last two changes
            if change < 0.0 && depth + 2.0 * change - rate < 0.0 { -change } else { 0.0 }
        }
    };
    if depth < dx { 0.5 * (1.0 + depth / dx) } else { 1.0 }
}

/// What the law needs at one point.
#[derive(Clone, Copy, Debug)]
pub struct PointState {
    /// Overlap, m (> 0).
    pub depth: f64,
    /// Unit normal from B to A.
    pub normal: Vec2,
    /// Velocity of A relative to B at the point over the last step, m/s (moves the friction spring).
    pub v_rel: Vec2,
    /// Normal force of the dashpot on A, N (from [`crate::contact::damping`]; 0 when off).
    pub damping_force: f64,
    /// Tangential spring elongation carried from the previous step, m.
    pub xi: Vec2,
    /// Factor on the normal penalty at this point ([`crate::contact::ManifoldPoint::stiffness`]).
    pub stiffness: f64,
    /// Factor on the spring force in a step where the overlap crosses zero ([`crossing_scale`]).
    pub crossing: f64,
}

/// The law's result at one point.
#[derive(Clone, Copy, Debug)]
pub struct PointForce {
    /// Elastic normal force, N (with the crossing factor).
    pub fn_elastic: f64,
    /// Total normal force (>= 0), N.
    pub fn_total: f64,
    /// Tangential force on A, N.
    pub ft: Vec2,
    /// Updated spring elongation, m.
    pub xi: Vec2,
}

impl PairLaw {
    /// Forces at one point over a step `dt` (s), friction switched by the flag. The
    /// total normal force never pulls: `max(k_n d + f_damping, 0)`.
    #[inline(always)]
    pub fn force(&self, s: &PointState, dt: f64, friction: bool) -> PointForce {
        let fe = s.crossing * self.kn * s.stiffness * s.depth;
        let fnt = (fe + s.damping_force).max(0.0);
        let mut out = PointForce { fn_elastic: fe, fn_total: fnt, ft: Vec2::zeros(), xi: Vec2::zeros() };
        if friction && self.friction > 0.0 {
            // Rotate the old elongation into the current tangent plane, keeping its length.
            let mut xi = s.xi;
            let along = xi.dot(&s.normal);
            let l_old = xi.norm_squared();
            if along != 0.0 && l_old > 0.0 {
                xi -= along * s.normal;
                // Rescale by sqrt(l_old / l_new) = (1 - r)^(-1/2), r = along^2 / l_old: the
                // normal turns little per step, so a two-term series is exact to r^3.
                let r = along * along / l_old;
                xi *= if r < 1e-4 { 1.0 + r * (0.5 + 0.375 * r) } else if r < 1.0 { (1.0 - r).sqrt().recip() } else { 0.0 };
            }
            let vt = s.v_rel - s.v_rel.dot(&s.normal) * s.normal;
            xi += vt * dt;
            let mut ft = -self.kt * xi;
            let limit = self.friction * fnt;
            let mag2 = ft.norm_squared();
            if mag2 > limit * limit {
                // Slip: the force sits on the Coulomb cone, the spring holds only what it carries.
                ft *= limit / mag2.sqrt();
                xi = -ft / self.kt;
            }
            out.ft = ft;
            out.xi = xi;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn restitution_closed_form_matches_direct_integration() {
        // Integrate x'' = -x - 2 zeta x' (force >= 0) with a fine RK4 and compare.
        for &zeta in &[0.05, 0.3, 0.7, 1.5, 4.0] {
            let (mut x, mut v, h) = (0.0f64, 1.0f64, 1e-5);
            let acc = |x: f64, v: f64| -(x + 2.0 * zeta * v).max(0.0);
            let mut t = 0.0;
            while x + 2.0 * zeta * v > 0.0 || t == 0.0 {
                let (k1x, k1v) = (v, acc(x, v));
                let (k2x, k2v) = (v + 0.5 * h * k1v, acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v));
                let (k3x, k3v) = (v + 0.5 * h * k2v, acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v));
                let (k4x, k4v) = (v + h * k3v, acc(x + h * k3x, v + h * k3v));
                x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
                v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
                t += h;
            }
            let e = restitution_of_damping_ratio(zeta);
            assert!((e + v).abs() < 2e-4, "zeta {zeta}: closed form {e}, integrated {}", -v);
        }
    }

    #[test]
    fn damping_ratio_inverts_restitution() {
        for &e in &[0.2, 0.5, 0.9, 0.99] {
            let z = damping_ratio_for_restitution(e);
            assert!((restitution_of_damping_ratio(z) - e).abs() < 1e-12);
        }
        // Without the no-pull clamp, e = exp(-zeta pi / sqrt(1 - zeta^2)); the clamp raises e,
        // so the required damping must exceed that classical value.
        let e: f64 = 0.5;
        let classical = -e.ln() / (std::f64::consts::PI.powi(2) + e.ln().powi(2)).sqrt();
        assert!(damping_ratio_for_restitution(e) > classical);
    }

    /// A unit mass at 1 m/s onto a linear spring (`omega` = 1 rad/s, undamped) under
    /// central differences at step `dt`, first touching `phase` of a step after the start,
    /// with the crossing factor or without it: the error of the balance (kinetic energy
    /// `v_{n-1/2} v_{n+1/2} / 2`, the scheme's own, plus the spring's `d^2 / 2`, J per kg)
    /// made by the onset (read two steps into the contact) and by the release.
    fn crossing_errors(dt: f64, phase: f64, factor: bool) -> (f64, f64) {
        let (mut x, mut v): (f64, f64) = (phase * dt, -1.0); // the spring acts for x < 0
        let mut previous: Option<(f64, f64)> = None;
        let (mut steps_in, mut onset, mut mid) = (0, f64::NAN, f64::NAN);
        loop {
            let d = -x;
            let f = if d > 0.0 {
                let approach = (-v).max(0.0) * dt;
                let s = if factor { crossing_scale(d, approach, previous) } else { 1.0 };
                previous = Some((d, previous.map_or(approach, |(last, _)| d - last)));
                steps_in += 1;
                s * d
            } else {
                previous = None;
                0.0
            };
            let v_next = v + dt * f;
            let balance = 0.5 * v * v_next + 0.5 * d.max(0.0).powi(2) - 0.5;
            if steps_in == 3 && onset.is_nan() {
                onset = balance;
            }
            if steps_in == 5 && mid.is_nan() {
                mid = balance;
            }
            v = v_next;
            x += dt * v;
            if x > 0.0 && v > 0.0 && steps_in > 0 && previous.is_none() {
                return (onset, balance - mid);
            }
        }
    }

    #[test]
    fn the_crossing_factor_makes_onset_and_release_do_the_springs_work() {
        // 10 steps per contact (the resolution rule), 20 phases of first touch: without the
        // factor each event is off by k dx^2 / 12 on average (the touch uniform within the
        // step), (omega dt)^2 / 6 of the kinetic energy, onset and release in opposite
        // directions; with it, by the change of speed over the two steps around it.
        let dt = std::f64::consts::PI / 10.0;
        let mean = |factor: bool, release: bool| {
            (0..20)
                .map(|i| crossing_errors(dt, (i as f64 + 0.5) / 20.0, factor))
                .map(|(o, r)| if release { r.abs() } else { o.abs() })
                .sum::<f64>()
                / 20.0
        };
        for release in [false, true] {
            let (without, with) = (mean(false, release), mean(true, release));
            let theory = dt * dt / 6.0 * 0.5; // of the kinetic energy, 1/2 J per kg
            assert!((without / theory - 1.0).abs() < 0.25, "without the factor {without:e}, about {theory:e} expected");
            assert!(with < 0.2 * without, "release {release}: with the factor {with:e}, without {without:e}");
        }
    }

    #[test]
    fn friction_saturates_on_the_coulomb_cone() {
        let law = PairLaw { kn: 1e6, kt: 8e5, friction: 0.5, damping_ratio: 0.0 };
        let s = PointState { depth: 1e-6, normal: Vec2::new(0.0, 1.0), v_rel: Vec2::new(1.0, 0.0), damping_force: 0.0, xi: Vec2::zeros(), stiffness: 1.0, crossing: 1.0 };
        let f = law.force(&s, 1e-3, true);
        assert!((f.ft.norm() - 0.5 * 1.0).abs() < 1e-12);
        assert!(f.ft.x < 0.0);
    }
}
