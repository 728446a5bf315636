//! The sensor process's handler for live armbands: decoded notifications in, 100 Hz frames out,
//! through the recordings' own [`FrameAssembler`].
//!
//! A link (the Bluetooth one in [`crate::myo_ble`], a test's channel) sends [`Sample`]s stamped on
//! arrival. Every tick the handler hands them to the assembler and publishes each frame that has
//! become due, stamped with the time it goes out. A stream that falls silent for longer than
//! [`MAX_GAP_S`] (an armband out of range, a dropped connection) is a gap: nothing is interpolated
//! across it. The handler says so, and when all four streams are back it starts a new stream of
//! frames, so the stages downstream start over as after any gap. An armband whose link ended
//! ([`Sample::Lost`]) does not come back by itself: the handler stops, and the process exits with
//! an error, so the supervisor restarts it and it connects again.
//!
//! A frame's `t_sensor_ns` is when it goes out: the assembler makes a frame once every stream
//! has a sample at or after its time, so it leaves 10-30 ms after the moment it stands for, plus
//! the radio's delay, which the latencies measured from it do not include.

use std::sync::mpsc::{Receiver, TryRecvError};

use reachcast_datasets::myo::ble::Imu;
use reachcast_datasets::myo::frames::FrameAssembler;
use reachcast_motion::Armband;
use reachcast_motion::online::Stamp;
use reachcast_shared_types::messages::SensorFrame;
use reachcast_shared_types::seam::FrameOrigin;
use reachcast_shared_types::serve::{Flow, Handler, Ports, Publish};
use reachcast_shared_types::transport::{Topic, TransportError};

/// The longest silence of a stream that frames are interpolated across, s: the recordings' loader
/// refuses a longer gap for the same reason.
pub const MAX_GAP_S: f64 = 0.1;

/// What a link receives from the armbands, stamped with its arrival in seconds from the link's
/// start.
#[derive(Debug, Clone, PartialEq)]
pub enum Sample {
    /// An EMG notification: two consecutive raw samples of the eight electrodes.
    Emg {
        /// Which armband.
        band: Armband,
        /// Arrival, s.
        t: f64,
        /// The two samples.
        samples: [[i8; 8]; 2],
    },
    /// An IMU notification.
    Imu {
        /// Which armband.
        band: Armband,
        /// Arrival, s.
        t: f64,
        /// Its values.
        imu: Imu,
    },
    /// A battery reading, percent.
    Battery {
        /// Which armband.
        band: Armband,
        /// Percent.
        percent: u8,
    },
    /// The link to an armband ended.
    Lost {
        /// Which armband.
        band: Armband,
        /// Why.
        why: String,
    },
}

fn band_name(band: Armband) -> &'static str {
    match band {
        Armband::UpperArm => "upper-arm",
        Armband::Forearm => "forearm",
    }
}

/// Publishes the frames of a live link; see the module's documentation.
#[derive(Debug)]
pub struct LiveSensorHandler<F> {
    samples: Receiver<Sample>,
    assembler: FrameAssembler,
    /// The last arrival of each armband's IMU and EMG.
    last: [[Option<f64>; 2]; 2],
    /// A gap is open: frames wait for every stream to be back.
    gap: bool,
    /// Why the link to an armband ended, once it did.
    lost: Option<String>,
    stream: u64,
    seq: u64,
    out: F,
}

impl<F: Publish<SensorFrame>> LiveSensorHandler<F> {
    /// The frames of `samples` as the stream `stream` (a new stream after each gap is
    /// `stream + 1`, `stream + 2`, …).
    pub fn new(samples: Receiver<Sample>, stream: u64, out: F) -> Self {
        Self {
            samples,
            assembler: FrameAssembler::new(),
            last: [[None; 2]; 2],
            gap: false,
            lost: None,
            stream,
            seq: 0,
            out,
        }
    }

    /// Frames sent so far in the current stream.
    pub fn sent(&self) -> u64 {
        self.seq
    }

    /// The current stream.
    pub fn stream(&self) -> u64 {
        self.stream
    }

    /// Where the frames went.
    pub fn output(&self) -> &F {
        &self.out
    }

    /// Why the link to an armband ended, if it did: the handler has stopped.
    pub fn lost(&self) -> Option<&str> {
        self.lost.as_deref()
    }

    /// Whether a sample of `band`'s `stream` (0 IMU, 1 EMG) at `t` follows a silence longer
    /// than [`MAX_GAP_S`]; records it as the stream's last.
    fn after_silence(&mut self, band: Armband, stream: usize, t: f64) -> bool {
        let b = band.index();
        let silent = self.last[b][stream].is_some_and(|last| t - last > MAX_GAP_S);
        self.last[b][stream] = Some(t);
        silent
    }

    /// Takes one sample, starting the frames over first when it ends a gap.
    fn take(&mut self, sample: Sample) {
        let (band, stream, t) = match &sample {
            Sample::Emg { band, t, .. } => (*band, 1, *t),
            Sample::Imu { band, t, .. } => (*band, 0, *t),
            Sample::Battery { band, percent } => {
                eprintln!("sensor: {} armband battery {percent} %", band_name(*band));
                return;
            }
            Sample::Lost { band, why } => {
                self.lost = Some(format!("lost the {} armband: {why}", band_name(*band)));
                return;
            }
        };
        if self.after_silence(band, stream, t) {
            eprintln!(
                "sensor: a gap of over {:.0} ms in the armbands' data: frames start over once both are back",
                MAX_GAP_S * 1e3
            );
            self.gap = true;
            self.restart();
            self.after_silence(band, stream, t);
        }
        match sample {
            Sample::Emg { samples, .. } => {
                for raw in samples {
                    self.assembler.emg(band, t, raw.map(f64::from));
                }
            }
            Sample::Imu { imu, .. } => {
                let [gx, gy, gz] = imu.gyro_rad_s();
                let [ax, ay, az] = imu.accel_g;
                self.assembler.imu(band, t, [gx, gy, gz, ax, ay, az]);
            }
            Sample::Battery { .. } | Sample::Lost { .. } => {}
        }
    }

    /// Starts the frames over after a gap: a new assembler and a new stream.
    fn restart(&mut self) {
        self.assembler = FrameAssembler::new();
        self.last = [[None; 2]; 2];
        self.stream += 1;
        self.seq = 0;
    }
}

impl<F> Ports for LiveSensorHandler<F> {
    const PUBLISHES: &'static [&'static str] = &[SensorFrame::NAME];
    const SUBSCRIBES: &'static [&'static str] = &[];
}

impl<F: Publish<SensorFrame>> Handler for LiveSensorHandler<F> {
    /// What arrived before serving began (a placement check, the wait for the chain) is stale:
    /// it is dropped, not sent as a burst of frames.
    fn start(&mut self, _now_ns: u64) -> Result<Flow, TransportError> {
        while self.samples.try_recv().is_ok() {}
        Ok(Flow::Continue)
    }

    fn tick(&mut self, now_ns: u64) -> Result<Flow, TransportError> {
        loop {
            match self.samples.try_recv() {
                Ok(sample) => self.take(sample),
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    self.lost
                        .get_or_insert_with(|| "the armbands' link ended".into());
                    break;
                }
            }
            if self.lost.is_some() {
                break;
            }
        }
        if self.lost.is_some() {
            return Ok(Flow::Stop);
        }
        while let Some(values) = self.assembler.next_frame() {
            let origin = FrameOrigin {
                stamp: Stamp {
                    stream: self.stream,
                    seq: self.seq,
                },
                t_sensor_ns: now_ns,
            };
            self.out.publish(SensorFrame::new(origin, values))?;
            self.seq += 1;
            if std::mem::take(&mut self.gap) {
                eprintln!("sensor: both armbands are back");
            }
        }
        Ok(Flow::Continue)
    }
}

/// The guided check of which armband is where: while the operator lifts the forearm (the elbow
/// still), the forearm's armband turns and the upper arm's barely does. `samples` are those of
/// the check's seconds; `Err` says what to change.
pub fn check_placement(samples: &[Sample]) -> Result<(), String> {
    let mut turned = [0.0; 2];
    let mut count = [0usize; 2];
    for sample in samples {
        if let Sample::Imu { band, imu, .. } = sample {
            let b = band.index();
            turned[b] += imu.gyro_rad_s().iter().map(|w| w * w).sum::<f64>();
            count[b] += 1;
        }
    }
    if count.contains(&0) {
        return Err("no IMU data from both armbands during the check".into());
    }
    let [upper, forearm] = [turned[0] / count[0] as f64, turned[1] / count[1] as f64];
    // Mean squared angular velocity, (rad/s)²: a lift turns the forearm at ~1 rad/s.
    let moved = 0.05;
    if upper >= forearm && upper >= moved {
        return Err(
            "the armband given as the upper arm's turned more than the forearm's: they are swapped; swap --upper and --forearm"
                .into(),
        );
    }
    if forearm < moved {
        return Err(
            "the forearm hardly moved: lift it (elbow on the table) within the check's seconds"
                .into(),
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc::channel;

    fn imu(band: Armband, t: f64, gyro_deg_s: f64) -> Sample {
        Sample::Imu {
            band,
            t,
            imu: Imu {
                orientation: [1.0, 0.0, 0.0, 0.0],
                accel_g: [0.0, 0.0, 1.0],
                gyro_deg_s: [gyro_deg_s, 0.0, 0.0],
            },
        }
    }

    /// Both armbands' streams over `from..to` s: IMU at 50 Hz, EMG notifications at 100 Hz.
    fn streams(from: f64, to: f64, skip: Option<Armband>) -> Vec<Sample> {
        let mut out = Vec::new();
        let mut k = (from * 100.0).round() as usize;
        while (k as f64) / 100.0 < to {
            let t = k as f64 / 100.0;
            for band in Armband::ALL.into_iter().filter(|b| Some(*b) != skip) {
                out.push(Sample::Emg {
                    band,
                    t,
                    samples: [[(k % 100) as i8; 8], [-((k % 100) as i8); 8]],
                });
                if k.is_multiple_of(2) {
                    out.push(imu(band, t, 10.0));
                }
            }
            k += 1;
        }
        out
    }

    #[test]
    fn publishes_the_frames_that_fall_due_and_starts_a_new_stream_after_a_gap() {
        let (tx, rx) = channel();
        let mut sut = LiveSensorHandler::new(rx, 7, Vec::new());
        for s in streams(0.0, 1.0, None) {
            tx.send(s).unwrap();
        }
        sut.tick(5).unwrap();
        let first = sut.sent();
        assert!((95..=100).contains(&first), "{first} frames of 1 s");
        let sent = sut.output();
        assert!(sent.iter().all(|f| f.stream == 7 && f.t_sensor_ns == 5));
        let gyro = sent[10].values[Armband::UpperArm.gyro().start];
        assert!((gyro - 10f64.to_radians()).abs() < 1e-12, "{gyro}");
        // The upper arm goes quiet for 0.3 s: no frame is made across the gap.
        for s in streams(1.0, 1.3, Some(Armband::UpperArm)) {
            tx.send(s).unwrap();
        }
        sut.tick(6).unwrap();
        let during = sut.output().len() as u64;
        assert!(during <= first + 2, "frames only up to the gap");
        for s in streams(1.3, 2.0, None) {
            tx.send(s).unwrap();
        }
        sut.tick(7).unwrap();
        assert_eq!(sut.stream(), 8, "a new stream after the gap");
        let after: Vec<&SensorFrame> = sut.output().iter().filter(|f| f.stream == 8).collect();
        assert!(after.len() >= 60, "{} frames after the gap", after.len());
        assert_eq!(after[0].seq, 0);
        tx.send(Sample::Lost {
            band: Armband::Forearm,
            why: "disconnected".into(),
        })
        .unwrap();
        assert_eq!(
            sut.tick(8).unwrap(),
            Flow::Stop,
            "a lost armband ends the process"
        );
        assert_eq!(sut.lost(), Some("lost the forearm armband: disconnected"));
    }

    #[test]
    fn what_came_before_serving_began_is_dropped_and_a_closed_link_stops() {
        let (tx, rx) = channel();
        let mut sut = LiveSensorHandler::new(rx, 1, Vec::new());
        for s in streams(0.0, 3.0, None) {
            tx.send(s).unwrap();
        }
        sut.start(0).unwrap();
        sut.tick(1).unwrap();
        assert_eq!(sut.sent(), 0, "no burst of stale frames");
        drop(tx);
        assert_eq!(sut.tick(2).unwrap(), Flow::Stop);
        assert_eq!(sut.lost(), Some("the armbands' link ended"));
    }

    #[test]
    fn the_placement_check_finds_swapped_armbands_and_a_forearm_that_did_not_move() {
        let check = |upper: f64, forearm: f64| {
            let samples: Vec<Sample> = (0..100)
                .flat_map(|k| {
                    let t = k as f64 / 50.0;
                    [
                        imu(Armband::UpperArm, t, upper),
                        imu(Armband::Forearm, t, forearm),
                    ]
                })
                .collect();
            check_placement(&samples)
        };
        assert_eq!(check(5.0, 60.0), Ok(()));
        assert!(check(60.0, 5.0).unwrap_err().contains("swapped"));
        assert!(check(0.5, 1.0).unwrap_err().contains("hardly moved"));
        assert!(check_placement(&[]).is_err());
    }
}
