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
}
