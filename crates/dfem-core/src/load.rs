//! Loads: gravity as a piecewise-linear schedule of time (the reference study's
//! shake table), body accelerations over a time window (the 1 ms launch
//! impulse), and prescribed nodal velocities.

use crate::error::InputError;
use crate::math::Vec2;

/// A piecewise-linear function of time with vector values, held constant
/// before the first and after the last point.
#[derive(Clone, Debug, PartialEq)]
pub struct Schedule {
    times: Vec<f64>,
    values: Vec<Vec2>,
}

impl Schedule {
    /// The constant `value`.
    pub fn constant(value: Vec2) -> Self {
        Self { times: vec![0.0], values: vec![value] }
    }

    /// A table of `(time, value)` rows; times (s) strictly increasing, all finite.
    /// `name` is used in error messages.
    pub fn new(name: &str, times: Vec<f64>, values: Vec<Vec2>) -> Result<Self, InputError> {
        if times.is_empty() || times.len() != values.len() {
            return Err(InputError::new(format!(
                "{name}: needs at least one row and as many times as values (got {} times, {} values)",
                times.len(),
                values.len()
            )));
        }
        for (i, (t, v)) in times.iter().zip(&values).enumerate() {
            if !(t.is_finite() && v.x.is_finite() && v.y.is_finite()) {
                return Err(InputError::new(format!("{name}[{i}] = ({t}, {}, {}): must be finite", v.x, v.y)));
            }
            if i > 0 && !(*t > times[i - 1]) {
                return Err(InputError::new(format!(
                    "{name}[{i}].time = {t}: times must be strictly increasing (previous {})",
                    times[i - 1]
                )));
            }
        }
        Ok(Self { times, values })
    }

    /// Value at time `t`.
    pub fn value(&self, t: f64) -> Vec2 {
        let k = self.times.partition_point(|&ti| ti <= t);
        if k == 0 {
            return self.values[0];
        }
        if k == self.times.len() {
            return self.values[k - 1];
        }
        let (t0, t1) = (self.times[k - 1], self.times[k]);
        let s = (t - t0) / (t1 - t0);
        self.values[k - 1] * (1.0 - s) + self.values[k] * s
    }

    /// Integral of the value from 0 to `t` (exact for the piecewise-linear table).
    pub fn integral(&self, t: f64) -> Vec2 {
        // Breakpoints between 0 and t, integrated segment by segment (trapezoids are exact).
        let (lo, hi, sign) = if t >= 0.0 { (0.0, t, 1.0) } else { (t, 0.0, -1.0) };
        let mut acc = Vec2::zeros();
        let mut a = lo;
        for &ti in self.times.iter().filter(|&&ti| ti > lo && ti < hi) {
            acc += 0.5 * (ti - a) * (self.value(a) + self.value(ti));
            a = ti;
        }
        acc += 0.5 * (hi - a) * (self.value(a) + self.value(hi));
        sign * acc
    }

    /// The table rows.
    pub fn rows(&self) -> impl Iterator<Item = (f64, Vec2)> + '_ {
        self.times.iter().copied().zip(self.values.iter().copied())
    }
}

/// A uniform acceleration (m/s², i.e. a body force `rho a`) on every node of a
/// body during `[start, end)`, s. Steps that straddle an end get the overlapping
/// fraction, so the velocity change is exactly `a (end - start)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyLoad {
    /// Body index.
    pub body: u32,
    /// Acceleration, m/s².
    pub acceleration: Vec2,
    /// Window start, s.
    pub start: f64,
    /// Window end, s.
    pub end: f64,
}

impl BodyLoad {
    /// Fraction of the step `[t, t + dt)` inside the window.
    #[inline]
    pub fn fraction(&self, t: f64, dt: f64) -> f64 {
        let overlap = (t + dt).min(self.end) - t.max(self.start);
        (overlap / dt).clamp(0.0, 1.0)
    }
}

/// A prescribed velocity on some degrees of freedom of a node.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NodeConstraint {
    /// Node index.
    pub node: u32,
    /// Whether x is prescribed.
    pub fix_x: bool,
    /// Whether y is prescribed.
    pub fix_y: bool,
    /// The prescribed velocity, m/s (components not fixed are ignored).
    pub velocity: Vec2,
}

/// The reference study's shake table (Table 2): vertical gravity (m/s²) at
/// times (s) 0, 0.3, 0.55, 0.8, 1.1, 1.4 of -9.81, -9.81, +5.0, -12.0, -9.81, -9.81.
pub fn paper_shake_schedule() -> Schedule {
    let t = vec![0.0, 0.3, 0.55, 0.8, 1.1, 1.4];
    let g = [-9.81, -9.81, 5.0, -12.0, -9.81, -9.81];
    Schedule::new("shake", t, g.iter().map(|&y| Vec2::new(0.0, y)).collect()).expect("valid table")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_interpolates_and_integrates_exactly() {
        let s = paper_shake_schedule();
        assert!((s.value(0.425).y - (-9.81 + 5.0) / 2.0).abs() < 1e-12);
        assert_eq!(s.value(5.0).y, -9.81);
        // Integral to 0.55: 0.3 * -9.81 + 0.25 * (-9.81 + 5) / 2.
        let expected = 0.3 * -9.81 + 0.25 * (-9.81 + 5.0) / 2.0;
        assert!((s.integral(0.55).y - expected).abs() < 1e-12);
    }

    #[test]
    fn window_fraction_sums_to_duration() {
        let l = BodyLoad { body: 0, acceleration: Vec2::new(1.0, 0.0), start: 0.0013, end: 0.0023 };
        let dt = 3.7e-5;
        let total: f64 = (0..200).map(|k| l.fraction(k as f64 * dt, dt) * dt).sum();
        assert!((total - 1e-3).abs() < 1e-15);
    }

    #[test]
    fn unsorted_times_are_refused_with_the_row() {
        let e = Schedule::new("gravity", vec![0.0, 1.0, 1.0], vec![Vec2::zeros(); 3]).unwrap_err();
        assert!(e.message.contains("gravity[2].time = 1"), "{}", e.message);
    }
}
