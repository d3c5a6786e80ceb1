//! The duckiebot odometry as a ROS 1 node: the message types, and the
//! live estimator the node runs (MODEL.md §13).

/// The ROS message types, generated from `msg/` at build time.
#[allow(missing_docs, unused_imports, clippy::all)]
pub mod msgs {
    include!(concat!(env!("OUT_DIR"), "/msgs.rs"));
}
pub mod live;
pub mod names;
pub mod params;
