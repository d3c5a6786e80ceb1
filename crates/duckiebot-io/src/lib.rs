//! File formats (work in progress).
