//! Episode pictures: a lock-step episode with its frames and strip (`singulate episode
//! --frames DIR`), drawn with [`crate::sim::frames`].

use crate::config::{Config, TimingMode};
use crate::mujoco::render::Renderer;
use crate::sim::episode::EpisodeResult;
use std::path::{Path, PathBuf};

pub use crate::sim::frames::{
    default_view, show_goal, strip, write_png, write_strip, FRAME_DT_S, FRAME_H, FRAME_W,
};

/// Runs an episode writing `frame_NNNN.png` every [`FRAME_DT_S`] and `strip.png` (5 frames
/// evenly spread over the episode, the last one included) into `dir`.
pub fn episode_with_frames(
    cfg: &Config,
    scenario: usize,
    seed: u64,
    t: TimingMode,
    dir: &Path,
) -> anyhow::Result<EpisodeResult> {
    std::fs::create_dir_all(dir)?;
    let mut agent = crate::eval::lockstep::Agent::new(cfg, scenario)?;
    agent.reset(scenario, seed)?;
    let mut r = Renderer::new(&agent.core.scene.model, FRAME_W, FRAME_H)?;
    r.set_camera(default_view(cfg));
    let mut rgb = Vec::new();
    let mut paths: Vec<PathBuf> = Vec::new();
    let mut next_t = 0.0;
    let mut err = None;
    let goal = agent.core.tracker.goal;
    let res = agent.run_episode(t, |p, data| {
        if p.episode_s + 1e-9 >= next_t && err.is_none() {
            next_t += FRAME_DT_S;
            show_goal(data, goal);
            r.render(data, &mut rgb);
            let path = dir.join(format!("frame_{:04}.png", paths.len()));
            if let Err(e) = write_png(&path, &rgb, FRAME_W, FRAME_H) {
                err = Some(e);
            }
            paths.push(path);
            eprint!(
                "\r  t {:5.1} s  frames {}  box→goal {:.3} m   ",
                p.episode_s,
                paths.len(),
                p.goal_dist_m
            );
        }
    });
    if let Some(e) = err {
        return Err(e);
    }
    write_strip(dir, &paths)?;
    Ok(res)
}
