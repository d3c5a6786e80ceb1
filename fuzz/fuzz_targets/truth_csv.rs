//! The ground-truth CSV reader, then interpolation in and around its span
//! and the model's view of it.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    use duckiebot_io::*;
    let Ok(truth) = Truth::with_unit(data, std::path::Path::new("fuzz.csv"), TimeUnit::Auto)
    else {
        return;
    };
    assert!(!truth.is_empty());
    let (first, last) = truth.span();
    assert!(first <= last, "span {first}..{last} out of order");
    let mid = Stamp::from_nanos(((i128::from(first.nanos()) + i128::from(last.nanos())) / 2) as i64);
    let quarter = Stamp::from_nanos((i128::from(first.nanos()) + (i128::from(last.nanos()) - i128::from(first.nanos())) / 4) as i64);
    for t in [first, last, mid, quarter] {
        assert!(truth.pose_at(t).is_some(), "no pose at {t} inside {first}..{last}");
    }
    if let Some(before) = first.nanos().checked_sub(1) {
        assert!(truth.pose_at(Stamp::from_nanos(before)).is_none(), "a pose before the span");
    }
    if let Some(after) = last.nanos().checked_add(1) {
        assert!(truth.pose_at(Stamp::from_nanos(after)).is_none(), "a pose after the span");
    }
    for t in [Stamp::from_nanos(0), Stamp::from_nanos(i64::MIN), Stamp::from_nanos(i64::MAX)] {
        let _ = truth.pose_at(t);
    }
    let _ = truth.first_pose();
    let track = truth.track(Stamp::from_nanos(0));
    assert_eq!(track.t.len(), truth.len());
    let _ = truth.track(first);
});
