//! The message decoders (ROS 1, ROS 2 CDR, JSON): any bytes, every type.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    use duckiebot_io::bag::*;
    for tp in [ENCODER, WHEELS_CMD, TWIST, POSE2D, POSE_STAMPED, ODOMETRY] {
        let _ = decode(tp, data);
        let _ = duckiebot_io::mcapfile::decode_cdr(tp, data);
        let _ = duckiebot_io::mcapfile::decode_json(tp, data);
    }
});
