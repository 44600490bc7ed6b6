//! The teacher motions `knn:K` votes with: every named motion's key as a pattern under its
//! canonical name, per part, and every range that all five parts share with one name (the
//! body's teachers). One builder for the evaluation and the daemon, so that both vote alike.

use crate::name::Name;
use crate::part::Part;
use crate::pattern::Pattern;
use crate::store::{MotionRecord, Store, StoreError, TakeId};
use std::borrow::Borrow;
use std::collections::BTreeMap;

/// Teacher patterns, per part and per shared range.
#[derive(Clone, Debug, Default)]
pub struct Teachers {
    parts: [Vec<(String, Pattern)>; 5],
    bodies: Vec<(String, Vec<(Part, Pattern)>)>,
    /// Where each body teacher lies: (take, start, end), parallel to `bodies`.
    body_spans: Vec<(TakeId, u64, u64)>,
}

/// Per part, the motion standing for a range: (id, canonical name, key).
type Standing = [Option<(u64, String, Pattern)>; 5];

impl Teachers {
    /// The teachers among `motions`: those with a name. A range is a body teacher when all
    /// five parts have a motion there and all of them carry the same name; where a part has
    /// several, the lowest id stands for it (as in body search).
    pub fn of<R: Borrow<MotionRecord>>(motions: impl IntoIterator<Item = R>) -> Teachers {
        let mut t = Teachers::default();
        let mut by_range: BTreeMap<(u64, u64, u64), Standing> = BTreeMap::new();
        for r in motions {
            let m = r.borrow();
            let Some(name) = m.name.as_deref().map(Name::canonical) else { continue };
            let pattern = Pattern::of_key(&m.key);
            t.parts[m.part.index()].push((name.clone(), pattern.clone()));
            let slot = &mut by_range.entry((m.take.0, m.start, m.end)).or_default()[m.part.index()];
            if slot.as_ref().is_none_or(|(id, _, _)| m.id.0 < *id) {
                *slot = Some((m.id.0, name, pattern));
            }
        }
        for (span, slots) in by_range {
            let span = (TakeId(span.0), span.1, span.2);
            let Some(first) = slots[0].as_ref().map(|(_, n, _)| n.clone()) else { continue };
            if slots.iter().all(|s| s.as_ref().is_some_and(|(_, n, _)| *n == first)) {
                let pats = Part::ALL.iter().zip(slots).map(|(&p, s)| (p, s.expect("checked").2)).collect();
                t.bodies.push((first, pats));
                t.body_spans.push(span);
            }
        }
        t
    }

    /// The teachers of a database: the named motions of its takes not discarded.
    pub fn from_store(store: &Store) -> Result<Teachers, StoreError> {
        let mut named = Vec::new();
        for m in store.all_motions()? {
            let m = m?;
            if m.name.is_some() {
                named.push(m);
            }
        }
        Ok(Teachers::of(named))
    }

    /// One part's teachers: (canonical name, key as pattern).
    pub fn part(&self, part: Part) -> &[(String, Pattern)] {
        &self.parts[part.index()]
    }

    /// The body's teachers: (canonical name, the five parts' keys).
    pub fn bodies(&self) -> &[(String, Vec<(Part, Pattern)>)] {
        &self.bodies
    }

    /// The body's teachers with where they lie: (canonical name, take, start, end), the
    /// range's frames `[start, end)`.
    pub fn body_spans(&self) -> impl Iterator<Item = (&str, TakeId, u64, u64)> + '_ {
        self.bodies.iter().zip(&self.body_spans).map(|((n, _), &(t, a, b))| (n.as_str(), t, a, b))
    }

    /// Whether `name` (canonical) has a teacher motion of `part`.
    pub fn teaches(&self, part: Part, name: &str) -> bool {
        self.part(part).iter().any(|(n, _)| n == name)
    }

    /// Whether `name` (canonical) has a teacher range.
    pub fn teaches_body(&self, name: &str) -> bool {
        self.bodies.iter().any(|(n, _)| n == name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::key::KeyParams;

    fn rec(id: u64, part: Part, start: u64, name: Option<&str>) -> MotionRecord {
        MotionRecord::for_test(id, 1, part, (start, start + 10), &"ABCDE".repeat(6), KeyParams { n: 5, m: 5 }, name)
    }

    #[test]
    fn named_motions_teach_their_part_and_whole_named_ranges_the_body() {
        let mut ms: Vec<MotionRecord> =
            Part::ALL.iter().enumerate().map(|(i, &p)| rec(i as u64, p, 0, Some("AgeUke"))).collect();
        // A second range: four parts named alike, the legs otherwise — no body teacher.
        ms.extend(
            Part::ALL
                .iter()
                .enumerate()
                .map(|(i, &p)| rec(10 + i as u64, p, 20, Some(if p == Part::Legs { "MaeGeri" } else { "Empi" }))),
        );
        ms.push(rec(30, Part::Head, 40, None));
        let t = Teachers::of(&ms);
        assert_eq!(t.part(Part::Head).len(), 2);
        assert!(t.teaches(Part::Legs, "mae geri") && !t.teaches(Part::Head, "mae geri"));
        assert_eq!(t.bodies().len(), 1);
        assert_eq!(t.bodies()[0].0, "age uke");
        assert!(t.teaches_body("age uke") && !t.teaches_body("empi"));
        assert_eq!(t.body_spans().collect::<Vec<_>>(), [("age uke", TakeId(1), 0, 10)]);
    }
}
