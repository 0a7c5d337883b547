use singulate::*;
fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let sets: Vec<String> = args.iter().filter(|a| a.contains('=')).cloned().collect();
    let q: Vec<f64> = args.iter().filter(|a| !a.contains('=')).map(|a| a.parse().unwrap()).collect();
    let cfg = config::Config::load(None, &sets).unwrap();
    let s = scene::Scene::build(&cfg.scene, 0.002).unwrap();
    let mut d = mujoco::Data::new(&s.model).unwrap();
    sim::reset_to_start(&mut d, &s.index).unwrap();
    for a in 0..2 { let qq = d.qpos_mut(); for j in 0..7 { qq[s.index.arms[a].qpos[j]] = q[j]; } }
    d.forward().unwrap();
    for a in 0..2 { println!("pad {a} {:.3?} n {:.3?}", sim::pad_pos(&d,&s.index,a).as_slice(), sim::pad_normal(&d,&s.index,a).as_slice()); }
    let mut n = 0; for i in 0..d.ncon() { let c = d.contact(i); if !c.excluded { n += 1; println!("contact {} {}", s.model.name(mujoco::ObjKind::Geom, c.geom1), s.model.name(mujoco::ObjKind::Geom, c.geom2)); } }
    println!("{n} contacts");
}
