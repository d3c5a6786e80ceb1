//! The options' one table: ranges, remedies and their wording.

use duckiebot::options::{Allowed, Naming, Opt, OptionError, Plain, Range, Remedy, limits_table};
use duckiebot::{Explain, WheelNoise};

#[test]
fn the_readmes_table_of_option_ranges_is_the_librarys() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../README.md"))
        .expect("the README");
    let table = limits_table();
    assert!(
        readme.contains(&table),
        "README.md's table of option ranges is not the library's; it is:\n{table}"
    );
}

#[test]
fn a_range_holds_its_ends_as_it_says() {
    let closed = Range::closed(0.0, 60.0, "s");
    assert!(closed.contains(0.0) && closed.contains(60.0));
    assert!(!closed.contains(-1e-300) && !closed.contains(60.000001) && !closed.contains(f64::NAN));
    let above = Range::above(0.0, 60.0, "s");
    assert!(!above.contains(0.0) && above.contains(1e-300) && above.contains(60.0));
    let below = Range::below(0.0, 1.0, "");
    assert!(below.contains(0.0) && !below.contains(1.0) && below.contains(0.999_999));
    assert_eq!(above.to_string(), "above 0 and at most 60 s");
    assert_eq!(below.to_string(), "from 0 and below 1");
}

#[test]
fn every_option_with_a_range_refuses_nan_and_the_infinities() {
    for &o in Opt::ALL {
        if o.range().is_some() {
            for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let e = o.check(v).unwrap_err();
                assert_eq!(e.option, o);
            }
        }
    }
    // Without a range, any finite number.
    assert_eq!(Opt::X.check(-1e300), Ok(-1e300));
    assert!(Opt::X.check(f64::NAN).is_err());
}

#[test]
fn every_option_has_its_own_key() {
    let mut keys: Vec<&str> = Opt::ALL.iter().map(|o| o.key()).collect();
    keys.sort();
    let before = keys.len();
    keys.dedup();
    // (`baseline` is both the simulated robot's baseline and the gyro
    // calibration's choice to solve it: one word in every front-end.)
    assert_eq!(before - keys.len(), 1, "{keys:?}");
    assert!(
        keys.iter()
            .all(|k| k.chars().all(|c| c.is_ascii_lowercase() || c == '_'))
    );
}

/// A front-end's spelling, as the node's.
struct Tilde;
impl Naming for Tilde {
    fn name(&self, o: Opt) -> String {
        format!("~{}", o.key())
    }
}

#[test]
fn an_option_error_names_the_option_in_each_front_ends_spelling() {
    let e = Opt::MaxGap.check(100.0).unwrap_err();
    assert_eq!(
        e,
        OptionError {
            option: Opt::MaxGap,
            value: "100".into(),
            allowed: Allowed::Range(Range::closed(0.0, 60.0, "s")),
        }
    );
    assert_eq!(
        e.to_string(),
        "max_gap takes a number from 0 to 60 s, got 100"
    );
    assert_eq!(
        e.explain(&Tilde),
        "~max_gap takes a number from 0 to 60 s, got 100"
    );
}

#[test]
fn remedies_are_worded_once_with_the_same_verb_joined() {
    let r = [
        Remedy::Check(Opt::LeftTopic),
        Remedy::Check(Opt::RightTopic),
        Remedy::Raise(Opt::MaxOffset),
        Remedy::Set(Opt::TimeUnit, "ms"),
        Remedy::Drop(Opt::Voltage),
    ];
    assert_eq!(
        Remedy::render_all(&r, &Tilde),
        "check ~left_topic and ~right_topic, or raise ~max_offset, or give ~time_unit ms, or drop ~voltage"
    );
    assert_eq!(Remedy::render_all(&[], &Plain), "");
}

#[test]
fn wheel_noise_text_is_two_numbers_from_zero_to_one() {
    assert_eq!(
        WheelNoise::parse(" 1e-4 , 2e-4 ").unwrap(),
        WheelNoise {
            k_right: 1e-4,
            k_left: 2e-4
        }
    );
    for bad in ["", "1e-4", "5,5", "-1,0", "nan,0", "inf,0", "1,2,3", "a,b"] {
        let e = WheelNoise::parse(bad).unwrap_err();
        assert_eq!(e.option, Opt::Covariance, "{bad}");
    }
    assert!(WheelNoise::FLOOR.validate().is_ok());
}
