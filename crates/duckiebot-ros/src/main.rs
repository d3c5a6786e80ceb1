//! `duckiebot-node`: duckiebot's odometry as a ROS 1 node (MODEL.md §13).
//! Reads the two wheel-encoder topics (and the IMU's), publishes
//! `nav_msgs/Odometry` and the odom → base transform, with the numbers of
//! `duckiebot odometry` on the same messages.

use anyhow::{Context, anyhow};
use clap::Parser;
use duckiebot::{Wheel, WheelNoise};
use duckiebot_io::pipeline::OdometryConfig;
use duckiebot_io::{Stamp, load_robot, read_calibration};
use duckiebot_ros::live::{self, Input, Msg, Published, Report, Settings};
use duckiebot_ros::msgs::{geometry_msgs, nav_msgs, sensor_msgs, std_msgs, tf2_msgs};
use duckiebot_ros::names::{Resolver, RosArgs};
use roslibrust::RosMessageType;
use roslibrust::codegen::integral_types::Time;
use roslibrust::ros1::NodeHandle;
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::mpsc::RecvTimeoutError;
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, watch};

const HELP: &str = "\
Subscribes to a Duckiebot's two wheel-encoder topics (and its IMU's) and publishes
nav_msgs/Odometry (pose with orientation, twist, covariance; stamped with the
encoders' time) and the odom → base transform on /tf: the numbers of `duckiebot
odometry` on the same messages.

Arguments are ROS's: `_param:=value`, `from:=to`, `__name:=`, `__ns:=`, `__master:=`.
The master is ROS_MASTER_URI's (or __master's). Private parameters (from the
command line, else the parameter server, else the default):
  ~veh              robot name (default: $VEHICLE_NAME, else duckiebot); the
                    namespace is /<veh> unless __ns or ROS_NAMESPACE says
  ~robot            preset (DB21M, DB21J, DB19, DB18) or a duckiebot TOML file [DB21M]
  ~calibration      Duckietown kinematics calibration YAML
                    [/data/config/calibrations/kinematics/<veh>.yaml when it exists]
  ~covariance       wheel noise k_r,k_l, m²/m [1e-5,1e-5]
  ~method           exact | midpoint | euler | euler-new-heading [exact]
  ~pairing          interpolate | hold [interpolate]
  ~max_gap          longest one-wheel silence bridged by interpolation, s [0.5]
  ~max_wheel_speed  faster count changes are counter resets, rad/s [100]
  ~use_imu          gyro-aided when the IMU streams [true]
  ~fusion           ekf | gyrodometry [ekf]
  ~timeout          silence after which a stream has stopped, s [0.5]
  ~stale_speed      how fast the robot may move unseen in a silence, m/s [0.5]
  ~frame_id         [<veh>/odom]     ~child_frame_id [<veh>/footprint]
  ~publish_tf       [true]
Topics (remap with from:=to): left_wheel_encoder_node/tick, right_wheel_encoder_node/tick
(duckietown_msgs/WheelEncoderStamped), imu_node/imu_data (sensor_msgs/Imu), ~odom
(nav_msgs/Odometry), /tf.

Example (on a Duckiebot, in its ROS container):
  $ duckiebot-node _veh:=$VEHICLE_NAME _use_imu:=true";

#[derive(Parser)]
#[command(version, about = "duckiebot's odometry as a ROS 1 node", long_about = HELP)]
struct Cli {
    /// ROS arguments: `_param:=value`, `from:=to`, `__name:=`, `__ns:=`.
    #[arg(allow_hyphen_values = true)]
    ros: Vec<String>,
}

/// Duckietown's `duckietown_msgs/WheelEncoderStamped`, subscribed with the
/// wildcard MD5 (robots' images differ in whether the definition carries
/// its two constants, which changes the MD5; the fields do not).
#[derive(serde::Deserialize, serde::Serialize, Debug, Default, Clone)]
struct WheelEncoderStamped {
    header: std_msgs::Header,
    data: i32,
    resolution: u16,
    r#type: u8,
}

impl RosMessageType for WheelEncoderStamped {
    const DESCRIPTION: roslibrust::MessageDescriptor = roslibrust::MessageDescriptor::new::<Self>(
        "duckietown_msgs/WheelEncoderStamped",
        "*",
        "std_msgs/Header header\nint32 data\nuint16 resolution\nuint8 type\n",
        "",
        &[0; 32],
    );
}

/// A bad parameter or argument: exit 2.
#[derive(Debug)]
struct Usage(anyhow::Error);

fn main() {
    let cli = Cli::parse();
    log::set_logger(&LOGGER).ok();
    log::set_max_level(log::LevelFilter::Warn);
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("a tokio runtime");
    let code = match run(cli, &runtime) {
        Ok(()) => 0,
        Err(e) => {
            let usage = e.downcast_ref::<Usage>().is_some();
            eprintln!("duckiebot-node: error: {e:#}");
            if usage { 2 } else { 1 }
        }
    };
    std::process::exit(code);
}

impl std::fmt::Display for Usage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:#}", self.0)
    }
}
impl std::error::Error for Usage {}

fn usage(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::Error::new(Usage(anyhow!("{e}")))
}

/// The topics and frames.
#[derive(Debug, Clone)]
struct Topics {
    ticks: [String; 2],
    imu: Option<String>,
    odom: String,
    frame: String,
    child: String,
    tf: bool,
}

/// Parameters: the command line's, else the parameter server's.
struct Params<'a> {
    given: &'a std::collections::BTreeMap<String, String>,
    server: HashMap<String, String>,
}

impl Params<'_> {
    fn get(&self, key: &str) -> Option<String> {
        self.given
            .get(key)
            .or_else(|| self.server.get(key))
            .cloned()
    }
    fn parse<T: std::str::FromStr>(&self, key: &str, default: T) -> anyhow::Result<T>
    where
        T::Err: std::fmt::Display,
    {
        match self.get(key) {
            None => Ok(default),
            Some(v) => v
                .parse()
                .map_err(|e| usage(format!("parameter ~{key}: '{v}': {e}"))),
        }
    }
    fn seconds(&self, key: &str, default: f64, max: f64) -> anyhow::Result<f64> {
        let v: f64 = self.parse(key, default)?;
        if v.is_finite() && v > 0.0 && v <= max {
            Ok(v)
        } else {
            Err(usage(format!(
                "parameter ~{key} must be a number above 0 and at most {max}, got {v}"
            )))
        }
    }
    fn choice<T: duckiebot::Choice>(&self, key: &str, default: T) -> anyhow::Result<T> {
        match self.get(key) {
            None => Ok(default),
            Some(v) => {
                duckiebot::parse_choice(&v).map_err(|e| usage(format!("parameter ~{key}: {e}")))
            }
        }
    }
}

/// One XML-RPC call to the master, as `caller`, with `arg` after the
/// caller's name: its status code and value (`None`: no answer in 2 s).
async fn master_call(
    http: &reqwest::Client,
    master: &str,
    method: &str,
    caller: &str,
    arg: &str,
) -> Option<(i32, serde_xmlrpc::Value)> {
    use serde_xmlrpc::Value;
    let body = serde_xmlrpc::request_to_string(
        method,
        vec![Value::String(caller.into()), Value::String(arg.into())],
    )
    .ok()?;
    let send = http
        .post(master)
        .body(body)
        .timeout(Duration::from_secs(2))
        .send();
    let text = send.await.ok()?.text().await.ok()?;
    let (code, _, value): (i32, String, Value) = serde_xmlrpc::response_from_str(&text).ok()?;
    Some((code, value))
}

/// The parameter server's value of `key`, as text (`None` when unset or
/// the master does not answer).
async fn server_param(
    http: &reqwest::Client,
    master: &str,
    caller: &str,
    key: &str,
) -> Option<String> {
    use serde_xmlrpc::Value;
    fn as_text(v: Value) -> String {
        match v {
            Value::Int(i) => i.to_string(),
            Value::Int64(i) => i.to_string(),
            Value::Bool(b) => b.to_string(),
            Value::String(s) => s,
            Value::Double(d) => d.to_string(),
            // (A list, as `[1e-5, 1e-5]`: YAML reads 1e-5 as text.)
            Value::Array(a) => a.into_iter().map(as_text).collect::<Vec<_>>().join(","),
            _ => "(a dictionary, a date or binary data)".into(),
        }
    }
    match master_call(http, master, "getParam", caller, key).await? {
        (1, value) => Some(as_text(value)),
        _ => None,
    }
}

/// What the master knows of this node's name.
#[derive(Debug, PartialEq)]
enum Known {
    /// This node, at its URI.
    Us,
    /// Nothing: the master restarted.
    Nothing,
    /// Another node took the name (ROS's rule: this one goes).
    Other(String),
}

/// What the master says of the node `node` at `uri` (`None`: no answer).
async fn registered(http: &reqwest::Client, master: &str, node: &str, uri: &str) -> Option<Known> {
    use serde_xmlrpc::Value;
    Some(
        match master_call(http, master, "lookupNode", node, node).await? {
            (1, Value::String(u)) if u == uri => Known::Us,
            (1, Value::String(u)) => Known::Other(u),
            _ => Known::Nothing,
        },
    )
}

const PARAMS: [&str; 15] = [
    "robot",
    "calibration",
    "covariance",
    "method",
    "pairing",
    "max_gap",
    "max_wheel_speed",
    "use_imu",
    "fusion",
    "timeout",
    "stale_speed",
    "frame_id",
    "child_frame_id",
    "publish_tf",
    "veh",
];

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
    let veh = args
        .params
        .get("veh")
        .cloned()
        .or_else(|| std::env::var("VEHICLE_NAME").ok())
        .unwrap_or_else(|| "duckiebot".into());
    let ns = args
        .ns
        .clone()
        .or_else(|| std::env::var("ROS_NAMESPACE").ok())
        .unwrap_or_else(|| format!("/{veh}"));
    let name = args
        .name
        .clone()
        .unwrap_or_else(|| "duckiebot_odometry".into());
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
        given: &args.params,
        server,
    };
    let settings = settings(&params, &veh)?;
    let topics = Topics {
        ticks: [
            names.resolve("left_wheel_encoder_node/tick"),
            names.resolve("right_wheel_encoder_node/tick"),
        ],
        imu: settings.fusion.map(|_| names.resolve("imu_node/imu_data")),
        odom: names.resolve("~odom"),
        frame: frame(&params, "frame_id", format!("{veh}/odom"))?,
        child: frame(&params, "child_frame_id", format!("{veh}/footprint"))?,
        tf: params.parse("publish_tf", true)?,
    };
    eprintln!(
        "duckiebot-node: {} reads {} and {}{}, publishes {} ({} → {}{})",
        names.node,
        topics.ticks[0],
        topics.ticks[1],
        topics
            .imu
            .as_ref()
            .map(|t| format!(" and {t}"))
            .unwrap_or_default(),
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
fn run(cli: Cli, rt: &tokio::runtime::Runtime) -> anyhow::Result<()> {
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

/// The node's side of ROS: sessions with the master (again after it
/// restarts), publishing the estimates, and the signals that stop it.
async fn manage(
    master: String,
    names: Resolver,
    topics: Topics,
    http: reqwest::Client,
    tx: mpsc::Sender<Msg>,
    mut out_rx: mpsc::UnboundedReceiver<Published>,
    stop_rx: watch::Receiver<bool>,
) -> Stats {
    let mut stats = Stats::default();
    let mut publisher = OdomOut {
        seq: 0,
        last_tf: None,
    };
    loop {
        match session(
            &master,
            &names,
            &topics,
            &http,
            &tx,
            &mut out_rx,
            stop_rx.clone(),
            &mut stats,
            &mut publisher,
        )
        .await
        {
            Ok(End::Stopped) => break,
            Ok(End::MasterRestarted) => {
                eprintln!("duckiebot-node: the master restarted: registering again")
            }
            Err(e) if *stop_rx.borrow() => {
                eprintln!("duckiebot-node: {e:#}");
                break;
            }
            Err(e) => {
                eprintln!("duckiebot-node: {e:#}; trying again in 1 s");
                let mut stop = stop_rx.clone();
                tokio::select! {
                    _ = tokio::time::sleep(Duration::from_secs(1)) => {}
                    _ = stop.changed() => {}
                }
                if *stop_rx.borrow() {
                    break;
                }
            }
        }
    }
    let _ = tx.try_send(Msg::Shutdown);
    stats
}

/// A frame name: the parameter's, or `default`; refused when empty or
/// with characters tf does not take.
fn frame(p: &Params<'_>, key: &str, default: String) -> anyhow::Result<String> {
    let name = p.get(key).unwrap_or(default);
    let ok = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_/-.".contains(c))
        && !name.split('/').any(|part| part == "..");
    if ok {
        Ok(name)
    } else {
        Err(usage(format!(
            "parameter ~{key}: '{name}' is not a frame name (letters, digits, _ - . and /)"
        )))
    }
}

/// A file parameter that is a FIFO or a device would block the start:
/// refused (exit 2).
fn regular_file(key: &str, path: &std::path::Path) -> anyhow::Result<()> {
    use std::os::unix::fs::FileTypeExt;
    match std::fs::metadata(path) {
        Ok(m)
            if m.file_type().is_fifo()
                || m.file_type().is_char_device()
                || m.file_type().is_block_device()
                || m.file_type().is_socket() =>
        {
            Err(usage(format!(
                "parameter ~{key}: {} is not a regular file",
                path.display()
            )))
        }
        _ => Ok(()),
    }
}

fn settings(p: &Params<'_>, veh: &str) -> anyhow::Result<Settings> {
    let spec = p.get("robot").unwrap_or_else(|| "DB21M".into());
    regular_file("robot", std::path::Path::new(&spec))?;
    let mut robot = load_robot(&spec).map_err(usage)?;
    let calibration = match p.get("calibration") {
        Some(path) => Some(PathBuf::from(path)),
        None => {
            let default = PathBuf::from(format!("/data/config/calibrations/kinematics/{veh}.yaml"));
            default.is_file().then_some(default)
        }
    };
    if let Some(path) = &calibration {
        regular_file("calibration", path)?;
        robot = read_calibration(&robot, path).map_err(usage)?;
        eprintln!("duckiebot-node: calibration from {}", path.display());
    }
    let noise = {
        let text = p.get("covariance").unwrap_or_else(|| "1e-5,1e-5".into());
        let parts: Vec<f64> = text
            .split(',')
            .map(|s| s.trim().parse().unwrap_or(f64::NAN))
            .collect();
        match parts[..] {
            [k_right, k_left] if [k_right, k_left].iter().all(|k| (0.0..=1.0).contains(k)) => {
                WheelNoise { k_right, k_left }
            }
            _ => {
                return Err(usage(format!(
                    "parameter ~covariance takes k_r,k_l (two numbers from 0 to 1), got '{text}'"
                )));
            }
        }
    };
    let use_imu: bool = p.parse("use_imu", true)?;
    let d = Settings::defaults(robot);
    let stale_speed: f64 = p.parse("stale_speed", d.stale_speed)?;
    if !(0.0..=100.0).contains(&stale_speed) {
        return Err(usage(format!(
            "parameter ~stale_speed must be a speed from 0 to 100 m/s, got {stale_speed}"
        )));
    }
    let c = &d.config;
    Ok(Settings {
        config: OdometryConfig {
            method: p.choice("method", c.method)?,
            pairing: p.choice("pairing", c.pairing)?,
            max_gap: p.seconds("max_gap", c.max_gap, 60.0)?,
            noise: Some(noise),
            max_wheel_speed: p.seconds("max_wheel_speed", c.max_wheel_speed, f64::INFINITY)?,
            params: d.config.params.clone(),
        },
        fusion: match (use_imu, d.fusion) {
            (true, Some(f)) => Some(p.choice("fusion", f)?),
            _ => None,
        },
        timeout: Duration::from_secs_f64(p.seconds("timeout", d.timeout.as_secs_f64(), 60.0)?),
        stale_speed,
    })
}

/// How a session with the master ended.
enum End {
    Stopped,
    MasterRestarted,
}

/// A ROS time from a stamp (clamped to ROS 1's range).
fn ros_time(t: Stamp) -> Time {
    let ns = t.0.clamp(0, u32::MAX as i64 * 1_000_000_000 + 999_999_999);
    Time {
        secs: (ns / 1_000_000_000) as u32 as i32,
        nsecs: (ns % 1_000_000_000) as i32,
    }
}

fn stamp(t: &Time) -> Stamp {
    Stamp(i64::from(t.secs as u32) * 1_000_000_000 + i64::from(t.nsecs as u32))
}

/// A message's stamp, or its arrival on the wall clock when the publisher
/// left it zero (as the offline reader falls back on the recorder's
/// receive times), said once.
fn stamp_or_now(t: &Time, topic: &str) -> Stamp {
    let s = stamp(t);
    if s.0 != 0 {
        return s;
    }
    static SAID: std::sync::Once = std::sync::Once::new();
    SAID.call_once(|| {
        eprintln!(
            "duckiebot-node: warning: {topic}: header stamps of zero: using the arrival times"
        )
    });
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    Stamp(now.as_nanos().min(i64::MAX as u128) as i64)
}

/// Publishes estimates as messages.
struct OdomOut {
    seq: u32,
    last_tf: Option<Stamp>,
}

impl OdomOut {
    fn odometry(&mut self, p: &Published, topics: &Topics) -> nav_msgs::Odometry {
        let (qz, qw) = (0.5 * p.pose.theta).sin_cos();
        let mut o = nav_msgs::Odometry::default();
        o.header.seq = self.seq;
        self.seq = self.seq.wrapping_add(1);
        o.header.stamp = ros_time(p.t);
        o.header.frame_id = topics.frame.clone();
        o.child_frame_id = topics.child.clone();
        o.pose.pose.position.x = p.pose.x;
        o.pose.pose.position.y = p.pose.y;
        o.pose.pose.orientation.z = qz;
        o.pose.pose.orientation.w = qw;
        o.pose.covariance = duckiebot_io::bagout::pose_covariance(Some(&p.covariance));
        o.twist.twist.linear.x = p.twist.0;
        o.twist.twist.angular.z = p.twist.1;
        o.twist.covariance = p.twist_covariance;
        o
    }

    /// The transform of `o`, unless it is a heartbeat or of the stamp of
    /// the last one sent (tf refuses repeated stamps).
    fn transform(
        &mut self,
        p: &Published,
        o: &nav_msgs::Odometry,
        topics: &Topics,
    ) -> Option<tf2_msgs::TFMessage> {
        // (Only a repeated stamp: after the clock went back the stamps go
        // on from the new clock.)
        if !topics.tf || p.heartbeat || self.last_tf == Some(p.t) {
            return None;
        }
        self.last_tf = Some(p.t);
        let mut t = geometry_msgs::TransformStamped {
            header: o.header.clone(),
            child_frame_id: o.child_frame_id.clone(),
            ..Default::default()
        };
        t.transform.translation.x = o.pose.pose.position.x;
        t.transform.translation.y = o.pose.pose.position.y;
        t.transform.rotation = o.pose.pose.orientation.clone();
        Some(tf2_msgs::TFMessage {
            transforms: vec![t],
        })
    }
}

#[allow(clippy::too_many_arguments)]
async fn session(
    master: &str,
    names: &Resolver,
    topics: &Topics,
    http: &reqwest::Client,
    tx: &mpsc::Sender<Msg>,
    out_rx: &mut mpsc::UnboundedReceiver<Published>,
    mut stop: watch::Receiver<bool>,
    stats: &mut Stats,
    publisher: &mut OdomOut,
) -> anyhow::Result<End> {
    let nh = tokio::select! {
        nh = tokio::time::timeout(Duration::from_secs(5), NodeHandle::new(master, &names.node)) => match nh {
            Ok(nh) => nh.with_context(|| format!("cannot register with the ROS master at {master}"))?,
            Err(_) => anyhow::bail!("the ROS master at {master} does not answer"),
        },
        _ = stop.changed() => return Ok(End::Stopped),
    };
    let uri = nh.get_client_uri().await.context("the node's own URI")?;
    let odom = nh
        .advertise::<nav_msgs::Odometry>(&topics.odom, 10_000, false)
        .await?;
    let tf = nh
        .advertise::<tf2_msgs::TFMessage>("/tf", 10_000, false)
        .await?;
    let mut tasks = Vec::new();
    for (wheel, topic) in Wheel::BOTH.into_iter().zip(&topics.ticks) {
        let mut sub = nh.subscribe::<WheelEncoderStamped>(topic, 1000).await?;
        let tx = tx.clone();
        let topic = topic.clone();
        tasks.push(tokio::spawn(async move {
            while let Some(m) = sub.next().await {
                let Ok(m) = m else { continue };
                let input = Input::Tick {
                    wheel,
                    t: stamp_or_now(&m.header.stamp, &topic),
                    data: i64::from(m.data),
                    seq: m.header.seq,
                };
                forward(&tx, input);
            }
        }));
    }
    if let Some(topic) = &topics.imu {
        let mut sub = nh.subscribe::<sensor_msgs::Imu>(topic, 1000).await?;
        let tx = tx.clone();
        let topic = topic.clone();
        tasks.push(tokio::spawn(async move {
            while let Some(m) = sub.next().await {
                let Ok(m) = m else { continue };
                let a = &m.linear_acceleration;
                let input = Input::Imu {
                    t: stamp_or_now(&m.header.stamp, &topic),
                    gyro_z: m.angular_velocity.z,
                    accel: [a.x, a.y, a.z],
                };
                forward(&tx, input);
            }
        }));
    }
    let _abort: Vec<_> = tasks.iter().map(|t| t.abort_handle()).collect();
    struct AbortAll(Vec<tokio::task::AbortHandle>);
    impl Drop for AbortAll {
        fn drop(&mut self) {
            self.0.iter().for_each(tokio::task::AbortHandle::abort);
        }
    }
    let _guard = AbortAll(_abort);
    let mut check = tokio::time::interval(Duration::from_secs(1));
    check.tick().await;
    let mut stopping = *stop.borrow();
    if stopping {
        let _ = tx.try_send(Msg::Shutdown);
    }
    loop {
        tokio::select! {
            p = out_rx.recv() => {
                let Some(p) = p else {
                    // The estimator is done. A publish only queues the
                    // message for its connections' writers: give them
                    // time to send the last ones before the node goes.
                    tokio::time::sleep(Duration::from_millis(200)).await;
                    return Ok(End::Stopped);
                };
                let msg = publisher.odometry(&p, topics);
                if let Err(e) = odom.publish(&msg).await {
                    log::warn!("publishing odometry: {e}");
                }
                if !p.heartbeat && !p.flushed {
                    stats.latency.add(p.arrival.elapsed());
                    stats.age.add(p.own_arrival.elapsed());
                }
                if let Some(t) = publisher.transform(&p, &msg, topics)
                    && let Err(e) = tf.publish(&t).await
                {
                    log::warn!("publishing /tf: {e}");
                }
            }
            _ = check.tick(), if !stopping => {
                match registered(http, master, &names.node, &uri).await {
                    Some(Known::Nothing) => return Ok(End::MasterRestarted),
                    Some(Known::Other(other)) => {
                        eprintln!("duckiebot-node: another node registered as {} (at {other}): this one stops, as ROS nodes do", names.node);
                        stopping = true;
                        let _ = tx.send(Msg::Shutdown).await;
                    }
                    _ if !nh.is_ok() => {
                        eprintln!("duckiebot-node: the master told this node to shut down");
                        stopping = true;
                        let _ = tx.send(Msg::Shutdown).await;
                    }
                    _ => {}
                }
            }
            _ = stop.changed(), if !stopping => {
                // Flush: the estimator ends its run, its last estimates
                // come out, then the channel closes.
                stopping = true;
                let _ = tx.send(Msg::Shutdown).await;
            }
        }
    }
}

/// Hands a message to the estimator; a full queue drops it (and says so).
fn forward(tx: &mpsc::Sender<Msg>, input: Input) {
    static DROPPED: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    if let Err(mpsc::error::TrySendError::Full(_)) = tx.try_send(Msg::Input(input, Instant::now()))
    {
        let n = DROPPED.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        if n.is_power_of_two() {
            eprintln!("duckiebot-node: warning: the estimator is behind: {n} messages dropped");
        }
    }
}

/// The estimator's report: estimates to the publisher, warnings to
/// standard error (each kind the first three times, then at powers of ten).
struct ToNode {
    out: mpsc::UnboundedSender<Published>,
    warned: HashMap<&'static str, u64>,
}

impl Report for ToNode {
    fn estimate(&mut self, p: Published) {
        let _ = self.out.send(p);
    }
    fn warn(&mut self, kind: &'static str, text: String) {
        let n = self.warned.entry(kind).or_default();
        *n += 1;
        let n = *n;
        if n <= 3 || [10, 100, 1000, 10_000, 100_000, 1_000_000].contains(&n) {
            eprintln!(
                "duckiebot-node: warning: {text}{}",
                if n > 3 {
                    format!(" ({n} such)")
                } else {
                    String::new()
                }
            );
        }
    }
}

/// Latencies of the published estimates (heartbeats and the estimates a
/// silence released aside).
#[derive(Default)]
struct Stats {
    latency: Latency,
    age: Latency,
}

/// Times from an arrival to a publication: a histogram in 1 µs bins to
/// 100 ms.
#[derive(Default)]
struct Latency {
    bins: Vec<u32>,
    over: u64,
    n: u64,
    max: Duration,
}

impl Latency {
    const BINS: usize = 100_000;
    fn add(&mut self, d: Duration) {
        if self.bins.is_empty() {
            self.bins = vec![0; Self::BINS];
        }
        self.n += 1;
        self.max = self.max.max(d);
        match self.bins.get_mut(d.as_micros() as usize) {
            Some(b) => *b += 1,
            None => self.over += 1,
        }
    }
    fn quantile(&self, q: f64) -> String {
        let want = (q * self.n as f64).ceil().max(1.0) as u64;
        let mut seen = 0u64;
        for (us, &c) in self.bins.iter().enumerate() {
            seen += u64::from(c);
            if seen >= want {
                return format!("{us} µs");
            }
        }
        "> 100 ms".into()
    }
    fn summary(&self) -> String {
        format!(
            "median {}, 95th percentile {}, 99th {}, max {} µs",
            self.quantile(0.5),
            self.quantile(0.95),
            self.quantile(0.99),
            self.max.as_micros()
        )
    }
}

/// roslibrust's own warnings to standard error.
struct Logger;
static LOGGER: Logger = Logger;
impl log::Log for Logger {
    fn enabled(&self, m: &log::Metadata<'_>) -> bool {
        m.level() <= log::Level::Warn
    }
    fn log(&self, r: &log::Record<'_>) {
        if self.enabled(r.metadata()) {
            eprintln!(
                "duckiebot-node: {}: {}",
                r.level().as_str().to_lowercase(),
                r.args()
            );
        }
    }
    fn flush(&self) {}
}
