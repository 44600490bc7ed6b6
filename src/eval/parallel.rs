//! Settings scored side by side: `--choose` tries hundreds of settings, each independent of
//! the others, and one core did them one after another while the rest of the machine idled.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;

/// How many threads [`ordered_map`] uses for `items` items: one per core, at most one per item.
pub fn threads(items: usize) -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get()).min(items).max(1)
}

/// `f` of every item, on [`threads`] threads, returned in the items' order; `done(i, &r)`
/// hears each result in that order too, as soon as it and every one before it are in, so
/// progress reads as if the items had been done one by one. The results are those of a
/// sequential map: each item is given to exactly one call of `f`.
pub fn ordered_map<T: Sync, R: Send>(
    items: &[T],
    f: impl Fn(&T) -> R + Sync,
    mut done: impl FnMut(usize, &R),
) -> Vec<R> {
    let mut out: Vec<Option<R>> = (0..items.len()).map(|_| None).collect();
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::channel::<(usize, R)>();
    std::thread::scope(|s| {
        for _ in 0..threads(items.len()) {
            let (tx, next, f) = (tx.clone(), &next, &f);
            s.spawn(move || loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(item) = items.get(i) else { break };
                if tx.send((i, f(item))).is_err() {
                    break;
                }
            });
        }
        drop(tx);
        let mut heard = 0;
        for (i, r) in rx {
            out[i] = Some(r);
            while let Some(Some(r)) = out.get(heard) {
                done(heard, r);
                heard += 1;
            }
        }
    });
    out.into_iter().map(|r| r.expect("every item is mapped once")).collect()
}

/// The best of `items`, scored side by side: `f` of every item ([`ordered_map`]), `progress`
/// hearing each success in the items' order; the highest `score` wins, a tie (within 1e-9)
/// going to the earlier item. Returns the winner's index (None: no items) and every result,
/// or the first error in the items' order.
pub fn best_of<T: Sync, C: Send, E: Send>(
    items: &[T],
    f: impl Fn(&T) -> Result<C, E> + Sync,
    score: impl Fn(&C) -> f64,
    mut progress: impl FnMut(&C),
) -> Result<(Option<usize>, Vec<C>), E> {
    let results = ordered_map(items, f, |_, r| {
        if let Ok(c) = r {
            progress(c)
        }
    });
    let all: Vec<C> = results.into_iter().collect::<Result<_, _>>()?;
    let mut best: Option<(usize, f64)> = None;
    for (i, c) in all.iter().enumerate() {
        let s = score(c);
        if best.is_none_or(|(_, b)| s > b + 1e-9) {
            best = Some((i, s));
        }
    }
    Ok((best.map(|(i, _)| i), all))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_and_progress_come_in_the_items_order() {
        // Later items finish first (earlier ones sleep longer), yet both come in order.
        let items: Vec<u64> = (0..23).collect();
        let mut heard = Vec::new();
        let out = ordered_map(
            &items,
            |&i| {
                std::thread::sleep(std::time::Duration::from_millis(23 - i));
                i * i
            },
            |i, &r| heard.push((i, r)),
        );
        assert_eq!(out, items.iter().map(|i| i * i).collect::<Vec<_>>());
        assert_eq!(heard, out.iter().enumerate().map(|(i, &r)| (i, r)).collect::<Vec<_>>());
        assert!(ordered_map(&[] as &[u8], |&x| x, |_, _| panic!("nothing to hear")).is_empty());
    }

    #[test]
    fn the_best_is_the_highest_ties_to_the_earlier_and_an_error_stops_it() {
        let scores = [0.5, 0.9, 0.3, 0.9 + 1e-12, 0.1];
        let mut heard = Vec::new();
        let (best, all) = best_of(&scores, |&s| Ok::<f64, ()>(s), |&s| s, |&s| heard.push(s)).unwrap();
        assert_eq!((best, all.as_slice(), heard.as_slice()), (Some(1), &scores[..], &scores[..]));
        let failing = best_of(&scores, |&s| if s < 0.4 { Err(s) } else { Ok(s) }, |&s| s, |_| {});
        assert_eq!(failing.unwrap_err(), 0.3);
        assert_eq!(best_of(&[] as &[f64], |&s| Ok::<f64, ()>(s), |&s| s, |_| {}), Ok((None, vec![])));
    }
}
