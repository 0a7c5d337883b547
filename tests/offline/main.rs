//! The in-process tests: the library, lock-step episodes on real MuJoCo physics in virtual
//! time, the bench, tuner and shard commands, and the layout rules. One binary so CI links once;
//! the tests that need a Zenoh daemon are in `tests/daemon`.

mod adapt;
mod anneal;
mod bench_config;
mod config_hash;
mod episode;
mod foundation;
mod fuzz;
mod layout;
mod noise;
mod pages;
mod pinned;
mod planners;
mod push;
mod rate;
mod robust;
mod shard;
mod slurm;
mod task;
mod tune;
mod wire;
