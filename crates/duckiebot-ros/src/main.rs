//! `duckiebot-node`: duckiebot's odometry as a ROS 1 node (MODEL.md §13).
//! Reads the two wheel-encoder topics (and the IMU's), publishes
//! `nav_msgs/Odometry` and the odom → base transform, with the numbers of
//! `duckiebot odometry` on the same messages.

mod node;

use clap::Parser;
use node::params::{Usage, help};
use node::run;
use node::stats::LOGGER;

#[derive(Parser)]
#[command(version, about = "duckiebot's odometry as a ROS 1 node", long_about = help())]
struct Cli {
    /// ROS arguments: `_param:=value`, `from:=to`, `__name:=`, `__ns:=`.
    #[arg(allow_hyphen_values = true)]
    ros: Vec<String>,
}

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
