//! Zenoh clients.
#![allow(missing_docs)]
pub struct Conn;
impl Conn { pub fn new(_c: &crate::config::Config, _l: &[String], _k: &[String]) -> Conn { Conn } }
fn ni() -> anyhow::Result<()> { anyhow::bail!("`singulate client` is not yet implemented") }
pub fn goal(_c: &Conn, _g: [f64; 3]) -> anyhow::Result<()> { ni() }
#[allow(clippy::too_many_arguments)]
pub fn perturb(_c: &Conn, _b: &str, _f: Option<Vec<f64>>, _t: Option<Vec<f64>>, _d: f64, _p: Option<Vec<f64>>, _q: Option<Vec<f64>>, _v: Option<Vec<f64>>) -> anyhow::Result<()> { ni() }
pub fn reset(_c: &Conn, _s: Option<u32>) -> anyhow::Result<()> { ni() }
pub fn params(_c: &Conn, _k: &str, _p: &[String]) -> anyhow::Result<()> { ni() }
pub fn status(_c: &Conn) -> anyhow::Result<()> { ni() }
pub fn latency(_c: &Conn, _n: usize) -> anyhow::Result<()> { ni() }
