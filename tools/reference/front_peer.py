"""The paper's direction method built on scikit-learn, run on the folds reachcast used: the
independent peer of `reachcast evaluate`'s accuracy-time front.

    pip install -r tools/reference/requirements.txt
    python3 tools/reference/front_peer.py MOVEMENTS.csv OUT.json [--confidence 0.9] [--max-decision-ms 250]
        [--max-components 3] [--n-init 1] [--reg-covar 1e-6] [--evidence posteriors|log-posteriors]

MOVEMENTS.csv is what `reachcast evaluate` writes as `movements-<class set>.csv`: a `# classes: …;
rate_hz: …` line, then one row per frame, `movement,fold,class` and the frame's 28 channels. Per
fold, on the other folds' frames: `LinearDiscriminantAnalysis(solver="eigen")` to C − 1 dimensions,
one `GaussianMixture` (full covariances plus --reg-covar, 1 to --max-components by BIC, the best of
--n-init starts) per class; then, along every test movement from its onset, the normalised class
likelihoods are summed (evidence accumulation), and every (th_r, th_s) of reachcast's default grid
is scored by rule T as reachcast scores it. OUT.json holds the cells, their front, the selection
and the accuracy along the movement.
"""

import argparse
import json
import pathlib

import numpy as np
from scipy.special import logsumexp
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.mixture import GaussianMixture

RATIOS = [0.05 * i for i in range(1, 20)] + [0.99]
# --evidence log-posteriors: th_r is a margin in nats between the two leading summed log posteriors.
MARGINS = [1, 2, 3, 5, 7, 10, 15, 20, 30, 40, 50, 70, 100, 150, 200, 300, 400, 500, 700, 1000]
LOG_POSTERIOR_FLOOR = 10.0
SUMS = [5.0 * i for i in range(1, 31)]
ALONG = [10, 20, 30, 50, 100]


def read(path):
    with open(path) as f:
        header = f.readline().lstrip("# ").strip()
    meta = dict(part.strip().split(": ", 1) for part in header.split(";"))
    rows = np.loadtxt(path, delimiter=",", comments="#", skiprows=2)
    return meta["classes"].split(","), float(meta["rate_hz"]), rows


def gmm(x, max_components, n_init, reg_covar):
    """The class model: 1 to max_components full-covariance components, the lowest BIC."""
    fits = [
        GaussianMixture(
            n_components=k, covariance_type="full", reg_covar=reg_covar, n_init=n_init, random_state=0
        ).fit(x)
        for k in range(1, max_components + 1)
        if len(x) > k
    ]
    return min(fits, key=lambda g: g.bic(x))


def curves(train, test_movements, classes, max_components, evidence, n_init, reg_covar):
    """The prediction and the ratio criterion after every sample of each test movement: the summed
    normalised posteriors and 1 - a2/a1, or (log-posteriors) the summed log posteriors, each
    floored at -10, and their top two's margin."""
    x, y = train[:, 3:], train[:, 2].astype(int)
    lda = LinearDiscriminantAnalysis(solver="eigen", n_components=len(classes) - 1).fit(x, y)
    models = [
        gmm(lda.transform(x[y == c]), max_components, n_init, reg_covar) for c in range(len(classes))
    ]
    out = []
    for frames in test_movements:
        z = lda.transform(frames)
        log_p = np.stack([m.score_samples(z) for m in models], axis=1)
        log_rho = log_p - logsumexp(log_p, axis=1, keepdims=True)
        if evidence == "log-posteriors":
            beta = np.cumsum(np.maximum(log_rho, -LOG_POSTERIOR_FLOOR), axis=0)
            top = np.sort(beta, axis=1)
            out.append((np.argmax(beta, axis=1), top[:, -1] - top[:, -2]))
            continue
        alpha = np.cumsum(np.exp(log_rho), axis=0)
        alpha /= alpha.sum(axis=1, keepdims=True)
        top = np.sort(alpha, axis=1)
        ratio = 1.0 - top[:, -2] / top[:, -1]
        out.append((np.argmax(alpha, axis=1), ratio))
    return out


def at(n, p):
    """The sample at p % of a movement of n samples: the first ⌈p n / 100⌉, at least one."""
    return min(max(int(np.ceil(p / 100 * n)), 1), n) - 1


def decision(prediction, ratio, th_r, th_s):
    """Rule T with C_s the sample count: the first sample with C_r > th_r before ⌊th_s⌋, else ⌊th_s⌋."""
    by_sum = min(int(np.floor(th_s)), len(prediction))
    hits = np.nonzero(ratio[:by_sum] > th_r)[0]
    t = int(hits[0]) if len(hits) else by_sum
    return (t, int(prediction[t])) if t < len(prediction) else None


def cell(scored, folds, th_r, th_s, rate):
    correct, count, times = np.zeros(folds), np.zeros(folds), []
    for fold, cls, (prediction, ratio) in scored:
        count[fold] += 1
        d = decision(prediction, ratio, th_r, th_s)
        if d is None:
            t = len(prediction)
        else:
            t = d[0]
            correct[fold] += d[1] == cls
        times.append(t / rate)
    per_fold = correct[count > 0] / count[count > 0]
    return {
        "ratio_threshold": th_r,
        "sum_threshold": th_s,
        "accuracy": float(per_fold.mean()),
        # Summed in order, as reachcast sums, so that equal times stay equal.
        "time_s": sum(times) / len(times),
    }


def front(cells):
    ordered = sorted(cells, key=lambda c: (c["time_s"], -c["accuracy"]))
    out = []
    for c in ordered:
        if not out or c["accuracy"] > out[-1]["accuracy"]:
            out.append(c)
    return out


def select(front_cells, confidence, budget_s):
    within = [c for c in front_cells if budget_s is None or c["time_s"] <= budget_s]
    met = [c for c in within if c["accuracy"] >= confidence]
    if met:
        return dict(met[0], choice="met")
    if within:
        return dict(
            within[-1],
            choice="most-accurate" if budget_s is None else "most-accurate-in-budget",
        )
    return dict(front_cells[0], choice="fastest")


def score(
    rows, classes, rate, confidence, budget_s, max_components, evidence="posteriors", n_init=1,
    reg_covar=1e-6,
):
    """The peer's report on `rows` (`movement,fold,class` then the features, one row per frame):
    the cells of the grid, their front, the selection and the accuracy along the movement."""
    movement = rows[:, 0].astype(int)
    ids = np.unique(movement)
    fold_of = {m: int(rows[movement == m][0, 1]) for m in ids}
    class_of = {m: int(rows[movement == m][0, 2]) for m in ids}
    folds = max(fold_of.values()) + 1
    scored = []
    for f in range(folds):
        test = [m for m in ids if fold_of[m] == f]
        train = rows[np.isin(movement, test, invert=True)]
        frames = [rows[movement == m][:, 3:] for m in test]
        fold_curves = curves(train, frames, classes, max_components, evidence, n_init, reg_covar)
        for m, c in zip(test, fold_curves):
            scored.append((f, class_of[m], c))
    ratios = MARGINS if evidence == "log-posteriors" else RATIOS
    cells = [cell(scored, folds, r, s, rate) for r in ratios for s in SUMS]
    front_cells = front(cells)

    def along(p):
        return float(np.mean([pred[at(len(pred), p)] == cls for _, cls, (pred, _) in scored]))

    return {
        "peer": "scikit-learn LinearDiscriminantAnalysis(eigen) + GaussianMixture(full, BIC 1-3)",
        "evidence": evidence,
        "classes": classes,
        "movements": len(ids),
        "folds": folds,
        "movement_folds": [fold_of[m] for m in ids],
        "accuracy_along": {str(p): along(p) for p in ALONG},
        "cells": cells,
        "front": front_cells,
        "selection": dict(
            select(front_cells, confidence, budget_s),
            confidence=confidence,
            max_decision_s=budget_s,
        ),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("movements", type=pathlib.Path)
    parser.add_argument("out", type=pathlib.Path)
    parser.add_argument("--confidence", type=float, default=0.9)
    parser.add_argument("--max-decision-ms", type=float)
    parser.add_argument("--max-components", type=int, default=3)
    parser.add_argument("--n-init", type=int, default=1)
    parser.add_argument("--reg-covar", type=float, default=1e-6)
    parser.add_argument("--evidence", choices=["posteriors", "log-posteriors"], default="posteriors")
    args = parser.parse_args()

    classes, rate, rows = read(args.movements)
    budget = None if args.max_decision_ms is None else args.max_decision_ms / 1e3
    report = score(
        rows, classes, rate, args.confidence, budget, args.max_components, args.evidence,
        args.n_init, args.reg_covar,
    )
    json.dump(report, open(args.out, "w"), indent=1)


if __name__ == "__main__":
    main()
