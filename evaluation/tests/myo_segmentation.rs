//! The segmentation of the shared real two-Myo recordings (skipped, with a message, when they are
//! not there).

use reachcast_datasets::open;
use reachcast_evaluation::movements::segmentation_for;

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
