//! The scikit-learn peer of the accuracy-time front (`tools/reference/front_peer.py`): the movements
//! it reads, with the fold each was tested in, and the report it writes.
//!
//! The peer builds the paper's direction method from scikit-learn (Fisher projection, one Gaussian
//! mixture per class, evidence accumulation, rule T over the same grid) and runs it on exactly the
//! folds reachcast used, so a front drawn beside it says how much of either comes from the method
//! and how much from its implementation.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::Subject;

/// The peer script, as `evaluate` runs it.
pub const SCRIPT: &str = include_str!("../../tools/reference/front_peer.py");

/// The movements of `subject` as the peer reads them: a `# classes: …; rate_hz: …` line, a header,
/// then one row per frame of every movement: its index, the fold it is tested in (`fold_of`, by
/// movement), its class and the 28 channels, each in the shortest text that reads back to the same
/// `f64`.
pub fn movements_csv(subject: &Subject, fold_of: &[usize]) -> String {
    let mut csv = format!(
        "# classes: {}; rate_hz: {}\nmovement,fold,class",
        subject.classes.join(","),
        subject.sample_rate_hz()
    );
    for c in 0..reachcast_motion::CHANNELS {
        let _ = write!(csv, ",ch{c}");
    }
    csv.push('\n');
    for (i, (m, fold)) in subject.movements.iter().zip(fold_of).enumerate() {
        for frame in &subject.sessions[m.session].frames[m.frames.clone()] {
            let _ = write!(csv, "{i},{fold},{}", m.class);
            for v in frame {
                let _ = write!(csv, ",{v}");
            }
            csv.push('\n');
        }
    }
    csv
}

/// One cell of the peer's grid.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
pub struct PeerCell {
    /// th_r.
    pub ratio_threshold: f64,
    /// th_s, samples.
    pub sum_threshold: f64,
    /// Mean over folds of the share decided correctly.
    pub accuracy: f64,
    /// Mean time from onset to decision, s.
    pub time_s: f64,
}

/// The peer's selection.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
pub struct PeerSelection {
    /// The cell chosen.
    #[serde(flatten)]
    pub cell: PeerCell,
    /// Why, as [`Choice`](crate::grid::Choice) names it.
    pub choice: String,
}

/// What the peer found.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
pub struct PeerReport {
    /// Which scikit-learn parts it used.
    pub peer: String,
    /// The fold of each movement, as it read them.
    pub movement_folds: Vec<usize>,
    /// Accuracy of the accumulated prediction at 10, 20, 30, 50 and 100 % of the movement.
    pub accuracy_along: BTreeMap<String, f64>,
    /// Its accuracy-time front, fastest first.
    pub front: Vec<PeerCell>,
    /// The cell its selection took.
    pub selection: PeerSelection,
}

impl PeerReport {
    /// The accuracy at `percent` % of the movement, if the peer reports that percentage.
    pub fn along(&self, percent: u32) -> Option<f64> {
        self.accuracy_along.get(&percent.to_string()).copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Movement;
    use reachcast_datasets::Session;

    #[test]
    fn the_peer_reads_every_frame_of_every_movement_with_its_fold_and_class() {
        let session = Session {
            subject: "s1".into(),
            session: 0,
            sample_rate_hz: 100.0,
            classes: vec!["A".into(), "B".into()],
            movement_class: None,
            frames: (0..6).map(|i| [0.1 * i as f64; 28]).collect(),
            trials: Vec::new(),
        };
        let subject = Subject {
            name: "s1".into(),
            classes: session.classes.clone(),
            sessions: vec![session],
            segmentations: Vec::new(),
            movements: vec![
                Movement {
                    session: 0,
                    frames: 1..3,
                    class: 1,
                },
                Movement {
                    session: 0,
                    frames: 4..5,
                    class: 0,
                },
            ],
        };
        let sut = movements_csv(&subject, &[3, 0]);
        let lines: Vec<&str> = sut.lines().collect();
        assert_eq!(lines[0], "# classes: A,B; rate_hz: 100");
        assert!(lines[1].starts_with("movement,fold,class,ch0,") && lines[1].ends_with(",ch27"));
        assert_eq!(lines.len(), 2 + 3);
        let row: Vec<&str> = lines[3].split(',').collect();
        assert_eq!(row.len(), 3 + 28);
        assert_eq!(&row[..4], ["0", "3", "1", "0.2"]);
        // 0.1 · 2 and 0.1 · 4 in f64 read back exactly.
        assert_eq!(row[4].parse::<f64>().unwrap(), 0.1 * 2.0);
        assert!(lines[4].starts_with(&format!("1,0,0,{}", 0.1 * 4.0)));
    }
}
