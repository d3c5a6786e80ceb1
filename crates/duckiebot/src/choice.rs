//! Named choices: an enum of options (a pose step, a model, a scenario, …)
//! gets its names, its list, `Display` and `FromStr` in one place, from
//! [`choice!`](crate::choice!).

/// An enum of named options.
pub trait Choice: Copy + PartialEq + Send + Sync + 'static {
    /// What is chosen (`method`, `model`, …), for messages.
    const WHAT: &'static str;
    /// Every option, in the order lists show them.
    const ALL: &'static [Self];
    /// Other names an option is read by (`µs` for `us`).
    const ALIASES: &'static [(&'static str, Self)] = &[];
    /// The option's name on the command line and in files.
    fn name(self) -> &'static str;
}

/// A name that is none of a [`Choice`]'s options.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} '{given}': expected one of {expected}")]
pub struct UnknownChoice {
    /// What was being chosen.
    pub what: &'static str,
    /// The name given.
    pub given: String,
    /// The names there are, comma-separated.
    pub expected: String,
}

/// The option named `s`.
pub fn parse_choice<T: Choice>(s: &str) -> Result<T, UnknownChoice> {
    T::ALL
        .iter()
        .copied()
        .find(|c| c.name() == s)
        .or_else(|| T::ALIASES.iter().find(|a| a.0 == s).map(|a| a.1))
        .ok_or_else(|| UnknownChoice {
            what: T::WHAT,
            given: s.to_owned(),
            expected: names::<T>().join(", "),
        })
}

/// The names of a [`Choice`]'s options, in order.
pub fn names<T: Choice>() -> Vec<&'static str> {
    T::ALL.iter().map(|c| c.name()).collect()
}

/// Implements [`Choice`], an inherent `name`, `Display` and `FromStr` for a
/// field-less enum: `choice!(Type, "what", LIST, [Variant => "name", …])`,
/// where `LIST` is the array of every option in display order; a name may
/// be followed by aliases, `Variant => "name" | "alias"`.
#[macro_export]
macro_rules! choice {
    ($t:ident, $what:literal, $all:expr, [$($v:ident => $name:literal $(| $alias:literal)*),+ $(,)?]) => {
        impl $t {
            /// The name used on the command line.
            pub fn name(self) -> &'static str {
                match self {
                    $($t::$v => $name),+
                }
            }
        }
        impl $crate::Choice for $t {
            const WHAT: &'static str = $what;
            const ALL: &'static [Self] = &$all;
            const ALIASES: &'static [(&'static str, Self)] = &[$($(($alias, $t::$v),)*)+];
            fn name(self) -> &'static str {
                $t::name(self)
            }
        }
        impl ::core::fmt::Display for $t {
            fn fmt(&self, f: &mut ::core::fmt::Formatter<'_>) -> ::core::fmt::Result {
                f.write_str(self.name())
            }
        }
        impl ::core::str::FromStr for $t {
            type Err = $crate::UnknownChoice;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                $crate::parse_choice(s)
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use crate::{Choice, ModelKind, Pairing, PoseStep, Scenario};

    /// Every option's name parses back to it, and a wrong name is refused
    /// with the list.
    fn round_trip<T: Choice + std::str::FromStr<Err = crate::UnknownChoice> + std::fmt::Debug>(
        count: usize,
    ) {
        assert_eq!(T::ALL.len(), count);
        for &c in T::ALL {
            assert_eq!(c.name().parse::<T>(), Ok(c));
        }
        let e = "nowhere".parse::<T>().unwrap_err();
        assert_eq!(e.given, "nowhere");
        assert_eq!(e.expected.split(", ").count(), count);
    }

    #[test]
    fn every_choice_round_trips() {
        round_trip::<PoseStep>(4);
        round_trip::<ModelKind>(4);
        round_trip::<Scenario>(8);
        round_trip::<Pairing>(2);
        assert_eq!(
            "rk4".parse::<PoseStep>().unwrap_err().to_string(),
            "unknown method 'rk4': expected one of euler, euler-new-heading, midpoint, exact"
        );
    }
}
