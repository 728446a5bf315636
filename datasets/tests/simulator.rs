//! The simulator is trustworthy, not just running: physiological ranges, physics, EMG that follows
//! the movement, and directions that are decodable but not trivially so.

use nalgebra::DMatrix;
use reachcast_datasets::Session;
use reachcast_datasets::simulate::{SimParams, simulate_subject};
use reachcast_motion::features::gyro_speed;
use reachcast_motion::reduce::FisherProjection;
use reachcast_motion::{Armband, CHANNELS};

fn subject(classes: usize, seed: u64, index: usize) -> Vec<Session> {
    simulate_subject(
        index,
        &SimParams {
            classes,
            sessions: 4,
            repetitions: 5,
            seed,
        },
    )
    .unwrap()
}

fn forward_ranges(session: &Session) -> impl Iterator<Item = (usize, std::ops::Range<usize>)> + '_ {
    session
        .trials
        .iter()
        .map(|t| (t.class, t.forward.clone().unwrap()))
}

#[test]
fn same_seed_same_data_other_seed_other_subject() {
    let params = SimParams {
        classes: 4,
        sessions: 1,
        repetitions: 2,
        seed: 5,
    };
    let a = simulate_subject(0, &params).unwrap();
    assert_eq!(a, simulate_subject(0, &params).unwrap());
    let other_seed = simulate_subject(0, &SimParams { seed: 6, ..params }).unwrap();
    let other_subject = simulate_subject(1, &params).unwrap();
    for b in [&other_seed, &other_subject] {
        let duration = |s: &[Session]| forward_ranges(&s[0]).map(|(_, r)| r.len()).sum::<usize>();
        assert_ne!(a[0].frames, b[0].frames);
        assert_ne!(
            duration(&a),
            duration(b),
            "movement durations differ between subjects"
        );
    }
    assert_eq!(a[0].trials.len(), 8);
}

#[test]
fn movements_are_physiological_and_gravity_is_there_at_rest() {
    for seed in 0..3 {
        let sessions = subject(8, seed, 0);
        let s = &sessions[0];
        assert_eq!(s.trials.len(), 40);
        let mut moving = vec![false; s.frames.len()];
        for (_, r) in forward_ranges(s) {
            let seconds = r.len() as f64 / s.sample_rate_hz;
            assert!(
                (0.5..1.35).contains(&seconds),
                "seed {seed}: movement of {seconds} s"
            );
            let peak = s.frames[r.clone()]
                .iter()
                .map(gyro_speed)
                .fold(0.0, f64::max);
            assert!(
                (0.5..6.0).contains(&peak),
                "seed {seed}: peak summed angular velocity {peak} rad/s"
            );
            moving[r].iter_mut().for_each(|m| *m = true);
        }
        for t in &s.trials {
            let r = t.backward.clone().unwrap();
            moving[r.start.saturating_sub(10)..(r.end + 10).min(s.frames.len())]
                .iter_mut()
                .for_each(|m| *m = true);
        }
        for band in Armband::ALL {
            let rest: Vec<f64> = s
                .frames
                .iter()
                .zip(&moving)
                .filter(|(_, m)| !**m)
                .map(|(f, _)| f[band.accel()].iter().map(|a| a * a).sum::<f64>().sqrt())
                .collect();
            let mean = rest.iter().sum::<f64>() / rest.len() as f64;
            assert!(
                (mean - 1.0).abs() < 0.03,
                "seed {seed} {band:?}: |acc| at rest {mean} g"
            );
        }
    }
}

#[test]
fn emg_envelopes_follow_the_movement() {
    let sessions = subject(4, 2, 0);
    let s = &sessions[0];
    let speed: Vec<f64> = s.frames.iter().map(gyro_speed).collect();
    let emg: Vec<f64> = s
        .frames
        .iter()
        .map(|f| {
            Armband::ALL
                .iter()
                .flat_map(|b| f[b.emg()].iter())
                .sum::<f64>()
                / 16.0
        })
        .collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (ms, me) = (mean(&speed), mean(&emg));
    let cov: f64 = speed
        .iter()
        .zip(&emg)
        .map(|(a, b)| (a - ms) * (b - me))
        .sum();
    let var = |v: &[f64], m: f64| v.iter().map(|x| (x - m).powi(2)).sum::<f64>();
    let r = cov / (var(&speed, ms) * var(&emg, me)).sqrt();
    assert!(r > 0.4, "correlation of EMG envelope with gyro speed {r}");
    let during: Vec<f64> = forward_ranges(s)
        .flat_map(|(_, r)| emg[r].to_vec())
        .collect();
    let before: Vec<f64> = forward_ranges(s)
        .flat_map(|(_, r)| emg[r.start - 60..r.start - 20].to_vec())
        .collect();
    assert!(
        mean(&during) > 2.0 * mean(&before),
        "EMG {} during vs {} before",
        mean(&during),
        mean(&before)
    );
}

/// Per forward movement, the mean of every channel: a whole-movement feature vector.
fn movement_means(sessions: &[Session]) -> (DMatrix<f64>, Vec<usize>) {
    let mut rows = Vec::new();
    let mut labels = Vec::new();
    for s in sessions {
        for (class, r) in forward_ranges(s) {
            let n = r.len() as f64;
            let mut mean = [0.0; CHANNELS];
            for f in &s.frames[r] {
                mean.iter_mut().zip(f).for_each(|(m, v)| *m += v / n);
            }
            rows.extend_from_slice(&mean);
            labels.push(class);
        }
    }
    (
        DMatrix::from_row_slice(labels.len(), CHANNELS, &rows),
        labels,
    )
}

#[test]
fn directions_are_decodable_but_not_trivially() {
    let classes = 8;
    let mut accuracies = Vec::new();
    for index in 0..3 {
        let sessions = subject(classes, 9, index);
        let (train_x, train_y) = movement_means(&sessions[..3]);
        let (test_x, test_y) = movement_means(&sessions[3..]);
        let fda = FisherProjection::fit(&train_x, &train_y, classes, 1e-6).unwrap();
        let (train_p, test_p) = (&train_x * fda.scalings(), &test_x * fda.scalings());
        let centroid = |c: usize| {
            let rows: Vec<usize> = (0..train_y.len()).filter(|&i| train_y[i] == c).collect();
            train_p.select_rows(&rows).row_mean()
        };
        let centroids: Vec<_> = (0..classes).map(centroid).collect();
        let correct = (0..test_y.len())
            .filter(|&i| {
                let nearest = (0..classes)
                    .min_by(|&a, &b| {
                        let d = |c: usize| (test_p.row(i) - &centroids[c]).norm();
                        d(a).total_cmp(&d(b))
                    })
                    .unwrap();
                nearest == test_y[i]
            })
            .count();
        accuracies.push(correct as f64 / test_y.len() as f64);
    }
    let mean = accuracies.iter().sum::<f64>() / accuracies.len() as f64;
    println!("whole-movement FDA + nearest mean, 8 classes, per subject: {accuracies:?}");
    assert!(
        mean > 3.0 / classes as f64,
        "mean accuracy {mean} is too close to chance"
    );
    assert!(
        mean < 0.999,
        "mean accuracy {mean}: directions are trivially separable"
    );
}
