//! Robot parameters as TOML; what parses, printed back, must parse to the
//! same parameters.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    use duckiebot_io::*;
    let Ok(text) = std::str::from_utf8(data) else { return };
    let path = std::path::Path::new("fuzz.toml");
    let Ok(p) = parse_robot(text, path) else { return };
    let printed = robot_toml(&p);
    match parse_robot(&printed, path) {
        Ok(q) => assert_eq!(format!("{p:?}"), format!("{q:?}"), "printed back:\n{printed}"),
        Err(e) => panic!("robot TOML printed back does not parse: {e}\n{printed}"),
    }
});
