//! Two Myo armbands over Bluetooth LE, without Myo Connect: the link behind `sensor --source myo`
//! (feature `myo-ble`).
//!
//! [`connect`] scans for the two armbands by name or address, connects to each, asks for raw EMG
//! and IMU data and never to sleep, and subscribes to the four EMG characteristics and the IMU one
//! ([`reachcast_datasets::myo::ble`] holds the protocol; this module only moves its bytes). A
//! thread of its own runs btleplug's async API on a tokio runtime and sends every notification,
//! decoded and stamped on arrival, as a [`Sample`] for [`crate::live::LiveSensorHandler`]; a
//! battery reading each minute; and a [`Sample::Lost`] when an armband disconnects. When the link
//! is [closed](MyoLink::close), it turns the streams off, lets the armbands sleep again and
//! disconnects. Every step of the bring-up has a deadline ([`STEP_TIMEOUT`]).

use std::str::FromStr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use btleplug::api::{
    BDAddr, Central, CentralEvent, Characteristic, Manager as _, Peripheral as _, ScanFilter,
    ValueNotification, WriteType,
};
use btleplug::platform::{Adapter, Manager, Peripheral};
use futures::StreamExt;
use futures::stream::BoxStream;
use reachcast_datasets::myo::ble::{self, Command, Imu, characteristic};
use reachcast_motion::Armband;
use uuid::Uuid;

use crate::live::Sample;

/// How one armband is found: by the name it advertises, or by its address.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Selector {
    /// Its advertised name (set in Myo Connect, or the factory's).
    Name(String),
    /// Its Bluetooth address.
    Address(BDAddr),
}

impl FromStr for Selector {
    type Err = std::convert::Infallible;

    /// An address when the text is one (`aa:bb:cc:dd:ee:ff`), a name otherwise.
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        Ok(BDAddr::from_str_delim(text)
            .map_or_else(|_| Selector::Name(text.into()), Selector::Address))
    }
}

impl core::fmt::Display for Selector {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Selector::Name(name) => write!(f, "named {name:?}"),
            Selector::Address(address) => write!(f, "at {address}"),
        }
    }
}

impl Selector {
    fn matches(&self, address: BDAddr, name: Option<&str>) -> bool {
        match self {
            Selector::Name(wanted) => name == Some(wanted.as_str()),
            Selector::Address(wanted) => *wanted == address,
        }
    }
}

/// Which armbands to connect to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MyoParams {
    /// The upper arm's.
    pub upper: Selector,
    /// The forearm's.
    pub forearm: Selector,
    /// How long to scan for both.
    pub scan: Duration,
}

/// Why the armbands could not be brought up.
#[derive(Debug, thiserror::Error)]
pub enum MyoError {
    /// No Bluetooth stack answered.
    #[error(
        "no Bluetooth: {0} (is bluetoothd running and the system D-Bus reachable, and is the adapter powered on?)"
    )]
    NoBluetooth(String),
    /// The stack has no adapter.
    #[error("no Bluetooth adapter on this machine: plug one in (or `rfkill unblock bluetooth`)")]
    NoAdapter,
    /// An armband did not show up.
    #[error(
        "no armband {selector} for the {band} answered within {seconds} s of scanning: is it charged, awake (move or tap it) and not connected to anything else (quit Myo Connect)?"
    )]
    NotFound {
        /// Its selector.
        selector: Selector,
        /// `upper arm` or `forearm`.
        band: &'static str,
        /// The scan's length.
        seconds: u64,
    },
    /// An armband refused a step of the bring-up.
    #[error("the {band} armband {selector}: {step}: {reason}")]
    Armband {
        /// `upper arm` or `forearm`.
        band: &'static str,
        /// Its selector.
        selector: Selector,
        /// What was being done.
        step: &'static str,
        /// What the stack said.
        reason: String,
    },
    /// Both selectors found the same armband.
    #[error(
        "--upper and --forearm both name the armband at {0}: give each armband its own name (or use addresses)"
    )]
    SameArmband(BDAddr),
    /// The link's thread could not start.
    #[error("starting the Bluetooth thread: {0}")]
    Thread(String),
}

fn band_name(band: Armband) -> &'static str {
    match band {
        Armband::UpperArm => "upper arm",
        Armband::Forearm => "forearm",
    }
}

/// The armband's UUID of a characteristic's short id.
pub fn uuid_of(short: u16) -> Uuid {
    const BASE: u128 = 0xd506_0000_a904_deb9_4748_2c7f_4a12_4842;
    Uuid::from_u128(BASE | (u128::from(short) << 96))
}

fn battery_uuid() -> Uuid {
    Uuid::parse_str(characteristic::BATTERY_LEVEL).expect("a UUID")
}

/// The longest a step of the bring-up (connecting, discovering, a write) may take.
pub const STEP_TIMEOUT: Duration = Duration::from_secs(10);

/// How long [`MyoLink::close`] waits for the armbands to be put back to sleep.
const CLOSE_TIMEOUT: Duration = Duration::from_secs(3);

/// The streaming link: its thread, and the flag that ends it.
#[derive(Debug)]
pub struct MyoLink {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<()>,
}

impl MyoLink {
    /// Ends the streams, lets the armbands sleep again and disconnects, waiting up to 3 s.
    pub fn close(self) {
        self.stop.store(true, Ordering::Relaxed);
        let deadline = Instant::now() + CLOSE_TIMEOUT;
        while !self.thread.is_finished() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

/// Brings both armbands up; their samples then arrive on the receiver until the link is closed
/// or both armbands are gone.
pub fn connect(params: MyoParams) -> Result<(Receiver<Sample>, MyoLink), MyoError> {
    let (ready_tx, ready_rx) = channel();
    let (samples, rx) = channel();
    let stop = Arc::new(AtomicBool::new(false));
    let stopping = Arc::clone(&stop);
    let thread = std::thread::Builder::new()
        .name("myo-ble".into())
        .spawn(move || {
            let runtime = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build();
            match runtime {
                Ok(runtime) => runtime.block_on(run(params, samples, ready_tx, &stopping)),
                Err(e) => {
                    let _ = ready_tx.send(Err(MyoError::Thread(e.to_string())));
                }
            }
        })
        .map_err(|e| MyoError::Thread(e.to_string()))?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok((rx, MyoLink { stop, thread })),
        Ok(Err(e)) => Err(e),
        Err(_) => Err(MyoError::Thread("the Bluetooth thread ended".into())),
    }
}

/// One connected armband.
struct Band {
    band: Armband,
    peripheral: Peripheral,
    command: Characteristic,
    notifications: Option<BoxStream<'static, ValueNotification>>,
}

async fn run(
    params: MyoParams,
    samples: Sender<Sample>,
    ready: Sender<Result<(), MyoError>>,
    stop: &AtomicBool,
) {
    let (adapter, mut bands) = match bring_up(&params).await {
        Ok(up) => up,
        Err(e) => {
            let _ = ready.send(Err(e));
            return;
        }
    };
    let _ = ready.send(Ok(()));
    stream(&adapter, &mut bands, &samples, stop).await;
    for band in &bands {
        for command in [Command::NoStreams, Command::NormalSleep] {
            let _ = band
                .peripheral
                .write(&band.command, &command.bytes(), WriteType::WithResponse)
                .await;
        }
        let _ = band.peripheral.disconnect().await;
    }
}

async fn bring_up(params: &MyoParams) -> Result<(Adapter, Vec<Band>), MyoError> {
    let no_bluetooth = |e: btleplug::Error| MyoError::NoBluetooth(e.to_string());
    let manager = Manager::new().await.map_err(no_bluetooth)?;
    let adapter = manager
        .adapters()
        .await
        .map_err(no_bluetooth)?
        .into_iter()
        .next()
        .ok_or(MyoError::NoAdapter)?;
    adapter
        .start_scan(ScanFilter::default())
        .await
        .map_err(no_bluetooth)?;
    let wanted = [
        (Armband::UpperArm, &params.upper),
        (Armband::Forearm, &params.forearm),
    ];
    let mut found: [Option<Peripheral>; 2] = [None, None];
    let deadline = Instant::now() + params.scan;
    while found.iter().any(Option::is_none) && Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(200)).await;
        for peripheral in adapter.peripherals().await.map_err(no_bluetooth)? {
            let name = peripheral
                .properties()
                .await
                .ok()
                .flatten()
                .and_then(|p| p.local_name);
            for (slot, (_, selector)) in found.iter_mut().zip(wanted) {
                if slot.is_none() && selector.matches(peripheral.address(), name.as_deref()) {
                    *slot = Some(peripheral.clone());
                }
            }
        }
    }
    let _ = adapter.stop_scan().await;
    if let [Some(a), Some(b)] = &found
        && a.address() == b.address()
    {
        return Err(MyoError::SameArmband(a.address()));
    }
    let mut bands = Vec::new();
    for (slot, (band, selector)) in found.into_iter().zip(wanted) {
        let failed = |step: &'static str, reason: String| MyoError::Armband {
            band: band_name(band),
            selector: selector.clone(),
            step,
            reason,
        };
        // A step of the bring-up, within its deadline.
        let step =
            |step: &'static str,
             result: Result<btleplug::Result<()>, tokio::time::error::Elapsed>| {
                match result {
                    Ok(Ok(())) => Ok(()),
                    Ok(Err(e)) => Err(failed(step, e.to_string())),
                    Err(_) => Err(failed(
                        step,
                        format!("no answer within {} s", STEP_TIMEOUT.as_secs()),
                    )),
                }
            };
        let peripheral = slot.ok_or_else(|| MyoError::NotFound {
            selector: selector.clone(),
            band: band_name(band),
            seconds: params.scan.as_secs(),
        })?;
        step(
            "connecting",
            tokio::time::timeout(STEP_TIMEOUT, peripheral.connect()).await,
        )?;
        step(
            "discovering its services",
            tokio::time::timeout(STEP_TIMEOUT, peripheral.discover_services()).await,
        )?;
        let characteristics = peripheral.characteristics();
        let find = |short: u16| {
            let uuid = uuid_of(short);
            characteristics
                .iter()
                .find(|c| c.uuid == uuid)
                .cloned()
                .ok_or_else(|| {
                    failed(
                        "finding its characteristics",
                        format!("{} is not there: is it a Myo?", ble::uuid(short)),
                    )
                })
        };
        let command = find(characteristic::COMMAND)?;
        for setting in [Command::RawStreams, Command::NeverSleep] {
            let bytes = setting.bytes();
            step(
                "setting raw EMG and IMU, never sleep",
                tokio::time::timeout(
                    STEP_TIMEOUT,
                    peripheral.write(&command, &bytes, WriteType::WithResponse),
                )
                .await,
            )?;
        }
        for short in characteristic::EMG.into_iter().chain([characteristic::IMU]) {
            let c = find(short)?;
            step(
                "subscribing to its EMG and IMU",
                tokio::time::timeout(STEP_TIMEOUT, peripheral.subscribe(&c)).await,
            )?;
        }
        let notifications = peripheral
            .notifications()
            .await
            .map_err(|e| failed("listening to its notifications", e.to_string()))?;
        bands.push(Band {
            band,
            peripheral,
            command,
            notifications: Some(notifications),
        });
    }
    Ok((adapter, bands))
}

/// Forwards the armbands' notifications, battery readings and disconnections until the link is
/// closed, the receiver goes away, or both armbands are gone.
async fn stream(
    adapter: &Adapter,
    bands: &mut [Band],
    samples: &Sender<Sample>,
    stop: &AtomicBool,
) {
    let start = Instant::now();
    let emg: Vec<Uuid> = characteristic::EMG.iter().map(|&s| uuid_of(s)).collect();
    let imu = uuid_of(characteristic::IMU);
    let mut notifications = futures::stream::SelectAll::new();
    for band in bands.iter_mut() {
        if let Some(stream) = band.notifications.take() {
            let which = band.band;
            notifications.push(stream.map(move |n| (which, n)).boxed());
        }
    }
    let mut events = match adapter.events().await {
        Ok(events) => events,
        Err(_) => futures::stream::empty().boxed(),
    };
    let mut battery = tokio::time::interval(Duration::from_secs(60));
    let mut stopping = tokio::time::interval(Duration::from_millis(100));
    let mut connected = [true; 2];
    loop {
        let sample = tokio::select! {
            next = notifications.next() => match next {
                Some((band, n)) => {
                    let t = start.elapsed().as_secs_f64();
                    if n.uuid == imu {
                        Imu::decode(&n.value).ok().map(|imu| Sample::Imu { band, t, imu })
                    } else if emg.contains(&n.uuid) {
                        ble::emg(&n.value).ok().map(|samples| Sample::Emg { band, t, samples })
                    } else {
                        None
                    }
                }
                None => return,
            },
            event = events.next() => match event {
                Some(CentralEvent::DeviceDisconnected(id)) => bands
                    .iter()
                    .find(|b| b.peripheral.id() == id && connected[b.band.index()])
                    .map(|b| {
                        connected[b.band.index()] = false;
                        Sample::Lost { band: b.band, why: "disconnected".into() }
                    }),
                _ => None,
            },
            _ = battery.tick() => {
                for band in bands.iter() {
                    if let Some(level) = band.peripheral.characteristics().iter().find(|c| c.uuid == battery_uuid())
                        && let Ok(bytes) = band.peripheral.read(level).await
                        && let Ok(Some(percent)) = ble::battery_percent(&bytes)
                        && samples.send(Sample::Battery { band: band.band, percent }).is_err()
                    {
                        return;
                    }
                }
                None
            }
            _ = stopping.tick() => {
                if stop.load(Ordering::Relaxed) {
                    return;
                }
                None
            }
        };
        if let Some(sample) = sample
            && samples.send(sample).is_err()
        {
            return;
        }
        if connected == [false; 2] {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn characteristic_uuids_are_the_protocols_and_selectors_tell_addresses_from_names() {
        for short in [
            characteristic::COMMAND,
            characteristic::IMU,
            characteristic::EMG[3],
        ] {
            assert_eq!(uuid_of(short).to_string(), ble::uuid(short));
        }
        assert_eq!(
            "aa:bb:cc:dd:ee:0f".parse::<Selector>().unwrap(),
            Selector::Address(BDAddr::from([0xaa, 0xbb, 0xcc, 0xdd, 0xee, 0x0f]))
        );
        assert_eq!(
            "Myo upper".parse::<Selector>().unwrap(),
            Selector::Name("Myo upper".into())
        );
    }
}
