//! The Slurm templates of `scripts/slurm/` run on a real Slurm: a single-node cluster the
//! test starts ([`cluster::Cluster`]) runs a sharded sweep as an array with the merge as a
//! dependent job, and a tuning run as array tasks sharing one directory with one task
//! cancelled part way and resubmitted; each ends equal to the same run done locally. The
//! job states, tables and best trials are printed (`--nocapture` shows them).

mod cluster;

use cluster::{Cluster, JobState};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// One Slurm test at a time: each starts a cluster of its own, and both would share the
/// machine's CPUs.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// The build under test, copied into the cluster's directory once per test, so that the
/// local run and every job run the same binary even if the shared target directory's is
/// rebuilt meanwhile.
fn binary(c: &Cluster) -> String {
    let copy = c.dir.join("singulate");
    std::fs::copy(env!("CARGO_BIN_EXE_singulate"), &copy).unwrap();
    copy.display().to_string()
}

/// The jobs' output files in `dir` (their last lines), for a failure's message.
fn outputs(dir: &Path) -> String {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return String::new();
    };
    let mut files: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
    files.retain(|p| p.extension().is_some_and(|x| x == "out" || x == "err"));
    files.sort();
    files
        .iter()
        .map(|f| format!("--- {}:\n{}", f.display(), cluster::tail(f)))
        .collect::<Vec<_>>()
        .join("\n")
}

fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scripts/slurm")
        .join(name)
}

/// `singulate ARGS` run locally from the checkout: its stdout.
fn local(bin: &str, args: &[&str]) -> String {
    Cluster::run(
        Command::new(bin)
            .args(args)
            .current_dir(env!("CARGO_MANIFEST_DIR")),
    )
}

fn print_states(what: &str, jobs: &[JobState]) {
    eprintln!("{what}:");
    for j in jobs {
        eprintln!("  {}", j.line);
    }
}

/// A results file's lines as JSON, without what depends on the host or the wall clock,
/// sorted: (episode rows, summary lines).
fn rows(path: &Path) -> (Vec<String>, Vec<String>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let (mut eps, mut sums) = (Vec::new(), Vec::new());
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let mut v: Value = serde_json::from_str(line).unwrap();
        let o = v.as_object_mut().unwrap();
        o.remove("wall_s");
        o.remove("host_cores");
        let summary = o.get("summary").and_then(Value::as_bool) == Some(true);
        if summary { &mut sums } else { &mut eps }.push(v.to_string());
    }
    eps.sort();
    sums.sort();
    (eps, sums)
}

#[test]
fn slurm_sweep_array_merges_to_the_local_table() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let t0 = Instant::now();
    let mut c = Cluster::start("sweep");
    eprintln!("cluster up in {:.1} s", t0.elapsed().as_secs_f64());
    let bin = binary(&c);
    // 2 planners × 2 scenarios × 1 episode of 1 s, in 4 shards of one episode each.
    let flags = [
        "--planner",
        "ps,mppi",
        "--scenarios",
        "0,1",
        "--episodes",
        "1",
        "--seed",
        "1",
        "--set",
        "episode.duration_s=1",
        "-q",
    ];
    let results = c.dir.join("results");
    let out = Cluster::run(
        c.cmd(script("submit-sweep.sh").to_str().unwrap())
            .env("SINGULATE", &bin)
            .env("SBATCH_ARGS", "--cpus-per-task=1")
            .arg("4")
            .arg(&results)
            .args(flags),
    );
    let id = |k: &str| {
        out.lines()
            .find_map(|l| l.strip_prefix(&format!("{k}=")))
            .unwrap_or_else(|| panic!("submit-sweep.sh printed no {k}= line:\n{out}"))
            .to_string()
    };
    let (sweep, merge) = (id("sweep"), id("merge"));
    eprintln!("submitted: sweep array {sweep}, merge {merge} (afterok:{sweep})");
    // The same sweep, unsharded, here (while the cluster works; modeled timing does not
    // depend on the load).
    let local_out = c.dir.join("local.jsonl");
    let mut args = vec!["bench"];
    args.extend(flags);
    args.extend(["--jobs", "1", "--out", local_out.to_str().unwrap()]);
    let local_table = local(&bin, &args);
    let jobs = c.wait_done(&[&sweep, &merge], Duration::from_secs(90));
    print_states("job states (scontrol show job)", &jobs);
    let tasks = jobs
        .iter()
        .filter(|j| j.name.starts_with(&format!("{sweep}_")))
        .count();
    assert_eq!(tasks, 4, "four array tasks: {jobs:?}");
    assert!(
        jobs.iter().all(|j| j.state == "COMPLETED"),
        "every task and the merge completed: {jobs:?}\n{}",
        outputs(&results)
    );
    let merged_table = std::fs::read_to_string(results.join("table.md")).unwrap();
    eprintln!("merged on Slurm (4 shards):\n{merged_table}local, unsharded:\n{local_table}");
    let (m_eps, m_sums) = rows(&results.join("all.jsonl"));
    let (l_eps, l_sums) = rows(&local_out);
    assert_eq!(m_eps.len(), 4, "every episode once");
    assert_eq!(
        m_eps, l_eps,
        "the merged episodes equal the local ones, field for field"
    );
    assert_eq!(m_sums, l_sums, "the same summary lines");
    assert_eq!(merged_table, local_table, "the same table");
    let left = c.stop();
    assert!(
        left.is_empty(),
        "still running after the cluster stopped: {left:?}"
    );
    eprintln!("slurm sweep test: {:.1} s", t0.elapsed().as_secs_f64());
    let _ = std::fs::remove_dir_all(&c.dir);
}

/// A trial's (generation, index).
type TrialKey = (u64, u64);

/// The trials of a tuning directory by (generation, index), without what differs between
/// equal runs (wall time, which shard), and how many lines each (generation, index) has.
fn trials(dir: &Path) -> (BTreeMap<TrialKey, Value>, BTreeMap<TrialKey, usize>) {
    let (mut out, mut count) = (BTreeMap::new(), BTreeMap::new());
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        if !(name.starts_with("trials") && name.ends_with(".jsonl")) {
            continue;
        }
        for line in std::fs::read_to_string(&p).unwrap().lines().skip(1) {
            let Ok(v) = serde_json::from_str::<Value>(line) else {
                continue; // a line cut short by the cancel (the tuner drops it too)
            };
            let key = (
                v["generation"].as_u64().unwrap(),
                v["index"].as_u64().unwrap(),
            );
            *count.entry(key).or_insert(0) += 1;
            out.insert(key, strip_trial(v));
        }
    }
    (out, count)
}

fn strip_trial(mut v: Value) -> Value {
    let o = v.as_object_mut().unwrap();
    o.remove("wall_s");
    o.remove("shard");
    v
}

/// Complete trial lines in a shard's trial file.
fn logged(file: &Path) -> usize {
    let text = std::fs::read_to_string(file).unwrap_or_default();
    let complete = text.rfind('\n').map_or(0, |i| i + 1);
    text[..complete].lines().count().saturating_sub(1)
}

#[test]
fn slurm_tune_array_resumes_to_the_same_best() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let t0 = Instant::now();
    let mut c = Cluster::start("tune");
    eprintln!("cluster up in {:.1} s", t0.elapsed().as_secs_f64());
    let bin = binary(&c);
    // 2 generations of 4 trials over 2 values, one 1-s episode each: 4 trials per shard.
    let flags = [
        "--param",
        "planner.sigma1=0.02:0.04",
        "--param",
        "cost.weights.bring=1:10:log",
        "--trials",
        "8",
        "--popsize",
        "4",
        "--episodes",
        "1",
        "--scenarios",
        "0",
        "--set",
        "episode.duration_s=1",
        "-q",
    ];
    let (shared, logs) = (c.dir.join("tune"), c.dir.join("logs"));
    std::fs::create_dir_all(&logs).unwrap();
    let tune = script("tune.sbatch");
    let submit = |c: &Cluster, array: &str, shards: &str| {
        let mut args = vec![
            format!("--array={array}"),
            "--cpus-per-task=1".into(),
            format!("--export=ALL,SHARDS={shards},SINGULATE={bin}"),
            format!("--output={}/tune-%A_%a.out", logs.display()),
            format!("--error={}/tune-%A_%a.err", logs.display()),
            tune.display().to_string(),
            shared.display().to_string(),
        ];
        args.extend(flags.iter().map(|s| s.to_string()));
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        c.sbatch(&args)
    };
    let array = submit(&c, "0-1", "2");
    eprintln!(
        "submitted: tune array {array} (2 tasks on {})",
        shared.display()
    );
    // Cancel task 1 once it has logged its first trial (0.1), while it evaluates 0.3.
    let mine = shared.join("trials.shard1of2.jsonl");
    let deadline = Instant::now() + Duration::from_secs(60);
    while logged(&mine) < 1 {
        assert!(
            Instant::now() < deadline,
            "task 1 logged no trial in 60 s:\n{}",
            c.logs()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    Cluster::run(c.cmd("scancel").arg(format!("{array}_1")));
    let cancelled = c.wait_done(&[&format!("{array}_1")], Duration::from_secs(30));
    let at_cancel = logged(&mine);
    print_states("task 1 cancelled (scontrol show job)", &cancelled);
    eprintln!("task 1 had logged {at_cancel} of its 4 trials");
    assert_eq!(cancelled[0].state, "CANCELLED", "{cancelled:?}");
    assert!(
        (1..4).contains(&at_cancel),
        "task 1 was cancelled part way: {at_cancel} of its 4 trials logged"
    );
    let task0 = c.jobs(&format!("{array}_0"));
    print_states("task 0 meanwhile (waiting on task 1's trials)", &task0);
    // The uninterrupted run, here, while task 0 waits.
    let local_dir = c.dir.join("local");
    let mut args = vec!["tune"];
    args.extend(flags);
    args.extend(["--out", local_dir.to_str().unwrap()]);
    let local_best = local(&bin, &args);
    // Task 1 again, alone (hence SHARDS=2): it keeps its trials and evaluates the rest.
    let again = submit(&c, "1", "2");
    eprintln!("resubmitted task 1 as {again}");
    let jobs = c.wait_done(&[&array, &again], Duration::from_secs(90));
    print_states("job states (scontrol show job)", &jobs);
    for j in &jobs {
        let want = if j.name == format!("{array}_1") {
            "CANCELLED"
        } else {
            "COMPLETED"
        };
        assert_eq!(j.state, want, "{}\n{}", j.line, outputs(&logs));
    }
    check_tune_result(&shared, &local_dir, &local_best, &logs, at_cancel);
    let left = c.stop();
    assert!(
        left.is_empty(),
        "still running after the cluster stopped: {left:?}"
    );
    eprintln!("slurm tune test: {:.1} s", t0.elapsed().as_secs_f64());
    let _ = std::fs::remove_dir_all(&c.dir);
}

/// The resumed run's log, best trial and best.toml equal the uninterrupted local run's.
fn check_tune_result(shared: &Path, local_dir: &Path, local_best: &str, logs: &Path, cut: usize) {
    let (resumed, count) = trials(shared);
    let (whole, _) = trials(local_dir);
    assert_eq!(resumed.len(), 8, "every trial logged: {:?}", resumed.keys());
    assert!(
        count.values().all(|n| *n == 1),
        "no trial evaluated twice (task 1 had {cut} before the cancel): {count:?}"
    );
    assert_eq!(
        resumed, whole,
        "the same trials, point for point and score for score"
    );
    let want = strip_trial(serde_json::from_str(local_best.trim()).unwrap());
    // Each finished task prints the best trial (its .out holds stdout only).
    let mut printed = 0;
    for e in std::fs::read_dir(logs).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "out") {
            let text = std::fs::read_to_string(&p).unwrap();
            if let Some(line) = text.lines().last() {
                let got = strip_trial(serde_json::from_str(line).unwrap());
                assert_eq!(got, want, "{}", p.display());
                printed += 1;
            }
        }
    }
    assert_eq!(
        printed, 2,
        "task 0 and the resubmitted task 1 printed the best trial"
    );
    let best = std::fs::read_to_string(shared.join("best.toml")).unwrap();
    let local = std::fs::read_to_string(local_dir.join("best.toml")).unwrap();
    assert_eq!(best, local, "best.toml byte for byte");
    eprintln!(
        "resumed on Slurm: {}\nuninterrupted:    {}",
        best.lines().next().unwrap(),
        local.lines().next().unwrap()
    );
    eprintln!("best trial (both): {want}");
}
