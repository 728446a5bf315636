//! The numerical core against scipy, scikit-learn and hmmlearn, through the fixtures that
//! `tools/reference/generate_fixtures.py` writes.

use nalgebra::{DMatrix, DVector};
use reachcast_motion::dsp::{FilterBand, butterworth, sosfilt, sosfiltfilt};
use reachcast_motion::gmm::kmeans::lloyd;
use reachcast_motion::gmm::{GaussianMixture, GmmParams};
use reachcast_motion::hmm::{Hmm, HmmParams};
use reachcast_motion::linalg::principal_angles;
use reachcast_motion::reduce::{
    FisherProjection, NmfParams, NmfRank, Pca, PcaComponents, ReducerKind, ReducerParams,
    multiplicative_updates,
};
use serde_json::Value;

fn fixture(name: &str) -> Value {
    let path = format!(
        "{}/../tools/reference/fixtures/{name}.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).unwrap()
}

fn vector(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn matrix(v: &Value) -> DMatrix<f64> {
    let rows: Vec<Vec<f64>> = v.as_array().unwrap().iter().map(vector).collect();
    DMatrix::from_row_iterator(rows.len(), rows[0].len(), rows.into_iter().flatten())
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// The closed-form test signal of the generator (`test_signal`).
fn test_signal(n: usize, fs: f64) -> Vec<f64> {
    use std::f64::consts::PI;
    (0..n)
        .map(|i| {
            let t = i as f64 / fs;
            1.3 + 0.8 * (2.0 * PI * 0.05 * t).sin()
                + 0.5 * (2.0 * PI * 1.1 * t + 0.3).sin()
                + 0.2 * (2.0 * PI * 7.0 * t).sin()
                + 0.3 * (i % 97) as f64 / 97.0
        })
        .collect()
}

#[test]
fn butterworth_sections_and_filters_match_scipy() {
    let f = fixture("dsp");
    let fs = f["fs"].as_f64().unwrap();
    let x = test_signal(f["signal_len"].as_u64().unwrap() as usize, fs);
    let scale = x.iter().map(|v| v.abs()).fold(0.0, f64::max);
    for case in f["cases"].as_array().unwrap() {
        let order = case["order"].as_u64().unwrap() as usize;
        let freqs = vector(&case["freqs"]);
        let band = match case["band"].as_str().unwrap() {
            "bandpass" => FilterBand::BandPass {
                low: freqs[0],
                high: freqs[1],
            },
            "lowpass" => FilterBand::LowPass { cutoff: freqs[0] },
            _ => FilterBand::HighPass { cutoff: freqs[0] },
        };
        let name = format!("{} order {order} {freqs:?}", case["band"]);
        let sut = butterworth(order, band, fs).unwrap();
        let want = matrix(&case["sos"]);
        assert_eq!(sut.len(), want.nrows(), "{name}");
        for (i, section) in sut.iter().enumerate() {
            let got: Vec<f64> = section.b().into_iter().chain(section.a()).collect();
            let row: Vec<f64> = want.row(i).iter().copied().collect();
            assert!(
                max_abs_diff(&got, &row) < 1e-12,
                "{name}, section {i}: {got:?} vs {row:?}"
            );
        }
        let stride = case["stride"].as_u64().unwrap() as usize;
        let every = |y: Vec<f64>| y.into_iter().step_by(stride).collect::<Vec<_>>();
        for (key, got) in [
            ("sosfilt_steady", every(sosfilt(&sut, &x, true).unwrap())),
            ("sosfilt_cold", every(sosfilt(&sut, &x, false).unwrap())),
            ("sosfiltfilt", every(sosfiltfilt(&sut, &x).unwrap())),
        ] {
            let err = max_abs_diff(&got, &vector(&case[key]));
            assert!(err < 1e-9 * scale, "{name}, {key}: max error {err:e}");
        }
    }
}

#[test]
fn pca_matches_scikit_learn() {
    let f = fixture("pca");
    let x = matrix(&f["x"]);
    let sut = Pca::fit(&x, PcaComponents::Variance(f["variance"].as_f64().unwrap())).unwrap();
    let want = matrix(&f["components"]);
    assert_eq!(
        sut.components().nrows(),
        f["n_components"].as_u64().unwrap() as usize
    );
    let angles = principal_angles(&sut.components().transpose(), &want.transpose());
    assert!(angles.iter().all(|a| *a < 1e-6), "{angles:?}");
    // Same sign convention, so the components agree entry by entry too.
    assert!((sut.components() - &want).abs().max() < 1e-9);
    assert!(max_abs_diff(sut.mean().as_slice(), &vector(&f["mean"])) < 1e-9);
    assert!(
        max_abs_diff(
            sut.explained_variance().as_slice(),
            &vector(&f["explained_variance"])
        ) < 1e-9
    );
    assert!(
        max_abs_diff(
            sut.explained_variance_ratio().as_slice(),
            &vector(&f["explained_variance_ratio"])
        ) < 1e-12
    );
}

#[test]
fn fisher_projection_matches_scikit_learn_eigen_solver() {
    let f = fixture("fisher");
    let x = matrix(&f["x"]);
    let labels: Vec<usize> = vector(&f["labels"])
        .into_iter()
        .map(|l| l as usize)
        .collect();
    let classes = f["classes"].as_u64().unwrap() as usize;
    let want = matrix(&f["scalings"]);
    for regularisation in [
        0.0,
        ReducerParams::new(ReducerKind::Fda).fisher_regularisation,
    ] {
        let sut = FisherProjection::fit(&x, &labels, classes, regularisation).unwrap();
        assert_eq!(sut.scalings().shape(), want.shape());
        let angles = principal_angles(sut.scalings(), &want);
        assert!(
            angles.iter().all(|a| *a < 1e-6),
            "ε = {regularisation}: {angles:?}"
        );
        let ratio = sut.eigenvalues() / sut.eigenvalues().sum();
        let want_ratio = DVector::from_vec(vector(&f["explained_variance_ratio"]));
        assert!((ratio - want_ratio.rows(0, classes - 1)).abs().max() < 1e-6);
    }
    // Without regularisation each direction equals scikit-learn's up to sign, so does the transform.
    let sut = FisherProjection::fit(&x, &labels, classes, 0.0).unwrap();
    let projected = x.rows(0, 10) * sut.scalings();
    let head = matrix(&f["transformed_head"]);
    for j in 0..classes - 1 {
        let sign = if projected[(0, j)] * head[(0, j)] < 0.0 {
            -1.0
        } else {
            1.0
        };
        assert!(
            (projected.column(j) * sign - head.column(j)).abs().max() < 1e-8,
            "direction {j}"
        );
    }
}

#[test]
fn nmf_updates_match_scikit_learn_mu_and_fit_reaches_its_error() {
    let f = fixture("nmf");
    let x = matrix(&f["x"]);
    let (w, h) = multiplicative_updates(
        &x,
        matrix(&f["w0"]),
        matrix(&f["h0"]),
        f["iterations"].as_u64().unwrap() as usize,
    );
    assert!((w - matrix(&f["w"])).abs().max() < 1e-9);
    assert!((h - matrix(&f["h"])).abs().max() < 1e-9);

    let sut = NmfParams {
        rank: NmfRank::Fixed(3),
        max_iter: 2000,
        tol: 1e-7,
        seed: 1,
    }
    .fit(&x)
    .unwrap();
    let activations = sut.transform(&x);
    let err = (&x - activations * sut.components()).norm();
    let reference = f["rank3_reconstruction_err"].as_f64().unwrap();
    assert!(
        err <= reference * 1.02,
        "error {err} vs scikit-learn {reference}"
    );
    assert!(sut.vaf() > 0.99);
}

#[test]
fn gmm_scores_and_bic_match_scikit_learn() {
    let f = &fixture("gmm")["score"];
    let covariances = f["covariances"]
        .as_array()
        .unwrap()
        .iter()
        .map(matrix)
        .collect();
    let sut = GaussianMixture::new(
        DVector::from_vec(vector(&f["weights"])),
        matrix(&f["means"]),
        covariances,
    )
    .unwrap();
    let x = matrix(&f["x"]);
    let want = vector(&f["score_samples"]);
    let scale = want.iter().map(|v| v.abs()).fold(1.0, f64::max);
    assert!(max_abs_diff(&sut.score_samples(&x), &want) < 1e-9 * scale);
    let bic = f["bic"].as_f64().unwrap();
    assert!((sut.bic(&x) - bic).abs() < 1e-9 * bic.abs());
}

#[test]
fn gmm_em_iterates_match_scikit_learn_from_the_same_start() {
    let f = &fixture("gmm")["em"];
    let x = matrix(&f["x"]);
    let covariances = f["covariances0"]
        .as_array()
        .unwrap()
        .iter()
        .map(matrix)
        .collect();
    let start = GaussianMixture::new(
        DVector::from_vec(vector(&f["weights0"])),
        matrix(&f["means0"]),
        covariances,
    )
    .unwrap();
    let iterations = f["iterations"].as_u64().unwrap() as usize;
    // scikit-learn's default reg_covar, and the `--reg-covar 1e-2` of a continuous task.
    let regularised = &f["regularised"];
    for (reg_covar, want) in [
        (1e-6, f),
        (regularised["reg_covar"].as_f64().unwrap(), regularised),
    ] {
        let (sut, _) = start.em(&x, iterations, 0.0, reg_covar).unwrap();
        assert!(max_abs_diff(sut.weights().as_slice(), &vector(&want["weights"])) < 1e-9);
        assert!((sut.means() - matrix(&want["means"])).abs().max() < 1e-9);
        for (got, want) in sut
            .covariances()
            .iter()
            .zip(want["covariances"].as_array().unwrap())
        {
            assert!(
                (got - matrix(want)).abs().max() < 1e-9,
                "reg_covar {reg_covar}"
            );
        }
    }
    // The two references differ by more than the tolerance: the regularised case tests something.
    let loose = matrix(&f["covariances"][0]);
    assert!((loose - matrix(&regularised["covariances"][0])).abs().max() > 1e-3);
}

#[test]
fn gmm_fit_reaches_scikit_learns_likelihood_and_bic_picks_the_same_count() {
    let f = &fixture("gmm")["fit"];
    let x = matrix(&f["x"]);
    let want = f["total_log_likelihood"].as_f64().unwrap();
    let sut = GmmParams {
        restarts: 3,
        ..GmmParams::new(f["components"].as_u64().unwrap() as usize)
    }
    .fit(&x)
    .unwrap();
    let got: f64 = sut.score_samples(&x).iter().sum();
    assert!(
        got >= want - 0.005 * want.abs(),
        "log-likelihood {got} vs scikit-learn {want}"
    );

    let bics: Vec<f64> = (1..=4)
        .map(|k| {
            GmmParams {
                restarts: 3,
                ..GmmParams::new(k)
            }
            .fit(&x)
            .unwrap()
            .bic(&x)
        })
        .collect();
    let reference = vector(&f["bic_by_components"]);
    let argmin = |v: &[f64]| (0..v.len()).min_by(|&a, &b| v[a].total_cmp(&v[b])).unwrap();
    assert_eq!(
        argmin(&bics),
        argmin(&reference),
        "{bics:?} vs {reference:?}"
    );
    for (got, want) in bics.iter().zip(&reference) {
        assert!(
            (got - want).abs() < 0.005 * want.abs(),
            "BIC {got} vs {want}"
        );
    }
}

#[test]
fn kmeans_lloyd_matches_scikit_learn_and_seeding_finds_its_inertia() {
    let f = fixture("kmeans");
    let x = matrix(&f["x"]);
    let mean_var = x.column_iter().map(|c| c.variance()).sum::<f64>() / x.ncols() as f64;
    let sut = lloyd(&x, matrix(&f["init"]), 300, 1e-4 * mean_var);
    let labels: Vec<usize> = vector(&f["labels"])
        .into_iter()
        .map(|l| l as usize)
        .collect();
    assert_eq!(sut.labels, labels);
    assert!((sut.centres - matrix(&f["centres"])).abs().max() < 1e-9);
    assert!((sut.inertia - f["inertia"].as_f64().unwrap()).abs() < 1e-9);

    let best = reachcast_motion::gmm::kmeans::kmeans(&x, 3, 10, 0);
    let want = f["best_inertia"].as_f64().unwrap();
    assert!(best.inertia <= want * 1.001, "{} vs {want}", best.inertia);
}

#[test]
fn hmm_forward_filter_matches_hmmlearn() {
    let f = &fixture("hmm")["forward"];
    let transition = matrix(&f["transition"]);
    let sut = Hmm::new(
        vector(&f["start"]),
        transition
            .row_iter()
            .map(|r| r.iter().copied().collect())
            .collect(),
        vector(&f["means"]),
        vector(&f["variances"]),
    )
    .unwrap();
    let x = vector(&f["x"]);
    let (offline, ll) = sut.forward(&x);
    let want_ll = f["log_likelihood"].as_f64().unwrap();
    assert!((ll - want_ll).abs() < 1e-9 * want_ll.abs());
    let want = matrix(&f["filtered"]);
    let want: Vec<f64> = want
        .row_iter()
        .flat_map(|r| r.iter().copied().collect::<Vec<_>>())
        .collect();
    assert!(max_abs_diff(&offline, &want) < 1e-9);

    // The online filter, one sample at a time, is the offline forward pass exactly.
    let mut online = sut.filter();
    for (t, &v) in x.iter().enumerate() {
        assert_eq!(online.step(v), &offline[2 * t..2 * t + 2]);
    }
}

#[test]
fn baum_welch_is_no_worse_than_hmmlearn() {
    let f = &fixture("hmm")["fit"];
    let x = vector(&f["x"]);
    let lengths: Vec<usize> = vector(&f["lengths"])
        .into_iter()
        .map(|l| l as usize)
        .collect();
    let (a, b) = x.split_at(lengths[0]);
    let sut = HmmParams::new(2).fit(&[a, b]).unwrap();
    let got = sut.log_likelihood(a) + sut.log_likelihood(b);
    let want = f["log_likelihood"].as_f64().unwrap();
    assert!(
        got >= want - 0.005 * want.abs(),
        "log-likelihood {got} vs hmmlearn {want}"
    );
    assert!(max_abs_diff(sut.means(), &vector(&f["means"])) < 0.02);
}
