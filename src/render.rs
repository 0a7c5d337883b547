//! Offscreen rendering of episodes (PNG frames and a contact-sheet strip).
use crate::config::{Config, TimingMode};
use crate::episode::EpisodeResult;

/// Runs an episode writing frames into `dir`.
pub fn episode_with_frames(_cfg: &Config, _scenario: usize, _seed: u64, _t: TimingMode, _dir: &std::path::Path, _frames: &mut Vec<std::path::PathBuf>) -> anyhow::Result<EpisodeResult> {
    anyhow::bail!("--render is not yet implemented")
}
