"""What carries the direction in the rosbag recordings, and what names only the recording: the
paper's evidence on several inputs and splits, where in a repetition the direction arrives, and
what the armbands' own fused orientation remembers.

    pip install -r tools/reference/requirements.txt
    tools/reference/study.sh rosbag [DATA]         # DATA: ../shared/data/myo-franka-9dir

WORK holds what `cargo run --example segmented_frames -- DATA WORK` writes: reachcast's frames of
every bag and its segmented movements (whole repetitions). The orientation is read here from the
bags' `sensor_msgs/msg/Imu` messages (the PyPI mcap packages) onto the frames' own 100 Hz grid
(found by the angular velocity: interpolated here it matches the frames' to 0.01 rad/s).

The direction model is the paper's with `train`'s settings for recordings without a protocol:
standardised inputs (or LDA, the paper's FDA), one GaussianMixture of 4 full-covariance components
(reg_covar 1e-2, 2 starts) per class, log posteriors floored at -10 nats summed from the
repetition's onset; and the IMU channels alone in 12 components (`train --reducer imu
--max-components 12`, whose BIC takes all 12). Splits: each recording's first repetition
against its others, both ways; a radius left out (every recording tested by a model that never
saw it, its direction's other radii, recorded minutes before and after it, in training); a day
left out (h0 and h1 were recorded nine days apart, each in direction order).
"""

import argparse
import csv
import pathlib
import re
import sys

import numpy as np
from mcap_ros2.reader import read_ros2_messages
from scipy.special import logsumexp
from scipy.stats import spearmanr
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.mixture import GaussianMixture
from sklearn.neighbors import KNeighborsClassifier
from sklearn.preprocessing import StandardScaler

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from feature_study import BANDS, GYRO, IMU, RATE_HZ, rotation  # noqa: E402
from front_peer import LOG_POSTERIOR_FLOOR, at  # noqa: E402

TOPICS = [f"/{band}_myo/imu" for band in BANDS]
ALL_TOPICS = TOPICS + [f"/{band}_myo/emg" for band in BANDS]
EMG = [c for c in range(28) if c not in IMU]
ALONG = [10, 20, 30, 50, 70, 100]
REST_S = 0.5
GRID_TOLERANCE = 0.01  # rad/s
TEMPLATE_STEP = 4  # template matching at 25 Hz


def bag(path, frames):
    """The bag's first log time and each armband's rotation matrix on the frames' grid."""
    stamps = {t: [] for t in ALL_TOPICS}
    quats = {t: [] for t in TOPICS}
    gyro = {t: [] for t in TOPICS}
    for m in read_ros2_messages(str(path), topics=ALL_TOPICS):
        topic = m.channel.topic
        stamps[topic].append(m.log_time_ns * 1e-9)
        if topic in quats:
            o, w = m.ros_msg.orientation, m.ros_msg.angular_velocity
            quats[topic].append([o.x, o.y, o.z, o.w])
            gyro[topic].append(np.radians([w.x, w.y, w.z]))
    offsets = np.arange(len(frames)) / RATE_HZ

    def apart(start):
        return max(
            np.abs(np.interp(start + offsets, stamps[topic], np.array(gyro[topic])[:, k])
                   - frames[:, GYRO[3 * b + k]]).max()
            for b, topic in enumerate(TOPICS)
            for k in range(3)
        )

    # The grid starts where all four streams have begun, the EMG's re-timed clock included: found
    # within 10 ms of the latest first log time by the angular velocity the frames carry.
    latest = max(s[0] for s in stamps.values())
    start = min((latest + 1e-5 * k for k in range(-1000, 1001)), key=apart)
    gap = apart(start)
    if gap > GRID_TOLERANCE:
        sys.exit(f"{path.name}: the frames' grid is not found ({gap} rad/s apart)")
    frame_t = start + offsets
    rotations = []
    for topic in TOPICS:
        t = np.array(stamps[topic])
        q = np.array(quats[topic])
        for i in range(1, len(q)):
            if np.dot(q[i], q[i - 1]) < 0:
                q[i] = -q[i]
        qi = np.stack([np.interp(frame_t, t, q[:, k]) for k in range(4)], axis=1)
        rotations.append(rotation(qi / np.linalg.norm(qi, axis=1, keepdims=True)).reshape(-1, 9))
    return start, np.hstack(rotations)


# name, its rows for frames a..b of a recording, whether LDA (the paper's FDA) projects them, and
# the components of each class's mixture
INPUTS = [
    ("the paper's 28 channels", lambda r, a, b: r["frames"][a:b], False, 4),
    ("the 12 IMU channels", lambda r, a, b: r["frames"][a:b, IMU], False, 4),
    ("the 12 IMU channels, 12 components", lambda r, a, b: r["frames"][a:b, IMU], False, 12),
    ("the 16 sEMG envelopes", lambda r, a, b: r["frames"][a:b, EMG], False, 4),
    ("the paper's 28 channels by LDA (the paper's FDA)", lambda r, a, b: r["frames"][a:b], True, 4),
    ("the 28 channels + the armbands' fused orientation",
     lambda r, a, b: np.hstack([r["frames"][a:b], r["orientation"][a:b]]), False, 4),
    ("the armbands' fused orientation alone", lambda r, a, b: r["orientation"][a:b], False, 4),
]


def evidence(train, test, classes, lda, components):
    """Summed floored log posteriors along every test movement, from its onset."""
    x = np.vstack([rows for rows, _ in train])
    y = np.concatenate([[c] * len(rows) for rows, c in train])
    if lda:
        projection = LinearDiscriminantAnalysis(solver="eigen", n_components=len(classes) - 1)
    else:
        projection = StandardScaler()
    project = projection.fit(x, y).transform
    z = project(x)
    models = [
        GaussianMixture(
            components, covariance_type="full", reg_covar=1e-2, n_init=2, random_state=0
        ).fit(z[y == c])
        for c in classes
    ]
    out = []
    for rows, c in test:
        log_p = np.stack([m.score_samples(project(rows)) for m in models], axis=1)
        log_rho = np.maximum(log_p - logsumexp(log_p, axis=1, keepdims=True), -LOG_POSTERIOR_FLOOR)
        out.append((classes.index(c), log_rho))
    return out


def along(scored):
    return [
        100 * np.mean([np.cumsum(lr, 0)[at(len(lr), p)].argmax() == c for c, lr in scored])
        for p in ALONG
    ]


def tenths(scored):
    """Each tenth of the repetition alone: the class its own summed evidence leads with."""
    return [
        100 * np.mean(
            [lr[len(lr) * k // 10 : len(lr) * (k + 1) // 10].sum(0).argmax() == c for c, lr in scored]
        )
        for k in range(10)
    ]


def template_distances(query, templates):
    """Open-end DTW of every prefix of `query` onto each template (steps (1,0), (1,1), (1,2), so a
    row is one vector operation): per template, the mean cost per query frame of each prefix's
    best match."""
    width = max(len(t) for t in templates)
    stack = np.full((len(templates), width, query.shape[1]), np.inf)
    for k, t in enumerate(templates):
        stack[k, : len(t)] = t
    cost = np.sqrt(((query[:, None, None, :] - stack[None]) ** 2).sum(-1))  # query × template × width
    cost = np.nan_to_num(cost, nan=np.inf, posinf=np.inf)
    d = np.full((len(templates), width + 2), np.inf)
    d[:, 2] = cost[0, :, 0]
    out = np.empty((len(query), len(templates)))
    out[0] = d[:, 2]
    for i in range(1, len(query)):
        best = np.minimum(np.minimum(d[:, 2:], d[:, 1:-1]), d[:, :-2])
        d = np.concatenate([np.full((len(templates), 2), np.inf), best + cost[i]], axis=1)
        out[i] = d[:, 2:].min(axis=1) / (i + 1)
    return out


def table(title, header, rows):
    print(f"\n{title}\n\n| {' | '.join(header)} |\n|{'---|' * len(header)}")
    for r in rows:
        print("| " + " | ".join(r) + " |", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("data", type=pathlib.Path)
    parser.add_argument("work", type=pathlib.Path)
    args = parser.parse_args()

    bags = sorted(args.data.glob("*.mcap"))
    movements = [
        {k: int(v) for k, v in row.items()}
        for row in csv.DictReader(open(args.work / "movements.csv"))
    ]
    recordings = {}
    for s in sorted({m["session"] for m in movements}):
        frames = np.loadtxt(args.work / f"frames-{s}.csv", delimiter=",", skiprows=1)
        start, orientation = bag(bags[s], frames)
        name = bags[s].stem
        radius, degrees, day = (int(v) for v in re.match(r"H_r(\d)deg(\d+)h(\d)", name).groups())
        recordings[s] = dict(frames=frames, orientation=orientation, start=start, name=name,
                             radius=radius, degrees=degrees, day=day)
    first = {}
    for m in sorted(movements, key=lambda m: (m["session"], m["start"])):
        m["repetition"] = 0 if m["session"] not in first else 1
        first.setdefault(m["session"], m)
    classes = sorted({m["class"] for m in movements})
    rec = lambda m: recordings[m["session"]]  # noqa: E731
    splits = [
        ("one repetition → the other", [lambda m, r=r: m["repetition"] == r for r in (0, 1)]),
        ("a radius left out", [lambda m, r=r: rec(m)["radius"] == r for r in (1, 2, 3)]),
        ("a day left out", [lambda m, d=d: rec(m)["day"] == d for d in (0, 1)]),
    ]
    print(f"{len(movements)} repetitions of {len(recordings)} recordings, {len(classes)} classes.")

    rows = []
    for day in (0, 1):
        here = sorted((r["start"], r["degrees"]) for r in recordings.values() if r["day"] == day)
        rho = spearmanr([t for t, _ in here], [d for _, d in here]).statistic
        order = " ".join(str(d) for _, d in here)
        rows.append([f"h{day}", f"{(here[-1][0] - here[0][0]) / 60:.0f} min", f"{rho:.2f}", order])
    table("Recording order (the bags' first log times)",
          ["day", "span", "Spearman ρ, time vs direction", "directions in recording order"], rows)

    def rest(m, kind):
        a = m["start"]
        lo = max(0, a - int(REST_S * RATE_HZ))
        block = rec(m)["frames"][lo:a] if kind == "channels" else rec(m)["orientation"][lo:a]
        return block.mean(0)

    rows = []
    for kind in ("channels", "orientation"):
        cells = []
        for _, tests in splits:
            hits = []
            for is_test in tests:
                train = [m for m in movements if not is_test(m)]
                test = [m for m in movements if is_test(m)]
                knn = KNeighborsClassifier(1).fit([rest(m, kind) for m in train], [m["class"] for m in train])
                hits += list(knn.predict([rest(m, kind) for m in test]) == [m["class"] for m in test])
            cells.append(f"{100 * np.mean(hits):.1f}")
        rows.append(["the 28 channels" if kind == "channels" else "the fused orientation"] + cells)
    table(f"The class of the nearest rest: 1-NN on the mean of the {REST_S} s before each onset "
          f"(chance {100 / len(classes):.0f} %)", ["input"] + [n for n, _ in splits], rows)

    rows, kept = [], {}
    for name, rows_of, lda, components in INPUTS:
        for split, tests in splits:
            scored = []
            for is_test in tests:
                rows_in = lambda keep: [  # noqa: E731
                    (rows_of(rec(m), m["start"], m["end"]), m["class"])
                    for m in movements
                    if is_test(m) == keep
                ]
                scored += evidence(rows_in(False), rows_in(True), classes, lda, components)
            kept[(name, split)] = scored
            rows.append([name, split] + [f"{a:.1f}" for a in along(scored)])
    table("Summed evidence from the repetition's onset: % right at a share of the repetition",
          ["input", "split"] + [f"{p} %" for p in ALONG], rows)

    speed = []
    for m in movements:
        w = rec(m)["frames"][m["start"] : m["end"], GYRO]
        total = np.linalg.norm(w[:, :3], axis=1) + np.linalg.norm(w[:, 3:], axis=1)
        speed.append([total[len(total) * k // 20 : len(total) * (k + 1) // 20].mean() for k in range(20)])
    table("The arm's speed along the repetition: median over repetitions of |ω_upper| + |ω_forearm| "
          "(rad/s) in each twentieth", [f"{5 * k}-{5 * k + 5} %" for k in range(20)],
          [[f"{v:.1f}" for v in np.median(speed, axis=0)]])

    rows = []
    for name in [n for n, _, _, _ in INPUTS[:3]]:
        scored = kept[(name, splits[0][0])]
        rows.append([name] + [f"{a:.0f}" for a in tenths(scored)])
    table(f"Each tenth of the repetition alone ({splits[0][0]}): % right",
          ["input"] + [f"{10 * k}-{10 * k + 10} %" for k in range(10)], rows)

    seq = {}
    imu = np.vstack([rec(m)["frames"][m["start"] : m["end"], IMU] for m in movements])
    mu, sd = imu.mean(0), imu.std(0)
    for m in movements:
        seq[id(m)] = ((rec(m)["frames"][m["start"] : m["end"], IMU] - mu) / sd)[::TEMPLATE_STEP]
    hits = []
    for is_test in splits[0][1]:
        train = [m for m in movements if not is_test(m)]
        templates = [seq[id(m)] for m in train]
        for m in (m for m in movements if is_test(m)):
            d = template_distances(seq[id(m)], templates)
            n = len(d)
            hits.append([train[d[at(n, p)].argmin()]["class"] == m["class"] for p in ALONG])
    table(f"Template matching, no evidence: the class of the nearest training repetition by DTW of "
          f"the standardised IMU channels so far ({splits[0][0]}): % right",
          [f"{p} %" for p in ALONG], [[f"{100 * a:.1f}" for a in np.mean(hits, axis=0)]])


if __name__ == "__main__":
    main()
