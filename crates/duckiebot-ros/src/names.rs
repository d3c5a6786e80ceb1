//! ROS 1's command-line conventions, as `rosrun` and `roslaunch` pass them:
//! `_param:=value` (a private parameter), `from:=to` (a remapping),
//! `__name:=`, `__ns:=`, `__master:=`, `__ip:=`/`__hostname:=` (the rest
//! of `__` are accepted and ignored: `__log`). Names resolve as ROS's do:
//! `/abs`, `rel` in the namespace, `~priv` under the node.

use std::collections::BTreeMap;

/// The node's name, namespace, remappings and private parameters given on
/// its command line.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RosArgs {
    /// `__name:=`.
    pub name: Option<String>,
    /// `__ns:=`.
    pub ns: Option<String>,
    /// `__master:=`.
    pub master: Option<String>,
    /// `__hostname:=` or `__ip:=`.
    pub host: Option<String>,
    /// `from:=to`, as given.
    pub remaps: Vec<(String, String)>,
    /// `_param:=value`, without the underscore.
    pub params: BTreeMap<String, String>,
}

impl RosArgs {
    /// Reads `args` (the program's, without its name); anything else than
    /// `a:=b` is an error naming it.
    pub fn parse<I: IntoIterator<Item = String>>(args: I) -> Result<Self, String> {
        let mut out = Self::default();
        for arg in args {
            let Some((from, to)) = arg.split_once(":=") else {
                return Err(format!(
                    "'{arg}': arguments are ROS's `name:=value` (`_param:=value`, `from:=to`, `__name:=`, `__ns:=`); see --help"
                ));
            };
            if from.is_empty() || to.is_empty() {
                return Err(format!("'{arg}': both sides of := must be given"));
            }
            let to = to.to_string();
            match from {
                "__name" => out.name = Some(to),
                "__ns" => out.ns = Some(to),
                "__master" => out.master = Some(to),
                "__hostname" | "__ip" => out.host = Some(to),
                f if f.starts_with("__") => {}
                f if f.starts_with('_') => {
                    out.params.insert(f[1..].to_string(), to);
                }
                f => out.remaps.push((f.to_string(), to)),
            }
        }
        Ok(out)
    }
}

/// Checks a ROS graph name: letters, digits, `_` and `/` (a `~` first),
/// a letter (or `/`, `~`) first.
pub fn check_name(name: &str) -> Result<(), String> {
    let body = name.strip_prefix('~').unwrap_or(name);
    let ok = !name.is_empty()
        && body
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/')
        && body
            .chars()
            .next()
            .is_none_or(|c| c.is_ascii_alphabetic() || c == '/')
        && !body.contains("//");
    if ok {
        Ok(())
    } else {
        Err(format!(
            "'{name}' is not a ROS name (letters, digits, _ and /, starting with a letter, / or ~)"
        ))
    }
}

/// Resolves names in a namespace, for a node, with remappings.
#[derive(Debug, Clone, PartialEq)]
pub struct Resolver {
    /// The namespace, absolute, without a trailing `/` ("" for the root).
    pub ns: String,
    /// The node's full name (`/ns/name`).
    pub node: String,
    remaps: Vec<(String, String)>,
}

impl Resolver {
    /// For the node `name` in namespace `ns`, with `remaps` (each side
    /// resolved here, as ROS does).
    pub fn new(ns: &str, name: &str, remaps: &[(String, String)]) -> Result<Self, String> {
        check_name(ns)?;
        check_name(name)?;
        if name.contains('/') || name.starts_with('~') {
            return Err(format!(
                "node name '{name}' must be a base name (no / or ~)"
            ));
        }
        let ns = format!("/{}", ns.trim_matches('/'));
        let ns = if ns == "/" { String::new() } else { ns };
        let mut r = Self {
            node: format!("{ns}/{name}"),
            ns,
            remaps: Vec::new(),
        };
        let mut resolved = Vec::new();
        for (from, to) in remaps {
            check_name(from)?;
            check_name(to)?;
            resolved.push((r.plain(from), r.plain(to)));
        }
        r.remaps = resolved;
        Ok(r)
    }

    /// `name` resolved without remapping.
    fn plain(&self, name: &str) -> String {
        let full = if name.starts_with('/') {
            name.to_string()
        } else if let Some(private) = name.strip_prefix('~') {
            format!("{}/{}", self.node, private.trim_start_matches('/'))
        } else {
            format!("{}/{}", self.ns, name)
        };
        full.trim_end_matches('/').to_string()
    }

    /// `name` resolved, then remapped.
    pub fn resolve(&self, name: &str) -> String {
        let full = self.plain(name);
        self.remaps
            .iter()
            .find(|(from, _)| *from == full)
            .map_or(full, |(_, to)| to.clone())
    }
}
