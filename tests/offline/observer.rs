//! `[observer]`: the planner's filter of the boxes' measured positions. Off, nothing changes
//! (the section is out of the hash); on, under `[estimate]`'s pose noise, the positions the
//! planner plans from are nearer the plant's true ones than the frames it was handed.

use singulate::config::{Config, TimingMode};
use singulate::eval::lockstep::Agent;
use singulate::mujoco::Data;
use singulate::sim::episode::EpisodeResult;
use singulate::sim::record::{EpisodeObserver, Iteration};
use std::sync::{Arc, Mutex};

fn cfg(sets: &[&str]) -> Config {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Config::load(None, &sets).unwrap()
}

#[test]
fn the_section_is_off_by_default_checked_and_out_of_the_hash_at_its_defaults() {
    let d = Config::default();
    assert!(!d.observer.enabled);
    assert_eq!(cfg(&["observer.gain=0.2"]).hash_hex(), d.hash_hex());
    assert_ne!(cfg(&["observer.gain=0.3"]).hash_hex(), d.hash_hex());
    assert_ne!(cfg(&["observer.enabled=true"]).hash_hex(), d.hash_hex());
    for bad in [
        "observer.gain=0",
        "observer.gain=1.5",
        "observer.max_gap_s=nan",
    ] {
        let key = bad.split('=').next().unwrap();
        let e = Config::load(None, &[bad.into()]).unwrap_err();
        assert!(e.to_string().contains(key), "{bad}: {e}");
    }
    let e = Config::load(None, &["observer.gains=0.2".into()]).unwrap_err();
    assert!(e.to_string().contains("observer.gains"), "{e}");
}

/// The focus box's true position at the last tick and, at each replan, the position the
/// planner planned from (no delay: the replan's state is the last tick's; the first replan comes before any).
struct Errors {
    qpos: usize,
    /// `None` before the first tick.
    truth: Option<[f64; 3]>,
    sq: Arc<Mutex<Vec<f64>>>,
}

impl EpisodeObserver for Errors {
    fn tick(&mut self, _tick: u64, _plan_seq: u64, data: &Data) {
        let q = &data.qpos()[self.qpos..self.qpos + 3];
        self.truth = Some([q[0], q[1], q[2]]);
    }
    fn iteration(&mut self, it: &Iteration<'_>) {
        let Some(truth) = self.truth else { return };
        let seen = &it.input.qpos[self.qpos..self.qpos + 3];
        let e2: f64 = (0..3).map(|i| (seen[i] - truth[i]).powi(2)).sum();
        self.sq.lock().unwrap().push(e2);
    }
    fn finish(&mut self, _result: &EpisodeResult) {}
}

/// The RMS error of the focus box's planned-from position over an episode, and the
/// episode's replans.
fn rms_error(c: &Config) -> (f64, u64) {
    let mut a = Agent::new(c, 0).unwrap();
    a.reset(0, c.planner.seed).unwrap();
    let sq = Arc::new(Mutex::new(Vec::new()));
    let qpos = a.plan_scene().index.box_qpos[0];
    a.observer = Some(Box::new(Errors {
        qpos,
        truth: None,
        sq: sq.clone(),
    }));
    let r = a.run_episode(TimingMode::Modeled, |_, _| {});
    let sq = sq.lock().unwrap();
    assert!(sq.len() > 40, "{} replans seen", sq.len());
    ((sq.iter().sum::<f64>() / sq.len() as f64).sqrt(), r.replans)
}

/// Frames with 5 mm of noise per axis (8.7 mm RMS in all) are planned from as measured
/// without the filter; with it (gain 0.2) the error is well under that: the filter's
/// variance ratio gain / (2 − gain) puts it at a third of the noise's RMS, still or moving
/// (the box is still, then dragged, in these 3 s); the test asks for less than half.
#[test]
fn the_filtered_positions_are_nearer_the_truth_than_the_frames() {
    let noisy = ["episode.duration_s=3", "estimate.pose_noise_m=0.005"];
    let (raw, _) = rms_error(&cfg(&noisy));
    let (filtered, _) = rms_error(&cfg(&[noisy[0], noisy[1], "observer.enabled=true"]));
    assert!((raw - 0.0087).abs() < 0.002, "raw {raw}");
    assert!(
        filtered < 0.5 * raw,
        "filtered {filtered} against raw {raw}"
    );
}

/// With an exact view (no pose noise, no frame rate) there is nothing to filter: the
/// episode is the filterless one bit for bit, the delay notwithstanding.
#[test]
fn an_exact_view_is_not_filtered() {
    let base = ["episode.duration_s=2.5", "estimate.delay_s=0.02"];
    let (off, _) = rms_error(&cfg(&base));
    let (on, _) = rms_error(&cfg(&[base[0], base[1], "observer.enabled=true"]));
    assert_eq!(off.to_bits(), on.to_bits());
}
