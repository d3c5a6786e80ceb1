//! The `duckiebot` command (work in progress).
fn main() {}
