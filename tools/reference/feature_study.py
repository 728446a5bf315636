"""Features beyond the paper on the real two-Myo recordings, measured by blocked cross-validation
with the scikit-learn build of the paper's method (`front_peer.score`), and what each feature
remembers from before the movement.

    pip install -r tools/reference/requirements.txt
    tools/reference/study.sh feature [DATA]        # DATA: ../shared/data/myo-reaching-5dir

WORK holds what `cargo run --example segmented_frames -- DATA WORK` writes: reachcast's frames of
every recording and its segmented movements with their blocked folds. The features are computed
here from the raw files, on the frames' own 100 Hz grid (checked: the angular velocity interpolated
here matches the frames' to 1e-9 rad/s):
- time-domain sEMG: MAV, waveform length, zero crossings and slope sign changes (both with a
  3-count threshold) of the raw 200 Hz samples in the 100 ms before each frame, per electrode;
- orientation: each armband's rotation matrix, from the quaternion of its IMU rows (interpolated
  and normalised, kept in one hemisphere);
- the elbow: the forearm's orientation in the upper arm's frame;
- rotation since the movement's (segmented) onset, per armband, from the quaternions and
  integrated from the frames' own angular velocity;
- the angular velocity integrated with a leak (time constant tau), and summed from the onset.
Every movement of a recording has the recording's class, so a feature that remembers where the arm
was before the movement can name the recording instead of the direction; the report says what
each remembers and how often the nearest onset posture is one of the same recording.
"""

import argparse
import csv
import datetime
import json
import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from front_peer import score  # noqa: E402

RATE_HZ = 100.0
BANDS = ["RU", "RL"]  # upper arm, forearm: the frames' order
GYRO = [0, 1, 2, 14, 15, 16]
IMU = GYRO[:3] + [3, 4, 5] + GYRO[3:] + [17, 18, 19]
TD_WINDOW_S = 0.1
TD_THRESHOLD = 3.0


def stamp(text):
    when = datetime.datetime.strptime(text.strip(), "%Y/%m/%d/%H:%M:%S.%f")
    return when.replace(tzinfo=datetime.timezone.utc).timestamp()


def read_imu(path):
    t, q, gyro = [], [], []
    for row in csv.DictReader(open(path)):
        t.append(stamp(row["time"]))
        q.append([float(row[f".orientation.{c}"]) for c in "xyzw"])
        gyro.append([np.radians(float(row[f".angular_velocity.{c}"])) for c in "xyz"])
    return np.array(t), np.array(q), np.array(gyro)


def read_emg(path):
    t, raw = [], []
    for row in csv.DictReader(open(path)):
        t.append(stamp(row["time"]))
        raw.append([float(v) for v in row[".data"].strip("()").split(",")])
    t = np.array(t)
    # Two samples of one notification share a stamp: the first is a period (5 ms) earlier.
    moved = t.copy()
    moved[:-1][t[1:] == t[:-1]] -= 0.005
    return moved, np.array(raw)


def rotation(q):
    x, y, z, w = q.T
    return np.stack(
        [
            1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
            2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
            2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
        ],
        axis=1,
    ).reshape(-1, 3, 3)


def time_domain(t, raw, frame_t):
    """MAV, WL, ZC, SSC of each electrode over the window before each frame: 32 per armband."""
    out = np.zeros((len(frame_t), 32))
    lo = np.searchsorted(t, frame_t - TD_WINDOW_S, side="right")
    hi = np.searchsorted(t, frame_t, side="right")
    for i, (a, b) in enumerate(zip(lo, hi)):
        x = raw[a:b]
        if len(x) < 3:
            continue
        step = np.diff(x, axis=0)
        zc = (x[:-1] * x[1:] < 0) & (np.abs(step) >= TD_THRESHOLD)
        d1, d2 = x[1:-1] - x[:-2], x[1:-1] - x[2:]
        ssc = (d1 * d2 > 0) & ((np.abs(d1) >= TD_THRESHOLD) | (np.abs(d2) >= TD_THRESHOLD))
        out[i] = np.concatenate(
            [np.abs(x).mean(0), np.abs(step).sum(0), zc.sum(0), ssc.sum(0)]
        )
    return out


def recording(data, work, session):
    frames = np.loadtxt(work / f"frames-{session}.csv", delimiter=",", skiprows=1)
    streams = {
        band: (
            read_imu(data / f"task_{session}-{band}_myo-imu.csv"),
            read_emg(data / f"task_{session}-{band}_myo-emg.csv"),
        )
        for band in BANDS
    }
    start = max(max(imu[0][0], emg[0][0]) for imu, emg in streams.values())
    frame_t = start + np.arange(len(frames)) / RATE_HZ
    rotations, td = [], []
    for b, band in enumerate(BANDS):
        (t, q, gyro), (emg_t, raw) = streams[band]
        here = np.stack([np.interp(frame_t, t, gyro[:, k]) for k in range(3)], axis=1)
        error = np.abs(here - frames[:, GYRO[3 * b : 3 * b + 3]]).max()
        if error > 1e-9:
            sys.exit(f"task {session} {band}: the frames' grid is not found ({error} rad/s apart)")
        q = q.copy()
        for i in range(1, len(q)):
            if np.dot(q[i], q[i - 1]) < 0:
                q[i] = -q[i]
        qi = np.stack([np.interp(frame_t, t, q[:, k]) for k in range(4)], axis=1)
        rotations.append(rotation(qi / np.linalg.norm(qi, axis=1, keepdims=True)))
        td.append(time_domain(emg_t, raw, frame_t))
    r = np.stack(rotations, axis=1)  # frames × armband × 3 × 3
    return {
        "frames": frames,
        "td": np.concatenate(td, axis=1),
        "orientation": r.reshape(len(frames), 18),
        "elbow": np.einsum("nji,njk->nik", r[:, 0], r[:, 1]).reshape(len(frames), 9),
        "rotations": r,
    }


def leaky(gyro, tau):
    keep = np.exp(-1.0 / (RATE_HZ * tau))
    out = np.zeros_like(gyro)
    for i in range(1, len(gyro)):
        out[i] = keep * out[i - 1] + gyro[i] / RATE_HZ
    return out


def since_onset_rotation(r, start, end):
    return np.einsum("bji,nbjk->nbik", r[start], r[start:end]).reshape(end - start, 18)


def integrated_rotation(gyro):
    """Each armband's rotation since the first frame, integrated from its body-frame angular
    velocity (R <- R exp([w dt]x), Rodrigues): what a predictor can compute from frames alone."""
    out = np.zeros((len(gyro), 18))
    for b in range(2):
        r = np.eye(3)
        for i, w in enumerate(gyro[:, 3 * b : 3 * b + 3] / RATE_HZ):
            angle = np.linalg.norm(w)
            k = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
            if angle > 1e-12:
                step = np.eye(3) + np.sin(angle) / angle * k + (1 - np.cos(angle)) / angle**2 * k @ k
            else:
                step = np.eye(3) + k
            r = r @ step
            out[i, 9 * b : 9 * b + 9] = r.reshape(9)
    return out


# name, what the feature remembers from before the movement's onset, its rows for a movement
FEATURES = [
    ("paper: IMU + sEMG envelopes", "nothing", lambda rec, a, b: rec["frames"][a:b]),
    ("IMU + time-domain sEMG", "nothing",
     lambda rec, a, b: np.hstack([rec["frames"][a:b, IMU], rec["td"][a:b]])),
    ("paper + time-domain sEMG", "nothing",
     lambda rec, a, b: np.hstack([rec["frames"][a:b], rec["td"][a:b]])),
    ("paper + summed angular velocity from the onset", "nothing",
     lambda rec, a, b: np.hstack([rec["frames"][a:b], np.cumsum(rec["frames"][a:b, GYRO], 0) / RATE_HZ])),
    ("paper + rotation since the onset", "nothing",
     lambda rec, a, b: np.hstack([rec["frames"][a:b], since_onset_rotation(rec["rotations"], a, b)])),
    ("paper + rotation since the onset, integrated from the frames' angular velocity", "nothing",
     lambda rec, a, b: np.hstack([rec["frames"][a:b], integrated_rotation(rec["frames"][a:b, GYRO])])),
    ("paper + leaky integral of the angular velocity, tau 0.5 s", "the last half second",
     lambda rec, a, b: np.hstack([rec["frames"][a:b], rec["leaky 0.5"][a:b]])),
    ("paper + leaky integral of the angular velocity, tau 1 s", "the last second",
     lambda rec, a, b: np.hstack([rec["frames"][a:b], rec["leaky 1"][a:b]])),
    ("paper + elbow orientation", "the posture",
     lambda rec, a, b: np.hstack([rec["frames"][a:b], rec["elbow"][a:b]])),
    ("paper + armband orientation", "the posture",
     lambda rec, a, b: np.hstack([rec["frames"][a:b], rec["orientation"][a:b]])),
]


def nearest_onset_from_same_recording(recordings, movements):
    poses = np.array([recordings[m["session"]]["rotations"][m["start"]] for m in movements])
    sessions = np.array([m["session"] for m in movements])
    cos = (np.einsum("abij,cbij->acb", poses, poses) - 1) / 2
    apart = np.degrees(np.arccos(np.clip(cos, -1, 1))).sum(axis=2)
    np.fill_diagonal(apart, np.inf)
    return float((sessions[apart.argmin(axis=1)] == sessions).mean())


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("data", type=pathlib.Path)
    parser.add_argument("work", type=pathlib.Path)
    parser.add_argument("--confidence", type=float, default=0.9)
    parser.add_argument("--budget-ms", type=float, default=250.0)
    args = parser.parse_args()

    movements = [
        {k: int(v) for k, v in row.items()}
        for row in csv.DictReader(open(args.work / "movements.csv"))
    ]
    recordings = {s: recording(args.data, args.work, s) for s in sorted({m["session"] for m in movements})}
    for rec in recordings.values():
        for tau in (0.5, 1):
            rec[f"leaky {tau}"] = leaky(rec["frames"][:, GYRO], tau)
    classes = [str(c) for c in range(max(m["class"] for m in movements) + 1)]
    budget = args.budget_ms / 1e3
    results = []
    print(f"| features | channels | remembers | accuracy at 10 / 20 / 30 / 50 / 100 % | rule at {100 * args.confidence:.0f} % | best within {args.budget_ms:.0f} ms |")
    print("|---|---|---|---|---|---|")
    for name, memory, rows_of in FEATURES:
        blocks = []
        for m in movements:
            x = rows_of(recordings[m["session"]], m["start"], m["end"])
            head = np.tile([m["movement"], m["fold"], m["class"]], (len(x), 1))
            blocks.append(np.hstack([head, x]))
        report = score(np.vstack(blocks), classes, RATE_HZ, args.confidence, None, 3)
        within = [c for c in report["front"] if c["time_s"] <= budget]
        best = max((c["accuracy"] for c in within), default=0.0)
        along = " / ".join(f"{100 * a:.1f}" for a in report["accuracy_along"].values())
        rule = report["selection"]
        print(
            f"| {name} | {blocks[0].shape[1] - 3} | {memory} | {along} | "
            f"{100 * rule['accuracy']:.1f} % in {1e3 * rule['time_s']:.0f} ms | {100 * best:.1f} % |",
            flush=True,
        )
        results.append(dict(features=name, remembers=memory, channels=blocks[0].shape[1] - 3,
                            accuracy_along=report["accuracy_along"], rule=rule, best_within_budget=best))
    same = nearest_onset_from_same_recording(recordings, movements)
    print(f"\nThe nearest onset posture (both armbands) of {100 * same:.1f} % of the movements is one of the same recording.")
    json.dump({"features": results, "nearest_onset_same_recording": same},
              open(args.work / "feature_study.json", "w"), indent=1)


if __name__ == "__main__":
    main()
