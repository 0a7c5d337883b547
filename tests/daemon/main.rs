//! The tests that run `singulate run` as a daemon and talk to it over a real Zenoh session on
//! loopback (or its live view), one binary so CI links once. The daemons take the machine's
//! cores, so `common::Daemon` runs them one at a time; the in-process tests are in `tests/offline`.

mod common;

mod access;
mod catch;
mod faults;
mod goal;
mod record;
mod service;
mod strict;
mod task;
mod tls;
mod viewer;
