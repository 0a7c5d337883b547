//! Pictures of the scene: PNG frames rendered headless (OSMesa) every 0.2 s of simulation,
//! and a contact-sheet strip of 5 frames like the paper's Fig. 1. Lock-step episodes
//! (`crate::eval::render`) and recordings (`crate::service::replay`) render through these.

use crate::config::Config;
use crate::mujoco::render::CameraView;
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

/// Puts the green goal marker (the scene's only mocap body, placed at the unmirrored
/// `scene.goal_pos_m`) at this episode's goal. It has no contacts: nothing else changes.
pub fn show_goal(data: &mut crate::mujoco::Data, goal: [f64; 3]) {
    if let Some(m) = data.mocap_pos_mut().get_mut(0..3) {
        m.copy_from_slice(&goal);
    }
}

/// `strip.png` in `dir`: 5 of the frames in `paths`, evenly spread, the last one included.
pub fn write_strip(dir: &Path, paths: &[PathBuf]) -> anyhow::Result<()> {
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
