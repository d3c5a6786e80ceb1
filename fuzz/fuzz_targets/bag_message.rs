//! The ROS 1 message decoder: any bytes, any of the types it reads.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    use duckiebot_io::bag::*;
    for tp in [ENCODER, WHEELS_CMD, TWIST, POSE2D, POSE_STAMPED, ODOMETRY] {
        let _ = decode(tp, data);
    }
});
