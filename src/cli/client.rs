//! `singulate client`: the Zenoh client commands for humans and scripts.

use super::args::{ClientCmd, Common, ParamsCmd};
use super::{parse_list, Failure};
use singulate::config::Config;

/// Sends one client command to the daemon and prints its answer.
pub fn client(cfg: Config, common: &Common, cmd: ClientCmd) -> Result<(), Failure> {
    use singulate::service::client as c;
    // Its Zenoh threads inherit this, so that a command leaves at once on a busy host; a
    // refusal (no privilege) is not worth a line on a CLI that prints only its answer.
    if let Err(e) = singulate::os::try_realtime_priority(cfg.zenoh.rt_priority) {
        tracing::debug!("zenoh.rt_priority: SCHED_FIFO refused ({e})");
    }
    let conn = c::Conn::new(&cfg, &common.listen, &common.connect);
    let r = match cmd {
        ClientCmd::Goal {
            x,
            y,
            z,
            at_episode_s,
        } => c::goal(&conn, [x, y, z], at_episode_s),
        ClientCmd::Perturb {
            body,
            force,
            torque,
            duration_s,
            pos,
            quat,
            linvel,
        } => {
            let v3 = |s: &Option<String>, w: &str| -> Result<Option<Vec<f64>>, Failure> {
                s.as_ref()
                    .map(|s| parse_list::<f64>(s, w).map_err(Failure::Usage))
                    .transpose()
            };
            c::perturb(
                &conn,
                &body,
                v3(&force, "--force")?,
                v3(&torque, "--torque")?,
                duration_s,
                v3(&pos, "--pos")?,
                v3(&quat, "--quat")?,
                v3(&linvel, "--linvel")?,
            )
        }
        ClientCmd::Reset { scenario } => c::reset(&conn, scenario),
        ClientCmd::Params {
            cmd: ParamsCmd::Get { key },
        } => c::params(&conn, key.as_deref().unwrap_or(""), &[]),
        ClientCmd::Params {
            cmd: ParamsCmd::Set { pairs },
        } => c::params(&conn, "", &pairs),
        ClientCmd::Status => c::status(&conn),
        ClientCmd::Latency { count } => c::latency(&conn, count),
    };
    r.map_err(Failure::Runtime)
}
