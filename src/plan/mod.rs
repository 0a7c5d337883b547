//! The plan the planner hands to the plant: both pads' 6D poses ([`pose`]) as
//! time-indexed spline knots ([`spline`]). The vocabulary shared by the plant (which
//! tracks a plan) and the MPC (which samples and improves plans); it depends on nothing
//! else in the crate.

pub mod pose;
pub mod spline;

pub use pose::{KNOT_DIM, POSE_DIM};
pub use spline::{Interpolation, Plan};
