use singulate::*;
fn main() {
    let cfg = config::Config::default();
    let s = scene::Scene::build(&cfg.scene, 0.002).unwrap();
    let mut d = mujoco::Data::new(&s.model).unwrap();
    let args: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    sim::reset_to_start(&mut d, &s.index).unwrap();
    for a in 0..2 { let q = d.qpos_mut(); for j in 0..7 { q[s.index.arms[a].qpos[j]] = args[j]; } }
    d.forward().unwrap();
    for a in 0..2 { println!("pad {a} {:.3?} n {:.3?}", sim::pad_pos(&d,&s.index,a).as_slice(), sim::pad_normal(&d,&s.index,a).as_slice()); }
}
