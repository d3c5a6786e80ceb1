//! Generates the ROS 1 message types from the definitions in `msg/` (the
//! standard ones and Duckietown's encoder message), into `OUT_DIR`.

fn main() {
    let dir = std::path::Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap()).join("msg");
    println!("cargo:rerun-if-changed={}", dir.display());
    let (source, _) =
        roslibrust_codegen::find_and_generate_ros_messages_without_ros_package_path(vec![dir])
            .expect("the message definitions in msg/ generate");
    let out = std::path::Path::new(&std::env::var("OUT_DIR").unwrap()).join("msgs.rs");
    std::fs::write(out, source.to_string()).unwrap();
}
