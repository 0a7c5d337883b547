//! 6D pad targets: a position plus a rotation vector relative to each pad's nominal
//! orientation, and the conversions the controller needs.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// Dimension of one pad target (position 3 + rotation vector 3).
pub const POSE_DIM: usize = 6;
/// Dimension of one knot: both pads (d = 12).
pub const KNOT_DIM: usize = 2 * POSE_DIM;

/// Nominal pad orientation of arm `a` (0 = left at −y, 1 = right at +y): the pad's
/// outward normal (its z axis) points at the other arm, horizontal; its x axis is world x.
pub fn nominal_rotation(arm: usize) -> Rotation3<f64> {
    let z = if arm == 0 {
        Vector3::new(0.0, 1.0, 0.0)
    } else {
        Vector3::new(0.0, -1.0, 0.0)
    };
    let x = Vector3::new(1.0, 0.0, 0.0);
    let y = z.cross(&x);
    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]))
}

/// A pad target: position (m, world) and rotation vector (rad, world frame) applied to
/// the nominal orientation: `R = exp(rotvec) · R_nominal`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PadTarget {
    /// Position of the pad centre (m).
    pub pos_m: Vector3<f64>,
    /// Rotation vector relative to the nominal orientation (rad).
    pub rotvec: Vector3<f64>,
}

impl PadTarget {
    /// Reads a target from 6 values `[x, y, z, rx, ry, rz]`.
    pub fn from_slice(v: &[f64]) -> PadTarget {
        PadTarget {
            pos_m: Vector3::new(v[0], v[1], v[2]),
            rotvec: Vector3::new(v[3], v[4], v[5]),
        }
    }

    /// Writes the 6 values.
    pub fn write(&self, out: &mut [f64]) {
        out[..3].copy_from_slice(self.pos_m.as_slice());
        out[3..6].copy_from_slice(self.rotvec.as_slice());
    }

    /// World orientation of the target for arm `arm`.
    pub fn rotation(&self, arm: usize) -> Rotation3<f64> {
        Rotation3::new(self.rotvec) * nominal_rotation(arm)
    }

    /// The target that matches a measured pad pose (position and world rotation).
    pub fn from_pose(arm: usize, pos_m: Vector3<f64>, rot: &Rotation3<f64>) -> PadTarget {
        let rel = rot * nominal_rotation(arm).inverse();
        PadTarget {
            pos_m,
            rotvec: UnitQuaternion::from_rotation_matrix(&rel).scaled_axis(),
        }
    }
}

/// Rotation from a row-major MuJoCo 3×3 matrix (`xmat`).
pub fn rot_from_xmat(m: &[f64]) -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(Matrix3::new(
        m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8],
    ))
}

/// Orientation error `log(R_target · R_actualᵀ)` as a world-frame rotation vector.
pub fn rotation_error(target: &Rotation3<f64>, actual: &Rotation3<f64>) -> Vector3<f64> {
    // Through a unit quaternion: robust for nearly-orthonormal matrices and near 0 / π.
    UnitQuaternion::from_rotation_matrix(&(target * actual.inverse())).scaled_axis()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nominal_is_a_rotation_facing_the_other_arm() {
        for a in 0..2 {
            let r = nominal_rotation(a);
            assert!((r.matrix().determinant() - 1.0).abs() < 1e-12);
            let z = r * Vector3::z();
            assert!((z.y - if a == 0 { 1.0 } else { -1.0 }).abs() < 1e-12);
        }
    }

    #[test]
    fn from_pose_round_trips() {
        let t = PadTarget {
            pos_m: Vector3::new(0.1, 0.2, 0.3),
            rotvec: Vector3::new(0.3, -0.2, 0.5),
        };
        let r = t.rotation(1);
        let back = PadTarget::from_pose(1, t.pos_m, &r);
        assert!((back.rotvec - t.rotvec).norm() < 1e-12);
        assert!(rotation_error(&r, &r).norm() < 1e-12);
    }
}
