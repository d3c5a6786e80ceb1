//! The commands CSV reader, for every way of reading `t,left,right`.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    use duckiebot_io::*;
    for kind in [
        CommandInput::Duty,
        CommandInput::Voltage,
        CommandInput::WheelSpeed,
        CommandInput::Twist,
    ] {
        let _ = read_commands(data, std::path::Path::new("fuzz.csv"), kind, TimeUnit::Auto);
    }
});
