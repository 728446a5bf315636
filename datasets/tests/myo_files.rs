//! The two-Myo loader: on the shared real recordings (skipped, with a message, when they are not
//! there) and on small hand-made files with one defect each; and the same recordings fed sample by
//! sample, as a live source feeds them, giving the loader's frames.

use std::path::{Path, PathBuf};

use reachcast_datasets::myo::frames::FrameAssembler;
use reachcast_datasets::myo::{MyoTask, find_tasks, parse_emg, parse_imu, stream_rates};
use reachcast_datasets::{OpenError, RecordingFormat, open};
use reachcast_motion::Armband;
use reachcast_motion::features::gyro_speed;

fn shared_recordings() -> Option<PathBuf> {
    reachcast_tests::shared_data("myo-reaching-5dir")
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn real_recordings_load_with_rates_units_and_alignment() {
    let Some(dir) = shared_recordings() else {
        return;
    };
    let sut = open(&dir).unwrap();
    assert_eq!(sut.format, RecordingFormat::MyoCsv);
    assert_eq!(sut.sessions.len(), 5);
    for task in find_tasks(&dir).unwrap() {
        for [imu, emg] in stream_rates(&task).unwrap() {
            assert!(
                (49.0..51.0).contains(&imu),
                "task {}: IMU at {imu} Hz",
                task.task
            );
            assert!(
                (198.0..202.0).contains(&emg),
                "task {}: EMG at {emg} Hz",
                task.task
            );
        }
    }
    for (k, session) in sut.sessions.iter().enumerate() {
        let name = format!("task {}", k + 1);
        assert_eq!(session.classes, ["E", "NE", "N", "NW", "W"]);
        assert_eq!(session.movement_class, Some(k), "{name}");
        assert_eq!(session.sample_rate_hz, 100.0);
        // ~29-31 s of each file, at 100 Hz.
        assert!(
            (2850..3150).contains(&session.frames.len()),
            "{name}: {} frames",
            session.frames.len()
        );
        for band in Armband::ALL {
            let acc = median(
                session
                    .frames
                    .iter()
                    .map(|f| f[band.accel()].iter().map(|a| a * a).sum::<f64>().sqrt())
                    .collect(),
            );
            assert!(
                (0.95..1.05).contains(&acc),
                "{name} {band:?}: median |acc| {acc} g"
            );
            assert!(
                session
                    .frames
                    .iter()
                    .all(|f| f[band.emg()].iter().all(|e| (0.0..=128.0).contains(e)))
            );
        }
        // deg/s became rad/s: the summed speed's 95th percentile is a few rad/s, not hundreds.
        let mut speed: Vec<f64> = session.frames.iter().map(gyro_speed).collect();
        speed.sort_by(f64::total_cmp);
        let p95 = speed[speed.len() * 95 / 100];
        assert!(
            (4.0..20.0).contains(&p95),
            "{name}: p95 gyro speed {p95} rad/s"
        );
        // The two armbands move together: their speeds correlate best at (near) zero lag.
        let band_speed = |band: Armband| -> Vec<f64> {
            session
                .frames
                .iter()
                .map(|f| f[band.gyro()].iter().map(|g| g * g).sum::<f64>().sqrt())
                .collect()
        };
        let (upper, fore) = (band_speed(Armband::UpperArm), band_speed(Armband::Forearm));
        let correlation = |lag: i64| -> f64 {
            let n = upper.len() as i64;
            (50..n - 50)
                .map(|i| upper[i as usize] * fore[(i + lag) as usize])
                .sum()
        };
        let best = (-20..=20)
            .max_by(|&a, &b| correlation(a).total_cmp(&correlation(b)))
            .unwrap();
        assert!(
            best.abs() <= 3,
            "{name}: armbands best aligned at a lag of {best} frames"
        );
    }
}

const IMU_HEADER: &str = "time,.header.seq,.header.stamp.secs,.header.stamp.nsecs,.header.frame_id,.orientation.x,.orientation.y,.orientation.z,.orientation.w,.orientation_covariance,.angular_velocity.x,.angular_velocity.y,.angular_velocity.z,.angular_velocity_covariance,.linear_acceleration.x,.linear_acceleration.y,.linear_acceleration.z,.linear_acceleration_covariance";

fn stamp(ms: u64) -> String {
    format!(
        "2022/11/28/22:55:{:02}.{:06}",
        10 + ms / 1000,
        (ms % 1000) * 1000
    )
}

/// A change to the lines of one file of a task, given the file's name.
type Edit = dyn Fn(&str, &mut Vec<String>);

/// A 2 s task at 50 Hz IMU / 200 Hz EMG, with `edit(file, lines)` applied to each file's lines.
fn write_task(dir: &Path, edit: &Edit) {
    std::fs::create_dir_all(dir).unwrap();
    for arm in ["RU", "RL"] {
        let mut imu = vec![IMU_HEADER.to_string()];
        for i in 0..100u64 {
            imu.push(format!(
                "{},{i},0,0,{arm}_myo,0,0,0,1,\"(0.0, 0.0)\",{:.3},-2.5,1.0,\"(0.0, 0.0)\",0.01,0.02,1.0,\"(0.0, 0.0)\"",
                stamp(i * 20),
                (i as f64 * 0.3).sin() * 30.0
            ));
        }
        let mut emg = vec!["time,.data".to_string()];
        for i in 0..200u64 {
            for j in 0..2 {
                emg.push(format!(
                    "{},\"({}, -3, 5, 2, 1, -2, 7, -1)\"",
                    stamp(i * 10) + &format!("{j}"),
                    j + i % 5
                ));
            }
        }
        let imu_name = format!("task_1-{arm}_myo-imu.csv");
        let emg_name = format!("task_1-{arm}_myo-emg.csv");
        edit(&imu_name, &mut imu);
        edit(&emg_name, &mut emg);
        std::fs::write(dir.join(imu_name), imu.join("\n") + "\n").unwrap();
        std::fs::write(dir.join(emg_name), emg.join("\n") + "\n").unwrap();
    }
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("reachcast-myo-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn hand_made_task_loads_with_converted_units() {
    let dir = scratch("good");
    write_task(&dir, &|_, _| {});
    let sut = open(&dir).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    let session = &sut.sessions[0];
    assert_eq!(session.classes, ["E"]);
    assert!(
        (195..=200).contains(&session.frames.len()),
        "{}",
        session.frames.len()
    );
    let f = &session.frames[50];
    assert!(
        (f[1] - (-2.5f64).to_radians()).abs() < 1e-12 && (f[2] - 1f64.to_radians()).abs() < 1e-12
    );
    assert!((f[5] - 1.0).abs() < 1e-12 && (f[19] - 1.0).abs() < 1e-12);
    assert!(f[6..14].iter().all(|e| *e > 0.0));
}

#[test]
fn defective_files_fail_naming_file_line_and_column() {
    let cases: [(&str, &Edit, &str); 7] = [
        (
            "truncated",
            &|f, l| {
                if f.contains("RL_myo-imu") {
                    l[40].truncate(30)
                }
            },
            "task_1-RL_myo-imu.csv:41: ",
        ),
        (
            "non-numeric",
            &|f, l| {
                if f.contains("RU_myo-imu") {
                    l[7] = l[7].replace(",-2.5,", ",abc,")
                }
            },
            "task_1-RU_myo-imu.csv:8: column \".angular_velocity.y\": \"abc\"",
        ),
        (
            "bad tuple",
            &|f, l| {
                if f.contains("RU_myo-emg") {
                    l[9] = l[9].replace(", 7,", ", 300,")
                }
            },
            "task_1-RU_myo-emg.csv:10: column \".data\": 300",
        ),
        (
            "backwards",
            &|f, l| {
                if f.contains("RL_myo-emg") {
                    l[30] = l[30].replacen("22:55:10", "22:55:09", 1)
                }
            },
            "task_1-RL_myo-emg.csv:31: time goes back",
        ),
        (
            "gap",
            &|f, l| {
                if f.contains("RU_myo-imu") {
                    l.drain(20..30);
                }
            },
            "task_1-RU_myo-imu.csv:21: a gap of 220 ms",
        ),
        (
            "missing column",
            &|f, l| {
                if f.contains("RL_myo-imu") {
                    l[0] = l[0].replace(".linear_acceleration.z", ".lin_acc_z")
                }
            },
            "no column \".linear_acceleration.z\"",
        ),
        (
            "bad time",
            &|f, l| {
                if f.contains("RU_myo-emg") {
                    l[3] = l[3].replacen("2022/11/28", "2022-11-28", 1)
                }
            },
            "task_1-RU_myo-emg.csv:4: column \"time\"",
        ),
    ];
    for (name, edit, expected) in cases {
        let dir = scratch(name);
        write_task(&dir, edit);
        let err = open(&dir).unwrap_err().to_string();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(err.contains(expected), "{name}: {err}");
    }
    let dir = scratch("missing file");
    write_task(&dir, &|_, _| {});
    std::fs::remove_file(dir.join("task_1-RL_myo-emg.csv")).unwrap();
    let err = open(&dir).unwrap_err();
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(
        err.to_string().contains("task 1: missing") && err.to_string().contains("RL_myo-emg"),
        "{err}"
    );
    let empty = scratch("empty");
    std::fs::create_dir_all(&empty).unwrap();
    assert!(matches!(open(&empty), Err(OpenError::Empty { .. })));
    std::fs::remove_dir_all(&empty).unwrap();
}

/// Every sample of `task`'s four files in arrival order — by stamp, IMU before EMG at one stamp —
/// as a live source would hand them on.
fn in_arrival_order(task: &MyoTask) -> Vec<(f64, Armband, Sample)> {
    let mut samples = Vec::new();
    for (band, [imu, emg]) in Armband::ALL.into_iter().zip(&task.files) {
        let open = |p: &PathBuf| std::fs::File::open(p).unwrap();
        let imu = parse_imu(open(imu), "imu").unwrap();
        let emg = parse_emg(open(emg), "emg").unwrap();
        samples.extend(
            imu.t
                .iter()
                .zip(imu.values)
                .map(|(&t, v)| (t, band, Sample::Imu(v))),
        );
        samples.extend(
            emg.t
                .iter()
                .zip(emg.values)
                .map(|(&t, v)| (t, band, Sample::Emg(v))),
        );
    }
    // Stable: each stream keeps its order.
    samples.sort_by(|a, b| a.0.total_cmp(&b.0));
    samples
}

#[derive(Debug, Clone, Copy)]
enum Sample {
    Imu([f64; 6]),
    Emg([f64; 8]),
}

#[test]
fn a_live_feed_of_the_recordings_gives_the_frames_of_the_loader_as_they_become_due() {
    let Some(dir) = shared_recordings() else {
        return;
    };
    let loaded = open(&dir).unwrap();
    for (task, session) in find_tasks(&dir).unwrap().iter().zip(&loaded.sessions) {
        let mut live = FrameAssembler::new();
        let mut frames = Vec::new();
        let mut most_behind = 0.0f64;
        for (t, band, sample) in in_arrival_order(task) {
            match sample {
                Sample::Imu(v) => live.imu(band, t, v),
                Sample::Emg(v) => live.emg(band, t, v),
            }
            let ready = live.ready();
            if let (false, Some((start, _))) = (ready.is_empty(), live.span()) {
                let newest = start + (frames.len() + ready.len() - 1) as f64 / 100.0;
                most_behind = most_behind.max(t - newest);
            }
            frames.extend(ready);
        }
        frames.extend(live.finish());
        assert_eq!(frames, session.frames, "task {}", task.task);
        // A frame is out as soon as its last stream covers it: within an IMU period and a gap.
        assert!(
            most_behind < 0.1,
            "task {}: {most_behind} s behind",
            task.task
        );
    }
}
