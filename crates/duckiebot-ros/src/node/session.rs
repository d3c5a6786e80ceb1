//! The node's sessions with the ROS master (again after it restarts): the
//! subscribers feeding the estimator, and its estimates published.

use super::Topics;
use super::master::{Known, registered};
use super::publish::{OdomOut, WheelEncoderStamped, stamp_or_now};
use super::stats::Stats;
use anyhow::Context;
use duckiebot::Wheel;
use duckiebot_ros::live::{Input, Msg, Published};
use duckiebot_ros::msgs::{nav_msgs, sensor_msgs, tf2_msgs};
use duckiebot_ros::names::Resolver;
use roslibrust::ros1::NodeHandle;
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, watch};

/// The node's side of ROS: sessions with the master (again after it
/// restarts), publishing the estimates, and the signals that stop it.
pub(super) async fn manage(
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
    // Failures to reach the master: said once each, then at 10, 100, …
    // attempts (not every second while the master is down).
    let (mut failed, mut last_failure) = (0u64, String::new());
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
                failed = 0;
                eprintln!("duckiebot-node: the master restarted: registering again")
            }
            Err(e) if *stop_rx.borrow() => {
                eprintln!("duckiebot-node: {}", brief(&e));
                break;
            }
            Err(e) => {
                let text = brief(&e);
                failed += 1;
                if text != last_failure {
                    eprintln!("duckiebot-node: {text}; trying again every second");
                    last_failure = text;
                } else if power_of_ten(failed) {
                    eprintln!(
                        "duckiebot-node: {text} ({failed} attempts); trying again every second"
                    );
                }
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

/// How a session with the master ended.
enum End {
    Stopped,
    MasterRestarted,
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
        let robot = topics.resolution;
        tasks.push(tokio::spawn(async move {
            // The offline reader's rule: an absolute encoder unwrapped, a
            // message that cannot be one said once and left out.
            let mut stream = duckiebot_io::log::EncoderStream::default();
            let mut lone = duckiebot_io::log::LoneStamps::default();
            let mut said = false;
            while let Some(m) = sub.next().await {
                let Ok(m) = m else { continue };
                let first = stream.resolution().is_none();
                let data = match stream.count(&m.reading()) {
                    Ok(count) => count,
                    Err(why) => {
                        if !std::mem::replace(&mut said, true) {
                            eprintln!("duckiebot-node: {topic}: a message {why}: such messages are left out");
                        }
                        continue;
                    }
                };
                if first {
                    if let Some(note) = duckiebot_io::log::resolution_note(&topic, m.resolution, robot)
                    {
                        eprintln!("duckiebot-node: {note}");
                    }
                    if let Some(res) = stream.absolute() {
                        eprintln!(
                            "duckiebot-node: {topic}: an absolute encoder (positions modulo {res} ticks): its counts are unwrapped"
                        );
                    }
                }
                let t = stamp_or_now(&m.header.stamp, &topic);
                let input = Input::Tick {
                    wheel,
                    t,
                    data,
                    seq: m.header.seq,
                };
                if lone.push(arrival_offset(t), input, &mut |i| forward(&tx, i)) {
                    say_lone(&topic, lone.dropped);
                }
            }
        }));
    }
    // The IMU's candidate topics: the first to deliver is the IMU; the
    // other, if it delivers too, is said once and not read.
    let chosen = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(usize::MAX));
    for (k, topic) in topics.imu.iter().enumerate() {
        let mut sub = nh.subscribe::<sensor_msgs::Imu>(topic, 1000).await?;
        let tx = tx.clone();
        let topic = topic.clone();
        let all = topics.imu.clone();
        let chosen = chosen.clone();
        tasks.push(tokio::spawn(async move {
            use std::sync::atomic::Ordering;
            let mut lone = duckiebot_io::log::LoneStamps::default();
            let mut ignored = false;
            while let Some(m) = sub.next().await {
                let Ok(m) = m else { continue };
                match chosen.compare_exchange(usize::MAX, k, Ordering::AcqRel, Ordering::Acquire) {
                    Ok(_) => eprintln!("duckiebot-node: the IMU is on {topic}"),
                    Err(c) if c == k => {}
                    Err(c) => {
                        if !std::mem::replace(&mut ignored, true) {
                            eprintln!(
                                "duckiebot-node: warning: {topic} publishes IMU messages too: not read (the IMU is on {})",
                                all[c]
                            );
                        }
                        continue;
                    }
                }
                let a = &m.linear_acceleration;
                let t = stamp_or_now(&m.header.stamp, &topic);
                let input = Input::Imu {
                    t,
                    gyro_z: m.angular_velocity.z,
                    accel: [a.x, a.y, a.z],
                };
                if lone.push(arrival_offset(t), input, &mut |i| forward(&tx, i)) {
                    say_lone(&topic, lone.dropped);
                }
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

/// An error as a line: its own message and its root cause (the layers
/// between repeat each other's text: a refused connection was said five
/// times over).
fn brief(e: &anyhow::Error) -> String {
    let top = e.to_string();
    let root = e.root_cause().to_string();
    if top.contains(&root) {
        top
    } else {
        format!("{top}: {root}")
    }
}

/// Whether `n` is 1, 10, 100, …
fn power_of_ten(mut n: u64) -> bool {
    while n >= 10 && n.is_multiple_of(10) {
        n /= 10;
    }
    n == 1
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

/// A stamp less the wall clock now, ns: what a message's distance to its
/// arrival is for [`duckiebot_io::log::LoneStamps`].
fn arrival_offset(t: duckiebot_io::Stamp) -> i128 {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default()
        .as_nanos();
    i128::from(t.nanos()) - i128::try_from(now).unwrap_or(i128::MAX)
}

/// Says a message left out as a lone stamp (the first, then every
/// hundredth).
fn say_lone(topic: &str, dropped: u64) {
    if dropped == 1 || dropped.is_multiple_of(100) {
        eprintln!(
            "duckiebot-node: {topic}: a message stamped more than {} s from the others was left out ({dropped} so far)",
            duckiebot_io::log::OUTLIER
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failure_is_said_as_its_message_and_its_root_cause_once() {
        let root = std::io::Error::new(std::io::ErrorKind::ConnectionRefused, "Connection refused");
        let e = anyhow::Error::new(root)
            .context("error trying to connect: Connection refused")
            .context("cannot register with the ROS master at http://m:11311");
        assert_eq!(
            brief(&e),
            "cannot register with the ROS master at http://m:11311: Connection refused"
        );
        let said: Vec<u64> = (1..=1000).filter(|&n| power_of_ten(n)).collect();
        assert_eq!(said, [1, 10, 100, 1000]);
    }
}
