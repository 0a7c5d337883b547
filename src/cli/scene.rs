//! `singulate scene`: writes the MJCF generated from `[scene]`, once MuJoCo has loaded it.

use super::Failure;
use anyhow::Context;
use singulate::config::Config;
use std::path::Path;

/// Generates the scene's MJCF, checks that MuJoCo compiles it, and writes it to `write`.
pub fn scene(cfg: &Config, write: &Path) -> Result<(), Failure> {
    let xml = singulate::cell::scene::mjcf(&cfg.scene, cfg.scene.timestep_s);
    singulate::mujoco::Model::from_xml_str(&xml).map_err(|e| Failure::Runtime(e.into()))?;
    std::fs::write(write, xml).with_context(|| format!("writing {}", write.display()))?;
    eprintln!("wrote {}", write.display());
    Ok(())
}
