//! TEMPORARY local scaffold (not committed): replaced by the detector branch.
use crate::site::Site;
use crate::standardize::StdFrame;
use serde::{Deserialize, Serialize};
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum BoundaryMode {
    Supplied,
    Detected,
    #[default]
    Both,
}
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct DetectorConfig {}
pub struct PartDetector {}
impl PartDetector {
    pub fn new(_cfg: &DetectorConfig, _fps: f32, _sites: &[Site]) -> PartDetector {
        PartDetector {}
    }
    pub fn push(&mut self, _seq: u64, _f: &StdFrame) -> Option<u64> {
        None
    }
    pub fn lookahead(&self) -> u64 {
        0
    }
    pub fn finish(&mut self) -> Option<u64> {
        None
    }
}
