//! The episode's referee, as in the paper: success, falls, time-out, time to reach the goal
//! (AR) and time held at the goal (AH), judged tick by tick from the cell's state.

use super::scene::SceneIndex;
use super::state::box_pos;
use crate::config::EpisodeConfig;
use crate::mujoco::Data;
use serde::{Deserialize, Serialize};

/// How an episode ended.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The focus box reached the goal and no box fell.
    Success,
    /// The focus box fell.
    FocusFell,
    /// Another box fell.
    OtherFell,
    /// The goal was never reached in time.
    Timeout,
    /// The simulation faulted (diverged); the episode ended there.
    Fault,
}

impl Outcome {
    /// The contract's spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Success => "success",
            Outcome::FocusFell => "focus_fell",
            Outcome::OtherFell => "other_fell",
            Outcome::Timeout => "timeout",
            Outcome::Fault => "fault",
        }
    }
}

/// Tracks one episode tick by tick (no allocation per tick).
#[derive(Debug, Clone)]
pub struct EpisodeTracker {
    /// Scenario = index of the focus box.
    pub scenario: usize,
    /// Goal of the focus box (world).
    pub goal: [f64; 3],
    cfg: EpisodeConfig,
    /// Simulation time of the episode start.
    pub start_s: f64,
    /// First time the focus box was within tolerance (relative to start).
    pub reached_at_s: Option<f64>,
    /// Time spent within tolerance.
    pub held_s: f64,
    /// Set once the episode is over.
    pub outcome: Option<Outcome>,
    /// Highest focus-box lift above its start height (m).
    pub max_lift_m: f64,
    /// Longest stretch held within tolerance without a break (s).
    pub longest_hold_s: f64,
    /// Whether the focus box is within tolerance now (at the end: `S_end`).
    pub at_goal: bool,
    /// Closest the focus box's centre came to the goal (m).
    pub min_goal_dist_m: f64,
    /// The focus box's distance to the goal at the first update (m).
    pub start_goal_dist_m: Option<f64>,
    streak_s: f64,
    start_z: f64,
    last_t: f64,
}

impl EpisodeTracker {
    /// A tracker for `scenario` starting at simulation time `start_s`.
    pub fn new(
        cfg: &EpisodeConfig,
        scenario: usize,
        goal: [f64; 3],
        start_s: f64,
        start_z: f64,
    ) -> Self {
        EpisodeTracker {
            scenario,
            goal,
            cfg: cfg.clone(),
            start_s,
            reached_at_s: None,
            held_s: 0.0,
            outcome: None,
            max_lift_m: 0.0,
            longest_hold_s: 0.0,
            at_goal: false,
            min_goal_dist_m: f64::INFINITY,
            start_goal_dist_m: None,
            streak_s: 0.0,
            start_z,
            last_t: start_s,
        }
    }

    /// Simulation time of the last update (the last good step).
    pub fn last_time_s(&self) -> f64 {
        self.last_t
    }

    /// Elapsed episode time at `t`.
    pub fn elapsed(&self, t: f64) -> f64 {
        t - self.start_s
    }

    /// Ends the episode with [`Outcome::Fault`] (the simulation diverged).
    pub fn fault(&mut self) {
        if self.outcome.is_none() {
            self.outcome = Some(Outcome::Fault);
        }
    }

    /// Updates with the state after a physics step; returns the outcome once it ends.
    pub fn update(&mut self, data: &Data, index: &SceneIndex) -> Option<Outcome> {
        if self.outcome.is_some() {
            return self.outcome;
        }
        let t = data.time();
        let dt = (t - self.last_t).max(0.0);
        self.last_t = t;
        for k in 0..index.nbox() {
            let p = box_pos(data, index, k);
            if p.z < self.cfg.fall_height_m {
                self.outcome = Some(if k == self.scenario {
                    Outcome::FocusFell
                } else {
                    Outcome::OtherFell
                });
                return self.outcome;
            }
        }
        let p = box_pos(data, index, self.scenario);
        self.max_lift_m = self.max_lift_m.max(p.z - self.start_z);
        let g = nalgebra::Vector3::from(self.goal);
        let dist = (p - g).norm();
        self.start_goal_dist_m.get_or_insert(dist);
        self.min_goal_dist_m = self.min_goal_dist_m.min(dist);
        self.at_goal = dist <= self.cfg.goal_tolerance_m;
        if self.at_goal {
            if self.reached_at_s.is_none() {
                self.reached_at_s = Some(self.elapsed(t));
            }
            self.held_s += dt;
            self.streak_s += dt;
            self.longest_hold_s = self.longest_hold_s.max(self.streak_s);
        } else {
            self.streak_s = 0.0;
        }
        if self.elapsed(t) >= self.cfg.duration_s - 1e-9 {
            self.outcome = Some(if self.reached_at_s.is_some() {
                Outcome::Success
            } else {
                Outcome::Timeout
            });
        }
        self.outcome
    }
}
