//! Random local search over the right arm's joints for a collision-free posture with the pad
//! at a target position and facing up (the near arm's "ready under" posture) or down (the
//! far arm's "ready above" posture).
//! Usage: cargo run --release --example ik_search -- X Y Z Q1..Q7 [NZ]   (NZ = 1 up, -1 down)
#![allow(clippy::needless_range_loop)]
use nalgebra::Vector3;
use singulate::cell::{self, scene};
use singulate::rng;
use singulate::{config, mujoco};
fn main() {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().unwrap())
        .collect();
    let (tp, seed_q) = (
        Vector3::new(args[0], args[1], args[2]),
        args[3..10].to_vec(),
    );
    let facing = Vector3::z() * args.get(10).copied().unwrap_or(1.0);
    let cfg = config::Config::default();
    let s = scene::Scene::build(&cfg.scene, 0.002).unwrap();
    let mut d = mujoco::Data::new(&s.model).unwrap();
    cell::reset_to_start(&mut d, &s.index, 0).unwrap();
    let arm = &s.index.arms[1];
    let lim: Vec<[f64; 2]> = (0..7)
        .map(|j| {
            let jid = (0..s.model.njnt())
                .find(|&k| s.model.jnt_qposadr(k) == arm.qpos[j])
                .unwrap();
            s.model.jnt_range(jid)
        })
        .collect();
    let mut rng = rng::Rng::new(5, 0);
    let eval = |d: &mut mujoco::Data, q: &[f64]| -> (f64, usize) {
        for j in 0..7 {
            d.qpos_mut()[arm.qpos[j]] = q[j];
        }
        d.forward().unwrap();
        let p = cell::pad_pos(d, &s.index, 1);
        let n = cell::pad_normal(d, &s.index, 1);
        let nc = (0..d.ncon())
            .filter(|&i| {
                let c = d.contact(i);
                !c.excluded
                    && (s.index.geom_arm[c.geom1].is_some()
                        || s.index.geom_arm[c.geom2].is_some()
                        || c.geom1 == arm.pad_geom
                        || c.geom2 == arm.pad_geom)
            })
            .count();
        (
            (p - tp).norm() + 0.2 * (1.0 - n.dot(&facing)) + nc as f64,
            nc,
        )
    };
    let mut best = seed_q.clone();
    let (mut bc, _) = eval(&mut d, &best);
    let mut step = 0.5;
    for it in 0..20000 {
        let q: Vec<f64> = (0..7)
            .map(|j| (best[j] + step * rng.normal()).clamp(lim[j][0] + 0.05, lim[j][1] - 0.05))
            .collect();
        let (c, _) = eval(&mut d, &q);
        if c < bc {
            bc = c;
            best = q;
        }
        if it % 4000 == 3999 {
            step *= 0.5;
        }
    }
    let (c, nc) = eval(&mut d, &best);
    println!(
        "cost {c:.4} contacts {nc} pad {:.3?} normal {:.2?}\nq [{}]",
        cell::pad_pos(&d, &s.index, 1).as_slice(),
        cell::pad_normal(&d, &s.index, 1).as_slice(),
        best.iter()
            .map(|v| format!("{v:.3}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
}
