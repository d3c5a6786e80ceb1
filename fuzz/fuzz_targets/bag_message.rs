//! The message decoders (ROS 1, ROS 2 CDR, JSON): any bytes, every type.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    use duckiebot_io::log::*;
    for tp in [ENCODER, ENCODER_OLD, WHEELS_CMD, TWIST, POSE2D, POSE_STAMPED, ODOMETRY] {
        for encoding in [Encoding::Ros1, Encoding::Cdr, Encoding::Json] {
            let _ = decode(encoding, tp, data);
        }
    }
});
