"""Regenerates the reference fixtures that hold reachcast's numerical code to scipy, scikit-learn
and hmmlearn.

    pip install -r tools/reference/requirements.txt
    python3 tools/reference/generate_fixtures.py

writes tools/reference/fixtures/*.json. Every input is either stored in the fixture or defined by a
closed formula that the Rust tests evaluate identically (see `test_signal`), so the fixtures stay small.
"""

import json
import pathlib
import warnings

import numpy as np
from hmmlearn import _hmmc
from hmmlearn.hmm import GaussianHMM
from scipy import signal
from sklearn.cluster import KMeans
from sklearn.decomposition import NMF, PCA
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import GaussianMixture
from sklearn.mixture._gaussian_mixture import _compute_precision_cholesky

OUT = pathlib.Path(__file__).parent / "fixtures"
FS = 100.0
SIGNAL_LEN = 6000
STRIDE = 7


def test_signal(n=SIGNAL_LEN):
    """60 s at 100 Hz: a DC offset, a slow drift below the 0.01 Hz edge's passband, in-band and
    out-of-band tones, and a sawtooth for broadband content. Mirrored in motion/tests/reference.rs."""
    i = np.arange(n)
    t = i / FS
    return (
        1.3
        + 0.8 * np.sin(2 * np.pi * 0.05 * t)
        + 0.5 * np.sin(2 * np.pi * 1.1 * t + 0.3)
        + 0.2 * np.sin(2 * np.pi * 7.0 * t)
        + 0.3 * (i % 97) / 97.0
    )


def write(name, obj):
    OUT.mkdir(exist_ok=True)
    path = OUT / f"{name}.json"
    path.write_text(json.dumps(obj, separators=(",", ":")) + "\n")
    print(f"wrote {path} ({path.stat().st_size // 1024} KiB)")


def tolist(a):
    return np.asarray(a, dtype=float).tolist()


def butterworth_cases():
    return [
        {"order": 4, "band": "bandpass", "freqs": [0.01, 3.0]},
        {"order": 3, "band": "bandpass", "freqs": [0.5, 8.0]},
        {"order": 2, "band": "bandpass", "freqs": [1.0, 20.0]},
        {"order": 4, "band": "lowpass", "freqs": [10.0]},
        {"order": 5, "band": "lowpass", "freqs": [20.0]},
        {"order": 3, "band": "highpass", "freqs": [0.5]},
        {"order": 6, "band": "highpass", "freqs": [15.0]},
    ]


def dsp():
    x = test_signal()
    cases = []
    for case in butterworth_cases():
        wn = case["freqs"] if case["band"] == "bandpass" else case["freqs"][0]
        sos = signal.butter(case["order"], wn, btype=case["band"], fs=FS, output="sos")
        zi = signal.sosfilt_zi(sos)
        causal, _ = signal.sosfilt(sos, x, zi=zi * x[0])
        cold = signal.sosfilt(sos, x)
        zero_phase = signal.sosfiltfilt(sos, x)
        cases.append(
            {
                **case,
                "sos": tolist(sos),
                "stride": STRIDE,
                "sosfilt_steady": tolist(causal[::STRIDE]),
                "sosfilt_cold": tolist(cold[::STRIDE]),
                "sosfiltfilt": tolist(zero_phase[::STRIDE]),
            }
        )
    write("dsp", {"fs": FS, "signal_len": SIGNAL_LEN, "cases": cases})


def pca(rng):
    latent = rng.normal(size=(150, 3)) * [3.0, 1.5, 0.7]
    mixing = rng.normal(size=(3, 12))
    x = latent @ mixing + 0.2 * rng.normal(size=(150, 12)) + rng.normal(size=12) * 5
    model = PCA(n_components=0.9).fit(x)
    write(
        "pca",
        {
            "x": tolist(x),
            "variance": 0.9,
            "n_components": int(model.n_components_),
            "components": tolist(model.components_),
            "mean": tolist(model.mean_),
            "explained_variance": tolist(model.explained_variance_),
            "explained_variance_ratio": tolist(model.explained_variance_ratio_),
        },
    )


def fisher(rng):
    classes, per_class, d = 4, 60, 8
    centres = rng.normal(size=(classes, d)) * 2.0
    shared = rng.normal(size=(d, d)) * 0.6
    x = np.vstack([centres[k] + rng.normal(size=(per_class, d)) @ shared for k in range(classes)])
    y = np.repeat(np.arange(classes), per_class)
    model = LinearDiscriminantAnalysis(solver="eigen").fit(x, y)
    c = classes - 1
    write(
        "fisher",
        {
            "x": tolist(x),
            "labels": y.tolist(),
            "classes": classes,
            "scalings": tolist(model.scalings_[:, :c]),
            "explained_variance_ratio": tolist(model.explained_variance_ratio_),
            "transformed_head": tolist(model.transform(x)[:10]),
        },
    )


def nmf(rng):
    h_true = rng.uniform(0, 1, size=(3, 8))
    w_true = rng.gamma(2.0, 1.0, size=(60, 3))
    x = w_true @ h_true + rng.uniform(0, 0.05, size=(60, 8))
    w0 = rng.uniform(0.1, 1.0, size=(60, 3))
    h0 = rng.uniform(0.1, 1.0, size=(3, 8))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        model = NMF(n_components=3, init="custom", solver="mu", max_iter=50, tol=0.0)
        w = model.fit_transform(x, W=w0.copy(), H=h0.copy())
        best = NMF(n_components=3, init="nndsvda", solver="mu", max_iter=2000, tol=1e-6).fit(x)
    write(
        "nmf",
        {
            "x": tolist(x),
            "w0": tolist(w0),
            "h0": tolist(h0),
            "iterations": 50,
            "w": tolist(w),
            "h": tolist(model.components_),
            "rank3_reconstruction_err": float(best.reconstruction_err_),
        },
    )


def blobs(rng, n_per, centres, scales):
    return np.vstack(
        [c + rng.normal(size=(n_per, len(c))) @ s for c, s in zip(np.asarray(centres, float), scales)]
    )


def gmm(rng):
    # (a) Scoring with given parameters, and BIC.
    weights = np.array([0.5, 0.3, 0.2])
    means = rng.normal(size=(3, 3)) * 2
    covs = []
    for _ in range(3):
        a = rng.normal(size=(3, 3))
        covs.append(a @ a.T + 0.3 * np.eye(3))
    covs = np.array(covs)
    x_score = rng.normal(size=(100, 3)) * 2.5
    scored = GaussianMixture(n_components=3, covariance_type="full")
    scored.weights_, scored.means_, scored.covariances_ = weights, means, covs
    scored.precisions_cholesky_ = _compute_precision_cholesky(covs, "full")
    score = {
        "weights": tolist(weights),
        "means": tolist(means),
        "covariances": tolist(covs),
        "x": tolist(x_score),
        "score_samples": tolist(scored.score_samples(x_score)),
        "bic": float(scored.bic(x_score)),
    }

    # (b) EM from a given start: exact iterates.
    scales = [np.array([[0.8, 0.2], [0.0, 0.5]]), np.array([[0.4, 0.0], [0.3, 0.9]]), np.eye(2) * 0.6]
    x_em = blobs(rng, 100, [[0, 0], [4, 1], [1, 4]], scales)
    w0 = np.array([0.4, 0.3, 0.3])
    m0 = np.array([[0.5, 0.5], [3.0, 0.0], [0.0, 3.0]])
    p0 = np.array([np.eye(2)] * 3)
    def em_from_start(reg_covar):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            return GaussianMixture(
                n_components=3, covariance_type="full", weights_init=w0, means_init=m0,
                precisions_init=p0, max_iter=5, tol=0.0, reg_covar=reg_covar,
            ).fit(x_em)

    em = em_from_start(1e-6)
    # `train --reg-covar 1e-2`: the same start, covariances widened at every M-step.
    em_regularised = em_from_start(1e-2)
    exact = {
        "x": tolist(x_em),
        "weights0": tolist(w0),
        "means0": tolist(m0),
        "covariances0": tolist(np.array([np.linalg.inv(p) for p in p0])),
        "iterations": 5,
        "weights": tolist(em.weights_),
        "means": tolist(em.means_),
        "covariances": tolist(em.covariances_),
        "regularised": {
            "reg_covar": 1e-2,
            "weights": tolist(em_regularised.weights_),
            "means": tolist(em_regularised.means_),
            "covariances": tolist(em_regularised.covariances_),
        },
    }

    # (c) A whole fit from k-means: compare the total log-likelihood.
    scales3 = [np.eye(3) * 0.7, np.diag([1.0, 0.4, 0.6]), np.array([[0.5, 0.3, 0.0], [0.0, 0.5, 0.2], [0.0, 0.0, 0.5]])]
    x_fit = blobs(rng, 200, [[0, 0, 0], [3, 3, 0], [0, 3, 3]], scales3)
    fitted = GaussianMixture(n_components=3, covariance_type="full", n_init=5, random_state=0).fit(x_fit)
    fit = {
        "x": tolist(x_fit),
        "components": 3,
        "total_log_likelihood": float(fitted.score(x_fit) * len(x_fit)),
        "bic_by_components": [
            float(GaussianMixture(n_components=k, covariance_type="full", n_init=3, random_state=0).fit(x_fit).bic(x_fit))
            for k in (1, 2, 3, 4)
        ],
    }
    write("gmm", {"score": score, "em": exact, "fit": fit})


def kmeans(rng):
    x = blobs(rng, 100, [[0, 0], [5, 0], [2, 4]], [np.eye(2) * 0.9] * 3)
    init = np.array([[1.0, 1.0], [4.0, 1.0], [2.0, 2.0]])
    lloyd = KMeans(n_clusters=3, init=init, n_init=1, max_iter=300, algorithm="lloyd").fit(x)
    best = KMeans(n_clusters=3, n_init=10, random_state=0).fit(x)
    write(
        "kmeans",
        {
            "x": tolist(x),
            "init": tolist(init),
            "centres": tolist(lloyd.cluster_centers_),
            "labels": lloyd.labels_.tolist(),
            "inertia": float(lloyd.inertia_),
            "best_inertia": float(best.inertia_),
        },
    )


def hmm(rng):
    start = np.array([0.7, 0.3])
    trans = np.array([[0.97, 0.03], [0.05, 0.95]])
    means = np.array([0.05, 1.2])
    variances = np.array([0.01, 0.15])

    def sample(n):
        s, states = 0 if rng.uniform() < start[0] else 1, []
        for _ in range(n):
            states.append(s)
            s = 0 if rng.uniform() < trans[s, 0] else 1
        states = np.array(states)
        return means[states] + np.sqrt(variances[states]) * rng.normal(size=n)

    fixed = GaussianHMM(n_components=2, covariance_type="diag", init_params="", params="")
    fixed.startprob_, fixed.transmat_ = start, trans
    fixed.means_, fixed.covars_ = means[:, None], variances[:, None]
    x_fixed = sample(300)
    log_frameprob = fixed._compute_log_likelihood(x_fixed[:, None])
    log_prob, fwd = _hmmc.forward_log(start, trans, log_frameprob)
    filtered = np.exp(fwd - np.logaddexp.reduce(fwd, axis=1, keepdims=True))

    lengths = [1200, 800]
    x_fit = np.concatenate([sample(n) for n in lengths])
    best = max(
        (
            GaussianHMM(n_components=2, covariance_type="diag", n_iter=500, tol=1e-6, random_state=seed).fit(
                x_fit[:, None], lengths
            )
            for seed in range(5)
        ),
        key=lambda m: m.score(x_fit[:, None], lengths),
    )
    write(
        "hmm",
        {
            "forward": {
                "start": tolist(start),
                "transition": tolist(trans),
                "means": tolist(means),
                "variances": tolist(variances),
                "x": tolist(x_fixed),
                "log_likelihood": float(log_prob),
                "filtered": tolist(filtered),
            },
            "fit": {
                "x": tolist(x_fit),
                "lengths": lengths,
                "log_likelihood": float(best.score(x_fit[:, None], lengths)),
                "means": tolist(best.means_.ravel()),
            },
        },
    )


def main():
    rng = np.random.default_rng(20261212)
    dsp()
    pca(rng)
    fisher(rng)
    nmf(rng)
    gmm(rng)
    kmeans(rng)
    hmm(rng)


if __name__ == "__main__":
    main()
