//! Stratified k-fold splits of movements.

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::EvalError;

/// Splits movements with class labels `classes` into `k` folds of test indices: each class's
/// movements are shuffled (seeded) and dealt round-robin, so every fold holds each class in
/// proportion, folds are disjoint and together hold every movement. Every class needs at least `k`
/// movements; `k` ≥ 2, as the checked [`RuleParams`](crate::grid::RuleParams) it comes from
/// guarantees.
pub(crate) fn stratified(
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
        members.shuffle(&mut rng);
        for m in members {
            folds[next % k].push(m);
            next += 1;
        }
    }
    for fold in &mut folds {
        fold.sort_unstable();
    }
    Ok(folds)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folds_are_balanced_disjoint_and_complete() {
        let classes: Vec<usize> = (0..103).map(|i| i % 4).collect();
        let names: Vec<String> = (0..4).map(|i| i.to_string()).collect();
        let sut = stratified(&classes, &names, 5, 1).unwrap();
        let mut all: Vec<usize> = sut.iter().flatten().copied().collect();
        all.sort_unstable();
        assert_eq!(all, (0..103).collect::<Vec<_>>());
        for fold in &sut {
            assert!((20..=21).contains(&fold.len()));
            for c in 0..4 {
                let n = fold.iter().filter(|&&i| classes[i] == c).count();
                assert!((5..=6).contains(&n), "class {c}: {n}");
            }
        }
        assert_ne!(sut, stratified(&classes, &names, 5, 2).unwrap());
    }

    #[test]
    fn a_class_with_fewer_movements_than_folds_is_refused() {
        let names: Vec<String> = ["N", "E"].iter().map(|s| s.to_string()).collect();
        let err = stratified(&[0, 0, 0, 0, 0, 1, 1], &names, 5, 0).unwrap_err();
        assert!(
            matches!(&err, EvalError::TooFewMovements { class, movements: 2, folds: 5 } if class == "E"),
            "{err}"
        );
        assert!(err.to_string().contains("class E has 2 movements"), "{err}");
    }
}
