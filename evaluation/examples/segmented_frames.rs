//! Writes the first subject of a folder of recordings as reachcast segments it: every session's
//! frames, and every labelled movement with the blocked fold it is tested in. What
//! `tools/reference/feature_study.py` (two-Myo files) and `tools/reference/rosbag_study.py`
//! (rosbags) compute their features beside, from the raw files; `tools/reference/study.sh` runs
//! both.
//!
//! `cargo run -p reachcast-evaluation --example segmented_frames -- DATA OUT_DIR`
//!
//! `OUT_DIR/movements.csv`: `movement,fold,class,session,start,end` (frames, end exclusive;
//! `session` is the recording's session number, a two-Myo task's number);
//! `OUT_DIR/frames-<session>.csv`: the 28 channels of every frame, with a header of their names.

use std::fmt::Write;

use reachcast_datasets::open;
use reachcast_evaluation::Subject;
use reachcast_evaluation::folds::Split;
use reachcast_evaluation::movements::segmentation_for;
use reachcast_evaluation::train::{TrainOptions, movement_folds};
use reachcast_motion::CHANNEL_NAMES;
use reachcast_motion::reduce::{ReducerKind, ReducerParams};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [data, out] = &args[..] else {
        return Err("give DATA OUT_DIR".into());
    };
    let dataset = open(data)?;
    let subject = Subject::group(dataset.sessions, &segmentation_for(dataset.format))?
        .into_iter()
        .next()
        .ok_or("no subject")?;
    let options = TrainOptions::new(ReducerParams::new(ReducerKind::Fda)).check()?;
    let fold_of = movement_folds(&subject, &options, Split::Blocked)?;
    std::fs::create_dir_all(out)?;
    let mut movements = String::from("movement,fold,class,session,start,end\n");
    for (i, m) in subject.movements.iter().enumerate() {
        let session = subject.sessions[m.session].session;
        let (start, end) = (m.frames.start, m.frames.end);
        writeln!(
            movements,
            "{i},{},{},{session},{start},{end}",
            fold_of[i], m.class
        )?;
    }
    std::fs::write(format!("{out}/movements.csv"), movements)?;
    for session in &subject.sessions {
        let mut frames = CHANNEL_NAMES.join(",") + "\n";
        for frame in &session.frames {
            let row: Vec<String> = frame.iter().map(f64::to_string).collect();
            writeln!(frames, "{}", row.join(","))?;
        }
        std::fs::write(format!("{out}/frames-{}.csv", session.session), frames)?;
    }
    Ok(())
}
