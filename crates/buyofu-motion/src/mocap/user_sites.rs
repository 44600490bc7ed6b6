//! The user's own site mapping: `--sites FILE.toml`, for anything the matcher cannot decide.
//!
//! One TOML table, one key per site (the site names of [`Site`]: `head`, `chest`, `waist`,
//! `right_upper_arm`, …, `left_foot`); the value is either a joint name, which puts the site
//! at that joint and orients it with the joint:
//!
//! ```toml
//! right_hand = "RHand"
//! ```
//!
//! or a table `{ joint = "A", to = "B", t = 0.5 }`: the site sits the fraction `t` of the
//! way from joint `A` to joint `B` (`t` from 0 to 1; `to` defaults to `A`, `t` to 0.5 when
//! `to` is given and to 0 otherwise) and turns with `A`:
//!
//! ```toml
//! right_forearm = { joint = "RArm2", to = "RHand", t = 0.5 }
//! ```
//!
//! Joint names match exactly, else ignoring case. Sites given override the matcher's
//! choice; the others come from the matcher (or the profile), and when the matcher cannot
//! place the skeleton at all the file must give all 15. Errors name the file and line.

use crate::mocap::skeleton::Skeleton;
use crate::site::Site;
use std::path::{Path, PathBuf};

/// One site as the user placed it.
#[derive(Clone, Debug, PartialEq)]
pub struct UserSite {
    pub site: Site,
    /// The joint the site turns with (and starts from).
    pub joint: String,
    /// The segment's far end (None: the joint itself).
    pub to: Option<String>,
    /// Fraction of the way from `joint` to `to`.
    pub t: f32,
    /// Line in the file (1-based).
    pub line: usize,
}

/// A `--sites` file, read and checked (not yet against a skeleton).
#[derive(Clone, Debug, PartialEq)]
pub struct UserSites {
    pub path: PathBuf,
    /// In the order of [`Site::ALL`].
    pub sites: Vec<UserSite>,
}

#[derive(Debug, thiserror::Error)]
pub enum SitesError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}:{line}: {msg}")]
    At { path: String, line: usize, msg: String },
}

/// A user site resolved on one skeleton: joint indices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Resolved {
    pub site: Site,
    pub orient: usize,
    pub from: usize,
    pub to: usize,
    pub t: f32,
}

fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())].iter().filter(|&&b| b == b'\n').count() + 1
}

impl UserSites {
    /// Reads and checks a sites file.
    pub fn read(path: &Path) -> Result<UserSites, SitesError> {
        let bytes =
            std::fs::read(path).map_err(|source| SitesError::Io { path: path.display().to_string(), source })?;
        let text = String::from_utf8(bytes).map_err(|e| SitesError::At {
            path: path.display().to_string(),
            line: line_of(&String::from_utf8_lossy(e.as_bytes()), e.utf8_error().valid_up_to()),
            msg: "not UTF-8 (TOML files are UTF-8)".into(),
        })?;
        UserSites::parse(&text, path)
    }

    /// Parses sites-file text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<UserSites, SitesError> {
        use toml::Spanned;
        let at = |offset: usize, msg: String| SitesError::At {
            path: path.display().to_string(),
            line: line_of(text, offset),
            msg,
        };
        let table: std::collections::BTreeMap<Spanned<String>, Spanned<toml::Value>> =
            toml::from_str(text).map_err(|e| {
                let offset = e.span().map_or(0, |s| s.start);
                at(offset, e.message().trim().to_string())
            })?;
        let mut sites: Vec<UserSite> = Vec::new();
        for (key, value) in &table {
            let offset = key.span().start;
            let line = line_of(text, offset);
            let site: Site = key.get_ref().parse().map_err(|e: crate::site::UnknownSite| at(offset, e.to_string()))?;
            let name = |v: &toml::Value, what: &str| -> Result<String, SitesError> {
                match v.as_str().map(str::trim) {
                    Some(s) if !s.is_empty() => Ok(s.to_string()),
                    _ => Err(at(offset, format!("{site}: {what} must be a joint name (a non-empty string)"))),
                }
            };
            let entry = match value.get_ref() {
                toml::Value::String(_) => {
                    UserSite { site, joint: name(value.get_ref(), "the value")?, to: None, t: 0.0, line }
                }
                toml::Value::Table(t) => {
                    if let Some(k) = t.keys().find(|k| !matches!(k.as_str(), "joint" | "to" | "t")) {
                        return Err(at(offset, format!("{site}: unknown field '{k}' (joint, to, t)")));
                    }
                    let joint = match t.get("joint") {
                        Some(v) => name(v, "joint")?,
                        None => return Err(at(offset, format!("{site}: the table needs joint = \"NAME\""))),
                    };
                    let to = t.get("to").map(|v| name(v, "to")).transpose()?;
                    let t_val = match t.get("t") {
                        None => {
                            if to.is_some() {
                                0.5
                            } else {
                                0.0
                            }
                        }
                        Some(v) => {
                            let f = v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
                            match f {
                                Some(f) if (0.0..=1.0).contains(&f) => f as f32,
                                _ => {
                                    return Err(at(offset, format!("{site}: t must be a number from 0 to 1, not {v}")))
                                }
                            }
                        }
                    };
                    if to.is_none() && t_val != 0.0 {
                        return Err(at(
                            offset,
                            format!("{site}: t = {t_val} needs to = \"JOINT\" (the segment's end)"),
                        ));
                    }
                    UserSite { site, joint, to, t: t_val, line }
                }
                other => {
                    return Err(at(
                        offset,
                        format!(
                            "{site}: expected a joint name or {{ joint = …, to = …, t = … }}, found {}",
                            other.type_str()
                        ),
                    ))
                }
            };
            sites.push(entry);
        }
        sites.sort_by_key(|s| s.site.default_index());
        Ok(UserSites { path: path.to_path_buf(), sites })
    }

    /// The site's entry, if the file gives it.
    pub fn get(&self, site: Site) -> Option<&UserSite> {
        self.sites.iter().find(|s| s.site == site)
    }

    /// True when the file places all 15 sites.
    pub fn complete(&self) -> bool {
        self.sites.len() == Site::ALL.len()
    }

    /// The entries on `skeleton`'s joints; an unknown joint is an error at its line, with
    /// the joints the skeleton has.
    pub fn resolve(&self, skeleton: &Skeleton) -> Result<Vec<Resolved>, SitesError> {
        let find = |n: &str, line: usize, site: Site| {
            skeleton.joints().iter().position(|j| j.name == n).or_else(|| skeleton.find(n)).ok_or_else(|| {
                let names: Vec<&str> = skeleton.joints().iter().map(|j| j.name.as_str()).collect();
                SitesError::At {
                    path: self.path.display().to_string(),
                    line,
                    msg: format!("{site}: no joint '{n}' in this skeleton (joints: {})", names.join(", ")),
                }
            })
        };
        self.sites
            .iter()
            .map(|u| {
                let from = find(&u.joint, u.line, u.site)?;
                let to = match &u.to {
                    Some(n) => find(n, u.line, u.site)?,
                    None => from,
                };
                Ok(Resolved { site: u.site, orient: from, from, to, t: u.t })
            })
            .collect()
    }

    /// Why a site sits where it does, for `buyofu inspect`.
    pub fn why(&self, u: &UserSite) -> String {
        let place = match &u.to {
            Some(to) => format!("'{}' → '{to}' at t = {}", u.joint, u.t),
            None => format!("'{}'", u.joint),
        };
        format!("{place}: given in {}:{}", self.path.display(), u.line)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_forms_and_defaults() {
        let text = "# mine\nright_hand = \"RHand\"\nright_forearm = { joint = \"RArm2\", to = \"RHand\", t = 0.25 }\nhead = { joint = \"Head\", to = \"Head_end\" }\n";
        let s = UserSites::parse(text, Path::new("s.toml")).unwrap();
        assert_eq!(s.sites.len(), 3);
        assert_eq!(s.sites[0].site, Site::Head);
        assert_eq!((s.sites[0].t, s.sites[0].line), (0.5, 4));
        let f = s.get(Site::RightForearm).unwrap();
        assert_eq!((f.joint.as_str(), f.to.as_deref(), f.t, f.line), ("RArm2", Some("RHand"), 0.25, 3));
        let h = s.get(Site::RightHand).unwrap();
        assert_eq!((h.to.as_ref(), h.t, h.line), (None, 0.0, 2));
    }

    #[test]
    fn errors_name_file_and_line() {
        for (text, line, needle) in [
            ("\nhand = \"RHand\"\n", 2, "unknown site 'hand'"),
            (
                "head = \"Head\"\nright_hand = { joint = \"A\", to = \"B\", t = 2 }\n",
                2,
                "t must be a number from 0 to 1",
            ),
            ("right_hand = { to = \"B\" }\n", 1, "needs joint"),
            ("right_hand = { joint = \"A\", colour = 1 }\n", 1, "unknown field 'colour'"),
            ("right_hand = 3\n", 1, "found integer"),
            ("right_hand = \"\"\n", 1, "non-empty"),
            ("head = \"A\"\n\nhead = \"B\"\n", 3, "duplicate"),
            ("head = \n", 1, ""),
            ("right_hand = { joint = \"A\", t = 0.5 }\n", 1, "needs to"),
        ] {
            let e = UserSites::parse(text, Path::new("s.toml")).unwrap_err().to_string();
            assert!(e.starts_with(&format!("s.toml:{line}: ")) && e.contains(needle), "{text:?}: {e}");
        }
    }

    #[test]
    fn unknown_joints_are_refused_at_their_line() {
        let s = UserSites::parse("\nwaist = \"hips\"\nhead = \"Skull\"\n", Path::new("s.toml")).unwrap();
        let sk = crate::mocap::rig::tests::mixamo();
        let e = s.resolve(&sk).unwrap_err().to_string();
        assert!(e.starts_with("s.toml:3: head: no joint 'Skull'"), "{e}");
        let s = UserSites::parse("waist = \"MIXAMORIG:HIPS\"\n", Path::new("s.toml")).unwrap();
        assert_eq!(s.resolve(&sk).unwrap()[0].from, 0);
    }
}
