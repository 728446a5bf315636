//! Writes the movements of a simulated subject, with the folds reachcast tests them in, for the
//! scikit-learn peer (`tools/reference/front_peer.py`); `tools/reference/generate_front.sh` runs it
//! to regenerate the fixture that `tests/peer.rs` holds reachcast's front to.
//!
//! `cargo run -p reachcast-evaluation --example peer_movements -- CLASSES SESSIONS REPETITIONS SEED SPLIT OUT.csv`

use reachcast_datasets::simulate::{SimParams, simulate_subject};
use reachcast_evaluation::Subject;
use reachcast_evaluation::folds::Split;
use reachcast_evaluation::peer::movements_csv;
use reachcast_evaluation::train::{TrainOptions, movement_folds};
use reachcast_motion::reduce::{ReducerKind, ReducerParams};
use reachcast_motion::segmentation::SegmentationParams;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [classes, sessions, repetitions, seed, split, out] = &args[..] else {
        return Err("give CLASSES SESSIONS REPETITIONS SEED SPLIT OUT.csv".into());
    };
    let params = SimParams {
        classes: classes.parse()?,
        sessions: sessions.parse()?,
        repetitions: repetitions.parse()?,
        seed: seed.parse()?,
    };
    let subject = Subject::new(
        "s1".into(),
        simulate_subject(0, &params)?,
        &SegmentationParams::default(),
    )?;
    let options = TrainOptions::new(ReducerParams::new(ReducerKind::Fda)).check()?;
    let fold_of = movement_folds(&subject, &options, split.parse::<Split>()?)?;
    std::fs::write(out, movements_csv(&subject, &fold_of))?;
    Ok(())
}
