//! Cross-validation folds of movements: stratified (shuffled) or blocked (contiguous in time).

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::{EvalError, Subject};

/// How movements are dealt into cross-validation folds.
///
/// Shuffled folds test each movement beside its neighbours in time: within one session the
/// posture and the armbands' fit drift slowly, so a test movement's neighbours in the training
/// folds give that drift away and the score is higher than on a later part of the session. Blocked
/// folds test on contiguous runs of movements (repetitions), as a model is used: on what comes next.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Split {
    /// The paper's stratified k-fold: each class's movements shuffled (seeded) and dealt round-robin.
    Stratified,
    /// Each class's movements in time order, cut into k contiguous runs; fold j holds every
    /// class's j-th run.
    Blocked,
}

impl Split {
    /// Both, the paper's first.
    pub const ALL: [Split; 2] = [Split::Stratified, Split::Blocked];

    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Split::Stratified => "stratified",
            Split::Blocked => "blocked",
        }
    }

    /// The split that suits `subject`'s recordings: stratified where every session has a protocol
    /// (the paper's cued trials, whose order the protocol shuffles), blocked where one has none (a
    /// recording of one class throughout, such as the two-Myo files, whose movements follow one
    /// another in a fixed order).
    pub fn for_subject(subject: &Subject) -> Self {
        if subject.has_protocol() {
            Split::Stratified
        } else {
            Split::Blocked
        }
    }

    /// The other one.
    pub fn other(self) -> Self {
        match self {
            Split::Stratified => Split::Blocked,
            Split::Blocked => Split::Stratified,
        }
    }

    /// Splits movements with class labels `classes` (in time order) into `k` folds of test
    /// indices, each sorted. Every class needs at least `k` movements; `k` ≥ 2, as the checked
    /// [`RuleParams`](crate::grid::RuleParams) it comes from guarantees. The folds are disjoint,
    /// together hold every movement, and hold each class in proportion.
    pub(crate) fn folds(
        self,
        classes: &[usize],
        class_names: &[String],
        k: usize,
        seed: u64,
    ) -> Result<Vec<Vec<usize>>, EvalError> {
        debug_assert!(k >= 2, "{k} folds");
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut folds = vec![Vec::new(); k];
        let mut next = 0;
        for (class, name) in class_names.iter().enumerate() {
            let mut members: Vec<usize> = (0..classes.len())
                .filter(|&i| classes[i] == class)
                .collect();
            if members.len() < k {
                return Err(EvalError::TooFewMovements {
                    class: name.clone(),
                    movements: members.len(),
                    folds: k,
                });
            }
            match self {
                Split::Stratified => {
                    members.shuffle(&mut rng);
                    for m in members {
                        folds[next % k].push(m);
                        next += 1;
                    }
                }
                Split::Blocked => {
                    // Runs of ⌊n/k⌋ or ⌈n/k⌉; the longer ones go to the folds that had the fewest
                    // movements so far, so the folds stay as even as stratified ones.
                    let n = members.len();
                    let mut order: Vec<usize> = (0..k).collect();
                    order.sort_by_key(|&f| (folds[f].len(), f));
                    let mut longer = vec![false; k];
                    for &f in &order[..n % k] {
                        longer[f] = true;
                    }
                    let mut start = 0;
                    for (f, fold) in folds.iter_mut().enumerate() {
                        let len = n / k + usize::from(longer[f]);
                        fold.extend_from_slice(&members[start..start + len]);
                        start += len;
                    }
                }
            }
        }
        for fold in &mut folds {
            fold.sort_unstable();
        }
        Ok(folds)
    }
}

/// A split name that is neither.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown split '{0}'; expected stratified or blocked")]
pub struct UnknownSplit(pub String);

impl core::str::FromStr for Split {
    type Err = UnknownSplit;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| UnknownSplit(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folds_are_balanced_disjoint_and_complete() {
        let classes: Vec<usize> = (0..103).map(|i| i % 4).collect();
        let names: Vec<String> = (0..4).map(|i| i.to_string()).collect();
        for split in Split::ALL {
            let sut = split.folds(&classes, &names, 5, 1).unwrap();
            let mut all: Vec<usize> = sut.iter().flatten().copied().collect();
            all.sort_unstable();
            assert_eq!(all, (0..103).collect::<Vec<_>>(), "{split:?}");
            for fold in &sut {
                assert!((20..=21).contains(&fold.len()), "{split:?}: {}", fold.len());
                for c in 0..4 {
                    let n = fold.iter().filter(|&&i| classes[i] == c).count();
                    assert!((5..=6).contains(&n), "{split:?}, class {c}: {n}");
                }
            }
        }
        let stratified = Split::Stratified.folds(&classes, &names, 5, 1).unwrap();
        assert_ne!(
            stratified,
            Split::Stratified.folds(&classes, &names, 5, 2).unwrap()
        );
    }

    #[test]
    fn blocked_folds_are_contiguous_runs_of_each_class_in_time_order() {
        // Two recordings of one class each, one after the other: 7 movements of A, then 6 of B.
        let classes = [0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1];
        let names: Vec<String> = ["A", "B"].iter().map(|s| s.to_string()).collect();
        let sut = Split::Blocked.folds(&classes, &names, 3, 9).unwrap();
        // A: runs of 3, 2, 2; B: 2 each; the seed plays no part.
        assert_eq!(
            sut,
            [vec![0, 1, 2, 7, 8], vec![3, 4, 9, 10], vec![5, 6, 11, 12]]
        );
        assert_eq!(sut, Split::Blocked.folds(&classes, &names, 3, 0).unwrap());
    }

    #[test]
    fn a_class_with_fewer_movements_than_folds_is_refused() {
        let names: Vec<String> = ["N", "E"].iter().map(|s| s.to_string()).collect();
        for split in Split::ALL {
            let err = split
                .folds(&[0, 0, 0, 0, 0, 1, 1], &names, 5, 0)
                .unwrap_err();
            assert!(
                matches!(&err, EvalError::TooFewMovements { class, movements: 2, folds: 5 } if class == "E"),
                "{err}"
            );
            assert!(err.to_string().contains("class E has 2 movements"), "{err}");
        }
    }

    #[test]
    fn split_names_round_trip_and_an_unknown_one_is_refused() {
        for split in Split::ALL {
            assert_eq!(split.name().parse::<Split>(), Ok(split));
            assert_eq!(split.other().other(), split);
        }
        let err = "shuffled".parse::<Split>().unwrap_err();
        assert!(err.to_string().contains("stratified or blocked"), "{err}");
    }
}
