//! The calibration CSV readers: UMBmark return errors and motor step logs
//! (duty-cycle and voltage commands).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    use duckiebot_io::*;
    let path = std::path::Path::new("fuzz.csv");
    let _ = read_return_errors(data, path);
    let params = duckiebot::RobotParams::db21m();
    for command in [MotorCommand::Duty, MotorCommand::Voltage] {
        let _ = read_motor_log(data, path, &params, command, TimeUnit::Auto);
    }
});
