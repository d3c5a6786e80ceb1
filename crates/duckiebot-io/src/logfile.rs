//! A recorded log, ROS 1 bag or MCAP, chosen by the file's extension.

use crate::bag::{Extract, Selection, Topic};
use crate::error::InputError;
use std::path::Path;

/// Whether `path` names a recorded log this crate reads (`.bag`, and
/// `.mcap` with the `mcap` feature).
pub fn is_log(path: &Path) -> bool {
    let ext = path.extension().and_then(|e| e.to_str());
    ext == Some("bag") || (cfg!(feature = "mcap") && ext == Some("mcap"))
}

/// The topics of a log.
pub fn info(path: &Path) -> Result<Vec<Topic>, InputError> {
    #[cfg(feature = "mcap")]
    if path.extension().is_some_and(|e| e == "mcap") {
        return crate::mcapfile::info(path);
    }
    crate::bag::info(path)
}

/// The encoder, command and ground-truth topics of a log.
pub fn extract(path: &Path, sel: &Selection) -> Result<Extract, InputError> {
    #[cfg(feature = "mcap")]
    if path.extension().is_some_and(|e| e == "mcap") {
        return crate::mcapfile::extract(path, sel);
    }
    crate::bag::extract(path, sel)
}
