//! The node's run: what it runs with (its topics, frames and settings, read
//! from its arguments and parameters), and the estimator on the main thread,
//! its inbox driving the runtime that runs the node's side of ROS.

mod master;
pub(super) mod params;
mod publish;
mod session;
pub(super) mod stats;

use crate::Cli;
use anyhow::Context;
use duckiebot_ros::live::{self, Msg, Published, Settings};
use duckiebot_ros::names::{Resolver, RosArgs};
use duckiebot_ros::params::{NAMES as PARAMS, Params, settings};
use master::server_param;
use params::usage;
use session::manage;
use stats::ToNode;
use std::collections::HashMap;
use std::sync::mpsc::RecvTimeoutError;
use std::time::Duration;
use tokio::sync::{mpsc, watch};

/// The topics and frames.
#[derive(Debug, Clone)]
struct Topics {
    ticks: [String; 2],
    /// The robot file's encoder resolution, ticks per revolution (the
    /// messages' is checked against it).
    resolution: u32,
    /// The IMU's candidate topics (none: wheels only).
    imu: Vec<String>,
    odom: String,
    frame: String,
    child: String,
    tf: bool,
}

async fn setup(cli: Cli) -> anyhow::Result<Setup> {
    let args = RosArgs::parse(cli.ros).map_err(usage)?;
    let master = args
        .master
        .clone()
        .or_else(|| std::env::var("ROS_MASTER_URI").ok())
        .ok_or_else(|| {
            usage("ROS_MASTER_URI is not set (nor __master:=): where is the ROS master?")
        })?;
    if !master.starts_with("http://") || master.len() <= "http://".len() {
        return Err(usage(format!(
            "the ROS master's URI must be http://HOST:PORT, got '{master}'"
        )));
    }
    if args.host.is_some() {
        // (Setting the environment is unsafe code in Rust 2024, which the
        // workspace forbids; the ROS client reads the variables itself.)
        return Err(usage(
            "__hostname/__ip are not supported: set ROS_HOSTNAME or ROS_IP",
        ));
    }
    let robot =
        duckiebot_io::names::Names::given_or_env(args.params.get("veh").map(String::as_str))
            .map_err(|e| usage(format!("~veh: {e}")))?;
    let veh = robot.veh().to_owned();
    let ns = args
        .ns
        .clone()
        .or_else(|| std::env::var("ROS_NAMESPACE").ok())
        .unwrap_or_else(|| format!("/{veh}"));
    let name = args
        .name
        .clone()
        .unwrap_or_else(|| duckiebot_io::names::NODE.into());
    let names = Resolver::new(&ns, &name, &args.remaps).map_err(usage)?;
    for key in args.params.keys() {
        if !PARAMS.contains(&key.as_str()) {
            return Err(usage(format!(
                "unknown parameter _{key} (see --help for the list)"
            )));
        }
    }
    let http = reqwest::Client::new();
    let mut server = HashMap::new();
    // (One call first: a master that does not answer costs 2 s, not 2 s
    // per parameter.)
    if server_param(&http, &master, &names.node, "/run_id")
        .await
        .is_some()
    {
        for key in PARAMS {
            let full = names.resolve(&format!("~{key}"));
            if let Some(v) = server_param(&http, &master, &names.node, &full).await {
                server.insert(key.to_string(), v);
            }
        }
    } else {
        eprintln!(
            "duckiebot-node: warning: no answer from the master's parameter server at {master}: parameters from the command line and the defaults"
        );
    }
    let params = Params {
        given: args.params.clone(),
        server,
    };
    let (settings, said) = settings(&params, &veh).map_err(usage)?;
    for line in said {
        eprintln!("duckiebot-node: {line}");
    }
    let (frame, child) = params.frames(&robot).map_err(usage)?;
    use duckiebot_io::names::{IMU, IMU_OLD, LEFT_TICKS, RIGHT_TICKS};
    // Today's IMU topic and the older name, both heard (remapped, if so,
    // each on its own); the first to deliver is the IMU.
    let mut imu = vec![names.resolve(IMU), names.resolve(IMU_OLD)];
    imu.dedup();
    let topics = Topics {
        ticks: [names.resolve(LEFT_TICKS), names.resolve(RIGHT_TICKS)],
        resolution: settings.config.params.ticks_per_revolution,
        imu: if settings.fusion.is_some() {
            imu
        } else {
            Vec::new()
        },
        odom: names.resolve(&format!("~{}", duckiebot_io::names::ODOM)),
        frame,
        child,
        tf: params.flag("publish_tf", true).map_err(usage)?,
    };
    eprintln!(
        "duckiebot-node: {} reads {} and {}{}, publishes {} ({} → {}{})",
        names.node,
        topics.ticks[0],
        topics.ticks[1],
        match topics.imu.as_slice() {
            [] => String::new(),
            [one] => format!(" and {one}"),
            [now, old, ..] => format!(" and {now} (or {old}, its older name)"),
        },
        topics.odom,
        topics.frame,
        topics.child,
        if topics.tf { ", and on /tf" } else { "" }
    );
    Ok(Setup {
        master,
        names,
        topics,
        http,
        settings,
    })
}

/// What the node runs with, read from its arguments and parameters.
struct Setup {
    master: String,
    names: Resolver,
    topics: Topics,
    http: reqwest::Client,
    settings: Settings,
}

/// The estimator on this thread, waiting on a channel: while it waits the
/// runtime runs the ROS client (subscribers, publishers, the master's
/// calls), so that a message goes from the socket to the estimate and out
/// on one thread, without a hand-over between threads.
pub(super) fn run(cli: Cli, rt: &tokio::runtime::Runtime) -> anyhow::Result<()> {
    // SIGINT and SIGTERM from the start (a master that does not answer
    // must not make the node deaf to them).
    let (stop_tx, stop_rx) = watch::channel(false);
    {
        use tokio::signal::unix::{SignalKind, signal};
        let _runtime = rt.enter();
        let mut int = signal(SignalKind::interrupt()).context("SIGINT")?;
        let mut term = signal(SignalKind::terminate()).context("SIGTERM")?;
        rt.spawn(async move {
            tokio::select! { _ = int.recv() => {}, _ = term.recv() => {} }
            let _ = stop_tx.send(true);
        });
    }
    let mut stop = stop_rx.clone();
    let setup = rt.block_on(async {
        tokio::select! {
            s = setup(cli) => s.map(Some),
            _ = stop.changed() => Ok(None),
        }
    })?;
    let Some(Setup {
        master,
        names,
        topics,
        http,
        settings,
    }) = setup
    else {
        return Ok(());
    };
    let (tx, rx) = mpsc::channel::<Msg>(10_000);
    let (out_tx, out_rx) = mpsc::unbounded_channel::<Published>();
    let manager = rt.spawn(manage(master, names, topics, http, tx, out_rx, stop_rx));
    let mut report = ToNode {
        out: out_tx,
        warned: HashMap::new(),
    };
    live::run(TokioInbox { rt, rx, ready: 0 }, &settings, &mut report);
    // (Its estimates all sent: the publisher ends once they are out.)
    drop(report);
    let stats = rt.block_on(manager)?;
    if stats.latency.n == 0 {
        eprintln!("duckiebot-node: no estimates published");
    } else {
        eprintln!(
            "duckiebot-node: {} estimates published; from the arrival of the message that released each: {}; from the arrival of its own message: {}",
            stats.latency.n,
            stats.latency.summary(),
            stats.age.summary()
        );
    }
    Ok(())
}

/// The estimator's inbox: waiting on it drives the runtime.
struct TokioInbox<'a> {
    rt: &'a tokio::runtime::Runtime,
    rx: mpsc::Receiver<Msg>,
    /// Messages taken in a row without letting the runtime run.
    ready: u32,
}

impl live::Inbox for TokioInbox<'_> {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Msg, RecvTimeoutError> {
        // Queued messages first, but let the publisher run every few.
        if self.ready < 8 {
            match self.rx.try_recv() {
                Ok(m) => {
                    self.ready += 1;
                    return Ok(m);
                }
                Err(mpsc::error::TryRecvError::Disconnected) => {
                    return Err(RecvTimeoutError::Disconnected);
                }
                Err(mpsc::error::TryRecvError::Empty) => {}
            }
        }
        self.ready = 0;
        let rx = &mut self.rx;
        self.rt.block_on(async {
            tokio::task::yield_now().await;
            match tokio::time::timeout(timeout, rx.recv()).await {
                Ok(Some(m)) => Ok(m),
                Ok(None) => Err(RecvTimeoutError::Disconnected),
                Err(_) => Err(RecvTimeoutError::Timeout),
            }
        })
    }
}
