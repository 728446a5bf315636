//! The per-frame path allocates nothing: a counting global allocator watches the online chain
//! (predictor and decision stages) over a whole session.

// A global allocator is an unsafe trait; this one only counts and forwards to the system allocator.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use reachcast_motion::evidence::MAX_LOOKBACK;
use reachcast_motion::online::{OnlineChain, Stamp};
use reachcast_motion::reduce::ReducerKind;
use reachcast_tests::trained_on_simulation;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

/// Counts allocations of the current thread, so other test threads do not disturb the count.
struct Counting;

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|n| n.set(n.get() + 1));
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|n| n.set(n.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

#[test]
fn the_online_chain_does_not_allocate_per_frame() {
    let probe = allocations();
    drop(std::hint::black_box(vec![0u8; 16]));
    assert!(
        allocations() > probe,
        "the counter sees this thread's allocations"
    );
    // Every reducer, and one with the longest lookback, whose ring the onsets drain.
    let runs = ReducerKind::ALL.map(|reducer| (reducer, 0));
    for (reducer, lookback) in runs.into_iter().chain([(ReducerKind::Fda, MAX_LOOKBACK)]) {
        let (mut model, session) = trained_on_simulation(8, reducer, 2);
        model.rule.lookback = lookback;
        let mut chain = OnlineChain::new(&model);
        let mut commands = 0;
        let mut seeded = 0;
        let before = allocations();
        for (seq, frame) in session.frames.iter().enumerate() {
            let stamp = Stamp {
                stream: 1,
                seq: seq as u64,
            };
            let step = chain.step(stamp, frame).expect("valid frames");
            commands += usize::from(step.decision.fsm.action.is_some());
            let decision = &step.decision;
            seeded += usize::from(decision.fsm.started_accumulation() && decision.samples > 1);
        }
        let allocated = allocations() - before;
        assert_eq!(
            allocated,
            0,
            "{reducer:?}, lookback {lookback}: {allocated} allocations over {} frames",
            session.frames.len()
        );
        assert!(
            commands > 0,
            "{reducer:?}: the session exercised the command path"
        );
        assert_eq!(
            seeded > 0,
            lookback > 0,
            "{reducer:?}, lookback {lookback}: {seeded} onsets started on the REST before them"
        );
    }
}
