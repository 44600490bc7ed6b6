//! The frame writer does not allocate per frame: only when a full block goes to sled.
//!
//! A counting global allocator (per thread, so that the harness's other threads do not
//! count) watches the steady state of `FrameWriter::append`.

mod alloc_count;

use alloc_count::allocs;
use buyofu::frame::{Frame, Pose, Sample};
use buyofu::store::{Store, StoreOptions, TakeSource, FLUSH_INTERVAL};

#[test]
fn store_append_does_not_allocate_within_a_block() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open_with(dir.path(), StoreOptions { block_frames: 30 }).unwrap();
    let take = store
        .begin_take(
            "alloc",
            None,
            TakeSource::Live { port: "/dev/null".into() },
            None,
            &buyofu::site::SiteMap::default(),
            None,
        )
        .unwrap();
    let mut w = store.frame_writer(take).unwrap();
    let mut f = Frame::new(15);
    for s in f.samples_mut() {
        *s = Sample::valid(Pose::IDENTITY);
    }
    // Warm up: the first block, one flush.
    for seq in 0..30 {
        w.append(seq, &f).unwrap();
    }
    w.flush().unwrap();
    let before = allocs();
    for seq in 30..59 {
        f.received_ns = seq;
        w.append(seq, &f).unwrap();
        w.maybe_flush(FLUSH_INTERVAL * 1000).unwrap();
    }
    assert_eq!(allocs() - before, 0, "29 appends within one block");
    // The 30th fills the block: written to sled (which allocates), once per block.
    w.append(59, &f).unwrap();
    assert!(allocs() > before);
    assert_eq!(w.close().unwrap().frames, 60);
}
