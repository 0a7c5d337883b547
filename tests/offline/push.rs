//! The second task (`config/push.toml`, `src/task/push/`) runs through the same agent and
//! lock-step episodes as the singulation: nothing but its folder and one line of
//! `task::build` knows it, and it plans with its own terms.

use singulate::config::{Config, TimingMode};
use singulate::eval::lockstep::LockStep;
use singulate::task::push::{PushTask, TERM_NAMES};
use std::path::Path;

fn push_task(run: &LockStep) -> &PushTask {
    run.agent
        .task
        .as_any()
        .downcast_ref::<PushTask>()
        .expect("episode.task = \"push\" builds the push task")
}

#[test]
fn the_push_task_plans_with_its_own_terms_through_the_shared_agent() {
    let over = [
        "episode.duration_s=5".to_string(),
        "planner.workers=2".into(),
    ];
    let cfg = Config::load(Some(Path::new("config/push.toml")), &over).unwrap();
    let mut run = LockStep::new(&cfg, 0).unwrap();
    run.reset(0, 1).unwrap();
    assert!(run.cost().is_none(), "not the singulation's cost");
    let task = push_task(&run);
    // The referee's goal is the task's goal: 7 cm out from the box's rest position.
    assert_eq!(task.cost.goal, run.core.tracker.goal);
    let reach0 = task.cost.terms(&run.core.data)[1];
    let r = run.run_episode(TimingMode::Modeled, |_, _| {});
    assert!(r.replans > 20, "{} replans in 5 s", r.replans);
    let names: Vec<&str> = run.agent.telemetry().iter().map(|(n, _)| *n).collect();
    assert_eq!(names, TERM_NAMES);
    // The planner, scoring the push terms, brings the pushing pad towards the box top (it
    // closed 0.168 m to 0.088 m in these 5 s when this test was written).
    let reach = push_task(&run).cost.terms(&run.core.data)[1];
    assert!(
        reach < 2.0 / 3.0 * reach0,
        "pusher pad to the box top: {reach0:.3} m at the start, {reach:.3} m after 5 s"
    );
}

#[test]
fn an_unknown_task_is_refused_naming_the_key_and_the_known_tasks() {
    let cfg = Config::load(None, &["episode.task=\"stack\"".into()]).unwrap();
    let e = LockStep::new(&cfg, 0).err().expect("no task named stack");
    let text = e.to_string();
    assert!(text.contains("episode.task = \"stack\""), "{text}");
    assert!(text.contains("singulation, push"), "{text}");
    let e = Config::load(None, &["episode.task=\"Stack it\"".into()]).unwrap_err();
    assert!(e.to_string().contains("episode.task"), "{e}");
}
