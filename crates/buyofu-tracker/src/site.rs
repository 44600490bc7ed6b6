//! Body sites and the sensor index → site map.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Where a sensor sits on the body.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Site {
    Head,
    Chest,
    Waist,
    RightUpperArm,
    RightForearm,
    RightHand,
    LeftUpperArm,
    LeftForearm,
    LeftHand,
    RightThigh,
    RightShin,
    RightFoot,
    LeftThigh,
    LeftShin,
    LeftFoot,
}

impl Site {
    /// The 15 default sites in sensor index order (DESIGN.md, Conventions: Sensors).
    pub const ALL: [Site; 15] = [
        Site::Head,
        Site::Chest,
        Site::Waist,
        Site::RightUpperArm,
        Site::RightForearm,
        Site::RightHand,
        Site::LeftUpperArm,
        Site::LeftForearm,
        Site::LeftHand,
        Site::RightThigh,
        Site::RightShin,
        Site::RightFoot,
        Site::LeftThigh,
        Site::LeftShin,
        Site::LeftFoot,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Site::Head => "head",
            Site::Chest => "chest",
            Site::Waist => "waist",
            Site::RightUpperArm => "right_upper_arm",
            Site::RightForearm => "right_forearm",
            Site::RightHand => "right_hand",
            Site::LeftUpperArm => "left_upper_arm",
            Site::LeftForearm => "left_forearm",
            Site::LeftHand => "left_hand",
            Site::RightThigh => "right_thigh",
            Site::RightShin => "right_shin",
            Site::RightFoot => "right_foot",
            Site::LeftThigh => "left_thigh",
            Site::LeftShin => "left_shin",
            Site::LeftFoot => "left_foot",
        }
    }

    /// Index of this site in the default order.
    pub fn default_index(self) -> usize {
        Site::ALL.iter().position(|&s| s == self).expect("every site is in ALL")
    }
}

impl fmt::Display for Site {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[derive(Debug, thiserror::Error)]
#[error("unknown site '{0}' (known: head, chest, waist, right_upper_arm, right_forearm, right_hand, left_upper_arm, left_forearm, left_hand, right_thigh, right_shin, right_foot, left_thigh, left_shin, left_foot)")]
pub struct UnknownSite(pub String);

impl FromStr for Site {
    type Err = UnknownSite;
    fn from_str(s: &str) -> Result<Site, UnknownSite> {
        Site::ALL.iter().copied().find(|site| site.name() == s).ok_or_else(|| UnknownSite(s.to_string()))
    }
}

/// Sensor index → site, from configuration. Index i is the i-th receiver in ascending
/// FBB address (Flock) or station number (Liberty).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SiteMap {
    sites: Vec<Site>,
}

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum SiteMapError {
    #[error("site map lists {0} sensors; at most {max} are supported", max = crate::frame::MAX_SENSORS)]
    TooMany(usize),
    #[error("site {0} appears twice in the site map")]
    Duplicate(Site),
}

impl SiteMap {
    pub fn new(sites: Vec<Site>) -> Result<SiteMap, SiteMapError> {
        if sites.len() > crate::frame::MAX_SENSORS {
            return Err(SiteMapError::TooMany(sites.len()));
        }
        for (i, s) in sites.iter().enumerate() {
            if sites[..i].contains(s) {
                return Err(SiteMapError::Duplicate(*s));
            }
        }
        Ok(SiteMap { sites })
    }

    /// The first `n` default sites (n ≤ 15).
    pub fn default_for(n: usize) -> SiteMap {
        SiteMap { sites: Site::ALL[..n.min(15)].to_vec() }
    }

    pub fn len(&self) -> usize {
        self.sites.len()
    }

    pub fn is_empty(&self) -> bool {
        self.sites.is_empty()
    }

    pub fn site(&self, index: usize) -> Option<Site> {
        self.sites.get(index).copied()
    }

    pub fn index_of(&self, site: Site) -> Option<usize> {
        self.sites.iter().position(|&s| s == site)
    }

    pub fn sites(&self) -> &[Site] {
        &self.sites
    }
}

impl Default for SiteMap {
    fn default() -> Self {
        SiteMap::default_for(15)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for s in Site::ALL {
            assert_eq!(s.name().parse::<Site>().unwrap(), s);
        }
        assert!("elbow".parse::<Site>().is_err());
    }

    #[test]
    fn default_map_is_the_conventions_order() {
        let m = SiteMap::default();
        assert_eq!(m.len(), 15);
        assert_eq!(m.site(0), Some(Site::Head));
        assert_eq!(m.site(2), Some(Site::Waist));
        assert_eq!(m.site(14), Some(Site::LeftFoot));
        assert_eq!(m.index_of(Site::RightHand), Some(5));
    }

    #[test]
    fn duplicates_are_refused() {
        assert_eq!(SiteMap::new(vec![Site::Head, Site::Head]), Err(SiteMapError::Duplicate(Site::Head)));
    }
}
