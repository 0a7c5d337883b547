use singulate::*;
fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let cfg = config::Config::load(None, &args[1..]).unwrap();
    let sc: usize = args[0].parse().unwrap();
    let r = agent::run_episode(&cfg, sc, cfg.planner.seed, config::TimingMode::Modeled, |p| {
        if p.replans % 20 == 0 { eprintln!("t={:.1} replans={} best={:.2} nom={:.2} eta={:.2} lam={:.3} goal={:.3}", p.episode_s, p.replans, p.report.best_cost, p.report.nominal_cost, p.report.eta, p.report.lambda, p.goal_dist_m); }
    }).unwrap();
    println!("{}", serde_json::to_string(&r).unwrap());
}
