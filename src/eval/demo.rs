//! `singulate demo`: the realtime plant alone, tracking a scripted pose plan (approach
//! the focus box, touch it with both pads), printing tracking error and tick lateness.

use crate::config::Config;
use crate::plan::pose::{PadTarget, KNOT_DIM, POSE_DIM};
use crate::plan::spline::Plan;
use crate::sim::{spawn_realtime, PlanSlot, PlantCore, RealtimeOptions, Snapshot, SnapshotLink};
use nalgebra::Vector3;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

/// The scripted plan: both pads approach the focus box's free sides, then touch it.
pub fn scripted_plan(cfg: &Config, core: &PlantCore) -> Plan {
    let idx = &core.scene.index;
    let focus = core.tracker.scenario;
    let b = crate::cell::box_pos(&core.data, idx, focus);
    let h = idx.box_size_m / 2.0;
    let home = core.hold_target();
    let mut knots: Vec<(f64, [f64; KNOT_DIM])> = vec![(0.0, home)];
    let sign = if b.y > cfg.scene.pallet_pos_m[1] {
        1.0
    } else {
        -1.0
    };
    let mk = |above: f64, side: f64| {
        let mut t = home;
        // Far pad above the box facing down; near pad at the box's outer side facing in.
        let far = if sign > 0.0 { 0 } else { 1 };
        let near = 1 - far;
        let down = if far == 0 {
            -std::f64::consts::FRAC_PI_2
        } else {
            std::f64::consts::FRAC_PI_2
        };
        PadTarget {
            pos_m: Vector3::new(b.x, b.y, b.z + h + above),
            rotvec: Vector3::new(down, 0.0, 0.0),
        }
        .write(&mut t[far * POSE_DIM..]);
        PadTarget {
            pos_m: Vector3::new(b.x, b.y + sign * (h + side), b.z),
            rotvec: Vector3::zeros(),
        }
        .write(&mut t[near * POSE_DIM..]);
        t
    };
    knots.push((1.5, mk(0.08, 0.08)));
    knots.push((2.5, mk(0.005, 0.005)));
    knots.push((3.0, mk(-0.002, -0.002)));
    Plan {
        times: knots.iter().map(|k| k.0).collect(),
        values: knots.iter().flat_map(|k| k.1).collect(),
        interp: crate::config::Interpolation::Linear,
    }
}

/// Runs the demo for `duration_s` of wall time.
pub fn run(cfg: &Config, duration_s: f64) -> anyhow::Result<()> {
    let core = PlantCore::new(cfg, cfg.episode.scenario)?;
    let plan = scripted_plan(cfg, &core);
    let slot = Arc::new(PlanSlot::new(plan));
    let (_cmd_tx, cmd_rx) = crossbeam_channel::bounded(64);
    let (ev_tx, ev_rx) = crossbeam_channel::bounded(1024);
    let mut tmpl = Snapshot::default();
    tmpl.fill(&core, 0);
    let link = SnapshotLink::new(4, &tmpl);
    let period = Duration::from_secs_f64(1.0 / cfg.plant.rate_hz);
    let ticks = (duration_s * cfg.plant.rate_hz) as u64;
    let rt = spawn_realtime(
        core,
        slot,
        cmd_rx,
        link.clone(),
        None,
        ev_tx,
        RealtimeOptions {
            period,
            spin: Duration::from_secs_f64(cfg.plant.spin_s),
            state_every: 5,
            max_plan_age_s: f64::INFINITY,
            max_ticks: Some(ticks),
            auto_reset: false,
            lockstep: None,
            timing: "realtime",
            rt_priority: cfg.plant.rt_priority,
            record: None,
        },
    )?;
    eprintln!(
        "demo: plant at {} Hz for {duration_s} s tracking a scripted approach of box {}",
        cfg.plant.rate_hz, cfg.episode.scenario
    );
    while !rt.handle.is_finished() {
        if let Some(s) = link.latest(Duration::from_millis(500)) {
            eprint!("\r  t {:5.2} s  tick {:6}  ", s.time_s, s.tick);
            link.recycle(s);
        }
    }
    let (core, hist) = rt
        .handle
        .join()
        .map_err(|_| anyhow::anyhow!("plant thread panicked"))?;
    eprintln!();
    for e in ev_rx.try_iter() {
        if let crate::sim::PlantEvent::Fault(f) = e {
            eprintln!("fault: {f}");
        }
    }
    let out = serde_json::json!({
        "ticks": rt.stats.ticks.load(Ordering::Relaxed),
        "missed_ticks": rt.stats.missed.load(Ordering::Relaxed),
        "tick_lateness_s": {"p50": hist.quantile_s(0.5), "p99": hist.quantile_s(0.99), "max": hist.max_s()},
        "tracking_error_m": [core.tracking[0].pos_m, core.tracking[1].pos_m],
        "tracking_error_deg": [core.tracking[0].rot_rad.to_degrees(), core.tracking[1].rot_rad.to_degrees()],
        "sim_time_s": core.data.time(),
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}
