//! The segmentation of the shared real two-Myo recordings (skipped, with a message, when they are
//! not there).

use reachcast_datasets::open;
use reachcast_evaluation::movements::{part_at_rest, segmentation_for};

#[test]
fn real_recordings_segment_into_about_four_movements_per_repetition() {
    let Some(dir) = reachcast_tests::shared_data("myo-reaching-5dir") else {
        return;
    };
    let sut = open(&dir).unwrap();
    let params = segmentation_for(sut.format);
    for (k, session) in sut.sessions.iter().enumerate() {
        let movements = params.segment(&session.frames).unwrap().movements();
        // About 6 repetitions of 4 movements each, and no merged repetition.
        let task = k + 1;
        assert!(
            (20..=36).contains(&movements.len()),
            "task {task}: {} movements",
            movements.len()
        );
        let longest = movements.iter().map(|m| m.len()).max().unwrap();
        assert!(
            longest <= 250,
            "task {task}: a movement of {longest} frames"
        );
    }
    // The paper's parameters find nothing here (no rest at the ends): the data's README says so.
    let paper = reachcast_motion::segmentation::SegmentationParams::default();
    let none = paper.segment(&sut.sessions[0].frames).unwrap().movements();
    assert!(
        none.len() <= 2,
        "{} movements with the paper's parameters",
        none.len()
    );
}

/// The development part of every shared rosbag holds two repetitions: one movement each, from the
/// reach's onset to the return's end, none merging the two.
#[test]
fn real_rosbags_segment_into_one_movement_per_repetition() {
    let Some(dir) = reachcast_tests::shared_data("myo-franka-9dir") else {
        return;
    };
    let sut = open(&dir).unwrap();
    let params = segmentation_for(sut.format);
    let counts: Vec<usize> = sut
        .sessions
        .iter()
        .map(|s| params.segment(&s.frames).unwrap().movements().len())
        .collect();
    assert_eq!(counts.len(), 54);
    let exactly_two = counts.iter().filter(|&&n| n == 2).count();
    assert!(exactly_two >= 50, "{counts:?}");
    assert!(counts.iter().all(|&n| (2..=3).contains(&n)), "{counts:?}");
    // The repetitions last 4.5-7.8 s by the data's README, bridged holds add a little; where the
    // rest reference at a file's end is short, a repetition may come out in pieces.
    let lengths: Vec<usize> = sut
        .sessions
        .iter()
        .flat_map(|s| params.segment(&s.frames).unwrap().movements())
        .map(|m| m.len())
        .collect();
    let pieces = lengths.iter().filter(|&&n| n < 300).count();
    assert!(pieces <= 4, "{pieces} movements under 3 s: {lengths:?}");
    assert!(lengths.iter().all(|&n| n <= 1100), "{lengths:?}");
    // The paper's parameters cut the repetitions into their parts.
    let paper = reachcast_motion::segmentation::SegmentationParams::default();
    let parts: usize = sut
        .sessions
        .iter()
        .map(|s| paper.segment(&s.frames).unwrap().movements().len())
        .sum();
    assert!(parts > 200, "{parts} movements with the paper's parameters");

    // Halves cut in the rest between the repetitions hold one whole repetition each; halves cut
    // by frames alone cut some in two.
    let halves = |at_rest: bool| -> Vec<[usize; 2]> {
        sut.sessions
            .iter()
            .map(|s| {
                [(0.0, 0.5), (0.5, 1.0)].map(|(from, to)| {
                    let part = match at_rest {
                        true => part_at_rest(s, from, to, &params).unwrap(),
                        false => s.part(from, to).unwrap(),
                    };
                    params.segment(&part.frames).unwrap().movements().len()
                })
            })
            .collect()
    };
    let at_rest = halves(true);
    let whole = at_rest.iter().filter(|h| **h == [1, 1]).count();
    assert!(whole >= 50, "{at_rest:?}");
    // One file's repetitions all lie before its middle: its later half holds none.
    let empty = at_rest.iter().flatten().filter(|&&n| n == 0).count();
    assert!(empty <= 1, "{at_rest:?}");
    let by_frames = halves(false);
    // Measured: 52 files of 54 at rest, 25 by frames.
    assert!(
        by_frames.iter().filter(|h| **h == [1, 1]).count() + 10 < whole,
        "{by_frames:?}"
    );
}
