//! Re-keying: every key recomputed from the raw frames with new `n` and `m`, keeping the
//! motions' ids, boundaries and names (raw first makes this possible).

use crate::key::{self, KeyParams, Ranges};
use crate::pipeline::PipelineConfig;
use crate::range::{RangeError, Standardized};
use crate::standardize::StandardModel;
use crate::store::{Store, StoreError, TakeState};

#[derive(Debug, thiserror::Error)]
pub enum RekeyError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error(transparent)]
    Key(#[from] key::KeyError),
    #[error(transparent)]
    Range(#[from] RangeError),
}

/// What a re-keying did.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct RekeyReport {
    pub takes: usize,
    pub motions: usize,
    /// Motions left with their old key: their take has no calibration or no frames there.
    pub skipped: usize,
}

/// Recomputes every motion's key with `params` and `ranges`, then records them in the
/// store's meta. `progress(done, total)` counts motions.
pub fn rekey(
    store: &Store,
    params: KeyParams,
    ranges: Ranges,
    cfg: &PipelineConfig,
    model: &StandardModel,
    mut progress: impl FnMut(usize, usize),
) -> Result<RekeyReport, RekeyError> {
    let total = store.motion_count();
    let mut report = RekeyReport::default();
    let mut done = 0;
    for take in store.takes()? {
        let motions = store.motions_of_take(take.id)?;
        if motions.is_empty() || take.state == TakeState::Open {
            continue;
        }
        report.takes += 1;
        if take.calibration.is_none() {
            report.skipped += motions.len();
            continue;
        }
        // The take's own calibration and sensor order, whatever the configuration says today.
        let frames = Standardized::whole(store, &take, cfg.upper_frame, model)?;
        for m in motions {
            done += 1;
            match frames.key(m.start, m.end, m.part, cfg.sites.of(m.part), &ranges, params) {
                Ok((k, values)) if m.end > m.start + 1 => {
                    store.replace_key(m.id, k, values)?;
                    report.motions += 1;
                }
                _ => report.skipped += 1,
            }
            progress(done, total);
        }
    }
    store.set_params(params, ranges)?;
    store.flush()?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::Frame;
    use crate::ingest::Ingest;
    use crate::recording::from_clip;
    use crate::site::{Site, SiteMap};
    use crate::store::TakeSource;
    use crate::synthetic::{Actor, Performance};
    use std::path::Path;

    /// One performance captured twice, once with the sensors in the default order and once
    /// with them permuted (configured `tracker.sites` to match): the two takes give the same
    /// keys, and re-keying with the same parameters changes none of them, for either take.
    #[test]
    fn rekey_uses_each_takes_own_site_map() {
        let perf = Performance::kata(&Actor::preset(1), 1, 1.0);
        let rec = from_clip(perf.clip(100.0), Path::new("kata.bvh"), 30.0).unwrap();
        let reversed: Vec<Site> = Site::ALL.iter().rev().copied().collect();
        let permuted = SiteMap::new(reversed).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        let cfg = PipelineConfig::default();
        let model = StandardModel::default();
        let mut takes = Vec::new();
        for sites in [SiteMap::default(), permuted] {
            let src = TakeSource::Live { port: format!("/dev/tty-{}", takes.len()) };
            let take = store.begin_take("a", None, src, Some(rec.calibration), &sites, None).unwrap();
            let mut ingest = Ingest::new(&store, take, &cfg, &model, rec.calibration, &sites, None).unwrap();
            for f in &rec.frames {
                // Sensor i carries the sample of the site the map gives it.
                let mut g = Frame::new(15);
                for (i, s) in g.samples_mut().iter_mut().enumerate() {
                    *s = f.samples()[sites.site(i).unwrap().default_index()];
                }
                ingest.push(&g).unwrap();
            }
            ingest.finish().unwrap();
            takes.push(take);
        }
        let keys = |t| -> Vec<(u64, u64, String)> {
            store.motions_of_take(t).unwrap().iter().map(|m| (m.start, m.end, m.key.to_string())).collect()
        };
        let before = [keys(takes[0]), keys(takes[1])];
        assert!(before[0].len() > 10, "{} motions", before[0].len());
        assert_eq!(before[0], before[1], "the permuted capture keys alike");
        let params = cfg.key_params().unwrap();
        let report = rekey(&store, params, cfg.ranges_or_default(&model), &cfg, &model, |_, _| {}).unwrap();
        assert_eq!(report.skipped, 0);
        assert_eq!([keys(takes[0]), keys(takes[1])], before, "re-keying changed keys");
    }
}
