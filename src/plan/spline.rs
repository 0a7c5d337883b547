//! Plans: time-indexed spline knots of both pads' 6D targets (d = 12), with zero-order,
//! linear and cubic Hermite interpolation, and time shifting for warm starts.

use super::pose::KNOT_DIM;
use serde::{Deserialize, Serialize};

/// Spline interpolation between knots.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Interpolation {
    /// Zero-order hold.
    Zero,
    /// Piecewise linear.
    Linear,
    /// Cubic Hermite (Catmull-Rom tangents).
    Cubic,
}

/// A plan: `knots` time-indexed knot vectors of dimension [`KNOT_DIM`].
///
/// `values` has shape `[knots][KNOT_DIM]`, row-major. Before the first knot the plan holds
/// the first value, after the last it holds the last value.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Knot times (s, simulation time), strictly increasing; shape `[knots]`.
    pub times: Vec<f64>,
    /// Knot values; shape `[knots * KNOT_DIM]`.
    pub values: Vec<f64>,
    /// Interpolation between knots.
    pub interp: Interpolation,
}

impl Plan {
    /// A plan with `knots` uniformly spaced knots over `[t0, t0 + horizon_s]`, every knot
    /// equal to `value`.
    pub fn constant(
        t0: f64,
        horizon_s: f64,
        knots: usize,
        interp: Interpolation,
        value: &[f64; KNOT_DIM],
    ) -> Plan {
        let knots = knots.max(2);
        let times = (0..knots)
            .map(|k| t0 + horizon_s * k as f64 / (knots - 1) as f64)
            .collect();
        let mut values = Vec::with_capacity(knots * KNOT_DIM);
        for _ in 0..knots {
            values.extend_from_slice(value);
        }
        Plan {
            times,
            values,
            interp,
        }
    }

    /// Copies `src` into `self` without allocating when the sizes match.
    pub fn assign(&mut self, src: &Plan) {
        if self.times.len() == src.times.len() && self.values.len() == src.values.len() {
            self.times.copy_from_slice(&src.times);
            self.values.copy_from_slice(&src.values);
            self.interp = src.interp;
        } else {
            *self = src.clone();
        }
    }

    /// Number of knots.
    pub fn knots(&self) -> usize {
        self.times.len()
    }

    /// Knot `k`'s values.
    pub fn knot(&self, k: usize) -> &[f64] {
        &self.values[k * KNOT_DIM..(k + 1) * KNOT_DIM]
    }

    /// Knot `k`'s values, mutable.
    pub fn knot_mut(&mut self, k: usize) -> &mut [f64] {
        &mut self.values[k * KNOT_DIM..(k + 1) * KNOT_DIM]
    }

    fn tangent(&self, k: usize, j: usize) -> f64 {
        let n = self.knots();
        let v = |i: usize| self.values[i * KNOT_DIM + j];
        let (a, b) = if k == 0 {
            (0, 1)
        } else if k + 1 == n {
            (n - 2, n - 1)
        } else {
            (k - 1, k + 1)
        };
        (v(b) - v(a)) / (self.times[b] - self.times[a])
    }

    /// Evaluates the plan at time `t` into `out` (no allocation).
    pub fn eval(&self, t: f64, out: &mut [f64; KNOT_DIM]) {
        let n = self.knots();
        if n == 0 {
            return;
        }
        if n == 1 || t <= self.times[0] {
            out.copy_from_slice(self.knot(0));
            return;
        }
        if t >= self.times[n - 1] {
            out.copy_from_slice(self.knot(n - 1));
            return;
        }
        let mut i = 0;
        while i + 2 < n && t >= self.times[i + 1] {
            i += 1;
        }
        let (t0, t1) = (self.times[i], self.times[i + 1]);
        let h = t1 - t0;
        let s = ((t - t0) / h).clamp(0.0, 1.0);
        let (a, b) = (self.knot(i), self.knot(i + 1));
        match self.interp {
            Interpolation::Zero => out.copy_from_slice(a),
            Interpolation::Linear => {
                for j in 0..KNOT_DIM {
                    out[j] = a[j] + s * (b[j] - a[j]);
                }
            }
            Interpolation::Cubic => {
                let s2 = s * s;
                let s3 = s2 * s;
                let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
                let h10 = s3 - 2.0 * s2 + s;
                let h01 = -2.0 * s3 + 3.0 * s2;
                let h11 = s3 - s2;
                for j in 0..KNOT_DIM {
                    let m0 = self.tangent(i, j);
                    let m1 = self.tangent(i + 1, j);
                    out[j] = h00 * a[j] + h10 * h * m0 + h01 * b[j] + h11 * h * m1;
                }
            }
        }
    }

    /// Writes into `out` this plan re-sampled on knots shifted to start at `t0`
    /// (same count and spacing): the warm start of the next planning iteration.
    /// `out` must have the same knot count; it is overwritten without allocating.
    pub fn shifted_into(&self, t0: f64, out: &mut Plan) {
        let n = self.knots();
        assert_eq!(out.knots(), n, "shifted_into: knot count differs");
        let span = self.times[n - 1] - self.times[0];
        let mut v = [0.0; KNOT_DIM];
        for k in 0..n {
            let t = t0 + span * k as f64 / (n - 1).max(1) as f64;
            self.eval(t, &mut v);
            out.times[k] = t;
            out.knot_mut(k).copy_from_slice(&v);
        }
        out.interp = self.interp;
    }

    /// This plan shifted to start at `t0` (allocates; see [`Plan::shifted_into`]).
    pub fn shifted(&self, t0: f64) -> Plan {
        let mut out = self.clone();
        self.shifted_into(t0, &mut out);
        out
    }

    /// True if every time and value is finite and times increase strictly.
    pub fn is_valid(&self) -> bool {
        self.values.len() == self.times.len() * KNOT_DIM
            && !self.times.is_empty()
            && self.times.windows(2).all(|w| w[1] > w[0])
            && self
                .times
                .iter()
                .chain(self.values.iter())
                .all(|v| v.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(interp: Interpolation) -> Plan {
        // Knots at t = 0, 1, 2, 3 with value k^2 in every coordinate j scaled by (j+1).
        let mut p = Plan::constant(0.0, 3.0, 4, interp, &[0.0; KNOT_DIM]);
        for k in 0..4 {
            for j in 0..KNOT_DIM {
                p.knot_mut(k)[j] = (k * k) as f64 * (j + 1) as f64;
            }
        }
        p
    }

    #[test]
    fn exact_at_knots_for_every_interpolation() {
        for interp in [
            Interpolation::Zero,
            Interpolation::Linear,
            Interpolation::Cubic,
        ] {
            let p = ramp(interp);
            let mut v = [0.0; KNOT_DIM];
            for k in 0..4 {
                p.eval(k as f64, &mut v);
                for j in 0..KNOT_DIM {
                    assert_eq!(
                        v[j],
                        (k * k) as f64 * (j + 1) as f64,
                        "{interp:?} k={k} j={j}"
                    );
                }
            }
        }
    }

    #[test]
    fn between_knots() {
        let mut v = [0.0; KNOT_DIM];
        ramp(Interpolation::Zero).eval(1.5, &mut v);
        assert_eq!(v[0], 1.0);
        ramp(Interpolation::Linear).eval(1.5, &mut v);
        assert_eq!(v[0], 2.5);
        assert_eq!(v[1], 5.0);
        // Cubic Hermite with Catmull-Rom tangents: m1 = (4-0)/2 = 2, m2 = (9-1)/2 = 4;
        // at s = 0.5: 0.5*1 + 0.125*2 + 0.5*4 - 0.125*4 = 2.25.
        ramp(Interpolation::Cubic).eval(1.5, &mut v);
        assert!((v[0] - 2.25).abs() < 1e-12, "{}", v[0]);
        // Outside the knots the plan holds its end values.
        ramp(Interpolation::Cubic).eval(-1.0, &mut v);
        assert_eq!(v[0], 0.0);
        ramp(Interpolation::Linear).eval(10.0, &mut v);
        assert_eq!(v[0], 9.0);
    }

    #[test]
    fn time_shift_resamples() {
        let p = ramp(Interpolation::Linear);
        let s = p.shifted(1.0);
        assert_eq!(s.times, vec![1.0, 2.0, 3.0, 4.0]);
        assert_eq!(s.knot(0)[0], 1.0);
        assert_eq!(s.knot(2)[0], 9.0);
        assert_eq!(s.knot(3)[0], 9.0); // held past the old end
        let h = p.shifted(0.5);
        assert_eq!(h.knot(0)[0], 0.5);
        assert!(h.is_valid());
    }
}
