//! Episode pictures: PNG frames rendered headless (OSMesa) every 0.2 s of simulation, and a
//! contact-sheet strip of 5 frames like the paper's Fig. 1.

use crate::config::{Config, TimingMode};
use crate::mujoco::render::{CameraView, Renderer};
use crate::sim::episode::EpisodeResult;
use std::path::{Path, PathBuf};

/// Frame size (px).
pub const FRAME_W: usize = 640;
/// Frame height (px).
pub const FRAME_H: usize = 480;
/// Simulation time between frames (s).
pub const FRAME_DT_S: f64 = 0.2;

/// The default view: from +x, slightly above, looking at the layer.
pub fn default_view(cfg: &Config) -> CameraView {
    let p = cfg.scene.pallet_pos_m;
    CameraView {
        lookat: [p[0], p[1], p[2] + 0.35],
        distance: 1.25,
        azimuth: 180.0,
        elevation: -12.0,
    }
}

/// Writes an RGB image as PNG.
pub fn write_png(path: &Path, rgb: &[u8], w: usize, h: usize) -> anyhow::Result<()> {
    let f = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut e = png::Encoder::new(f, w as u32, h as u32);
    e.set_color(png::ColorType::Rgb);
    e.set_depth(png::BitDepth::Eight);
    e.write_header()?.write_image_data(rgb)?;
    Ok(())
}

/// A horizontal strip of frames, each downscaled by 2.
pub fn strip(frames: &[Vec<u8>], w: usize, h: usize) -> (Vec<u8>, usize, usize) {
    let (sw, sh) = (w / 2, h / 2);
    let total_w = sw * frames.len();
    let mut out = vec![0u8; total_w * sh * 3];
    for (i, f) in frames.iter().enumerate() {
        for y in 0..sh {
            for x in 0..sw {
                for c in 0..3 {
                    let px = |yy: usize, xx: usize| f[(yy * w + xx) * 3 + c] as u32;
                    let v = (px(2 * y, 2 * x)
                        + px(2 * y + 1, 2 * x)
                        + px(2 * y, 2 * x + 1)
                        + px(2 * y + 1, 2 * x + 1))
                        / 4;
                    out[(y * total_w + i * sw + x) * 3 + c] = v as u8;
                }
            }
        }
    }
    (out, total_w, sh)
}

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

/// Puts the green goal marker (the scene's only mocap body, placed at the unmirrored
/// `scene.goal_pos_m`) at this episode's goal. It has no contacts: nothing else changes.
fn show_goal(data: &mut crate::mujoco::Data, goal: [f64; 3]) {
    if let Some(m) = data.mocap_pos_mut().get_mut(0..3) {
        m.copy_from_slice(&goal);
    }
}

/// `strip.png` in `dir`: 5 of the frames in `paths`, evenly spread, the last one included.
fn write_strip(dir: &Path, paths: &[PathBuf]) -> anyhow::Result<()> {
    if paths.is_empty() {
        return Ok(());
    }
    let n = paths.len();
    let mut frames = Vec::new();
    for i in (0..5).map(|i| i * (n - 1) / 4) {
        let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&paths[i])?));
        let mut reader = dec.read_info()?;
        let mut buf = vec![0; reader.output_buffer_size()];
        reader.next_frame(&mut buf)?;
        frames.push(buf);
    }
    let (s, w, h) = strip(&frames, FRAME_W, FRAME_H);
    write_png(&dir.join("strip.png"), &s, w, h)
}

/// One stretch of a recording between resets: the plant's time restarts at each reset.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Segment {
    /// First recorded tick.
    pub first_tick: u64,
    /// Plant time at its first and last recorded state (s).
    pub start_s: f64,
    /// See `start_s`.
    pub end_s: f64,
}

/// The segments of a recording's plant states, split where the plant time goes back.
pub fn segments(rec: &crate::service::replay::Recording) -> Vec<Segment> {
    let mut out: Vec<Segment> = Vec::new();
    let mut prev = f64::NEG_INFINITY;
    for b in &rec.states {
        for (i, &t) in b.time_s.iter().enumerate() {
            match out.last_mut() {
                Some(seg) if t >= prev => seg.end_s = t,
                _ => out.push(Segment {
                    first_tick: b.first_tick + i as u64,
                    start_s: t,
                    end_s: t,
                }),
            }
            prev = t;
        }
    }
    out
}

/// Renders the recorded plant states of segment `segment` between `from_s` and `to_s` (its
/// plant time) as `frame_NNNN.png` every [`FRAME_DT_S`] and `strip.png` in `dir`, from the
/// recorded `qpos` alone (kinematics only, no re-simulation). Returns the frames written.
pub fn recording_frames(
    rec: &crate::service::replay::Recording,
    segment: usize,
    from_s: f64,
    to_s: f64,
    dir: &Path,
) -> anyhow::Result<usize> {
    let segs = segments(rec);
    let seg = *segs.get(segment).ok_or_else(|| {
        anyhow::anyhow!(
            "segment {segment}: the recording has {} (0..{})",
            segs.len(),
            segs.len().saturating_sub(1)
        )
    })?;
    anyhow::ensure!(
        from_s <= to_s && from_s <= seg.end_s && to_s >= seg.start_s,
        "--from {from_s} --to {to_s}: outside segment {segment} ({:.2}..{:.2} s)",
        seg.start_s,
        seg.end_s
    );
    std::fs::create_dir_all(dir)?;
    let core = crate::sim::PlantCore::new(&rec.cfg, rec.info.scenario as usize)?;
    let mut data = crate::mujoco::Data::new(&core.scene.model)?;
    // The recorded scenario's goal (a goal a client set later is not in the states).
    show_goal(&mut data, core.tracker.goal);
    let mut r = Renderer::new(&core.scene.model, FRAME_W, FRAME_H)?;
    r.set_camera(default_view(&rec.cfg));
    let (mut rgb, mut paths) = (Vec::new(), Vec::<PathBuf>::new());
    let mut next_t = from_s;
    let mut prev = f64::NEG_INFINITY;
    let mut seg_no = usize::MAX;
    for b in &rec.states {
        let nq = b.nq as usize;
        anyhow::ensure!(
            nq == data.qpos().len(),
            "the recorded nq ({nq}) is not this model's ({})",
            data.qpos().len()
        );
        for (i, &t) in b.time_s.iter().enumerate() {
            if t < prev || seg_no == usize::MAX {
                seg_no = seg_no.wrapping_add(1);
                next_t = from_s;
            }
            prev = t;
            if seg_no != segment || t + 1e-9 < next_t || t > to_s + 1e-9 {
                continue;
            }
            next_t += FRAME_DT_S;
            data.qpos_mut()
                .copy_from_slice(&b.qpos[i * nq..(i + 1) * nq]);
            data.set_time(t);
            data.forward()?;
            r.render(&mut data, &mut rgb);
            let path = dir.join(format!("frame_{:04}.png", paths.len()));
            write_png(&path, &rgb, FRAME_W, FRAME_H)?;
            paths.push(path);
        }
    }
    write_strip(dir, &paths)?;
    Ok(paths.len())
}
