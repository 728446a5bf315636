//! The fake controller: its RTDE stream read through this crate's codec, its dashboard, and both
//! held to a third-party client, ur-rtde 1.6.5 (when `.ci/run` has installed it: the variable
//! `REACHCAST_UR_RTDE_PYTHON` names its interpreter).

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{IpAddr, TcpStream};
use std::time::Duration;

use reachcast_ur::cell::Ports;
use reachcast_ur::dashboard;
use reachcast_ur::fake::robot::Robot;
use reachcast_ur::fake::{Fake, Series};
use reachcast_ur::kinematics::{Joints, forward};
use reachcast_ur::modes::{robot_mode, safety_mode};
use reachcast_ur::rtde::{
    ControllerVersion, Recipe, Reply, Request, Setup, Slot, Value, VariableType, split,
};

const Q: Joints = [0.1, -1.2, 1.3, -1.4, -1.5, 0.6];

/// A fake on `host` with ports the system picks, so tests never collide.
fn fake(host: &str, series: Series) -> Fake {
    let ports = Ports {
        rtde: 0,
        secondary: 0,
        dashboard: 0,
    };
    Fake::start(host.parse().unwrap(), ports, series, Robot::at(Q)).unwrap()
}

/// An RTDE client over this crate's codec.
struct Client {
    stream: TcpStream,
    inbox: Vec<u8>,
}

impl Client {
    fn connect(fake: &Fake) -> Self {
        let stream = TcpStream::connect(fake.addresses[0]).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(2)))
            .unwrap();
        Self {
            stream,
            inbox: Vec::new(),
        }
    }

    fn send(&mut self, request: Request) {
        self.stream.write_all(&request.encode().unwrap()).unwrap();
    }

    fn reply(&mut self) -> Reply {
        loop {
            if let Some(package) = split(&self.inbox).unwrap() {
                let len = package.len;
                let reply = Reply::decode(package).unwrap();
                self.inbox.drain(..len);
                return reply;
            }
            let mut chunk = [0u8; 4096];
            let n = self.stream.read(&mut chunk).expect("a reply within 2 s");
            assert!(n > 0, "the fake hung up");
            self.inbox.extend_from_slice(&chunk[..n]);
        }
    }

    fn ask(&mut self, request: Request) -> Reply {
        self.send(request);
        self.reply()
    }
}

fn names(list: &[&str]) -> Vec<String> {
    list.iter().map(|n| n.to_string()).collect()
}

#[test]
fn the_rtde_stream_reads_back_the_robot_and_follows_its_faults() {
    let fake = fake("127.0.0.1", Series::Cb3);
    fake.with_robot(|r| r.int_registers[24] = 4242);
    let mut client = Client::connect(&fake);
    assert_eq!(
        client.ask(Request::ProtocolVersion(2)),
        Reply::ProtocolVersion { accepted: true }
    );
    assert_eq!(
        client.ask(Request::ControllerVersion),
        Reply::ControllerVersion(Series::Cb3.version())
    );
    // What the driver asks for.
    let outputs = reachcast_ur::driver::outputs(24);
    let Reply::SetupOutputs(setup) = client.ask(Request::SetupOutputs {
        frequency: 125.0,
        names: outputs,
    }) else {
        panic!("no output setup")
    };
    let recipe = Recipe::from_setup(&setup).unwrap();
    assert_eq!(recipe.id, 1);
    assert_eq!(recipe.types[1], VariableType::Vector6d);
    assert_eq!(client.ask(Request::Start), Reply::Start { accepted: true });

    let mut timestamps = Vec::new();
    for k in 0..40 {
        if k == 20 {
            fake.with_robot(|r| r.safety_mode = safety_mode::PROTECTIVE_STOP);
        }
        let Reply::Data(data) = client.reply() else {
            panic!("not data")
        };
        let values = recipe.read(&data).unwrap();
        let Value::Double(t) = values[0] else {
            panic!("{values:?}")
        };
        timestamps.push(t);
        assert_eq!(values[1], Value::Vector6d(Q));
        assert_eq!(values[2], Value::Vector6d(forward(&Q).to_array()));
        assert_eq!(values[4], Value::Int32(robot_mode::RUNNING));
        assert_eq!(values[6], Value::Int32(4242));
        if k < 20 {
            assert_eq!(values[5], Value::Int32(safety_mode::NORMAL));
        }
    }
    assert!(
        client_sees_protective_stop(&mut client, &recipe),
        "the protective stop never reached the stream"
    );
    // 125 Hz: 8 ms apart by the controller's clock (the median, so one late package cannot fail it).
    let mut gaps: Vec<f64> = timestamps.windows(2).map(|w| w[1] - w[0]).collect();
    gaps.sort_by(f64::total_cmp);
    let median = gaps[gaps.len() / 2];
    assert!((0.006..0.012).contains(&median), "median gap {median} s");
    assert!(matches!(
        client.ask(Request::Pause),
        Reply::Pause { accepted: true } | Reply::Data(_)
    ));
}

/// Whether a protective stop shows in the next data packages.
fn client_sees_protective_stop(client: &mut Client, recipe: &Recipe) -> bool {
    (0..10).any(|_| match client.reply() {
        Reply::Data(data) => {
            recipe.read(&data).unwrap()[5] == Value::Int32(safety_mode::PROTECTIVE_STOP)
        }
        _ => false,
    })
}

#[test]
fn what_the_fake_does_not_have_is_refused_as_a_controller_would() {
    let fake = fake("127.0.0.1", Series::E);
    let mut client = Client::connect(&fake);
    assert_eq!(
        client.ask(Request::ControllerVersion),
        Reply::ControllerVersion(ControllerVersion {
            major: 5,
            minor: 11,
            bugfix: 6,
            build: 1_097_032
        })
    );
    assert_eq!(
        client.ask(Request::ProtocolVersion(1)),
        Reply::ProtocolVersion { accepted: false }
    );
    assert_eq!(
        client.ask(Request::SetupOutputs {
            frequency: 500.0,
            names: names(&["actual_q", "warp_drive"]),
        }),
        Reply::SetupOutputs(Setup {
            recipe: 0,
            slots: vec![Slot::Type(VariableType::Vector6d), Slot::NotFound]
        })
    );
    assert!(matches!(
        client.ask(Request::SetupOutputs {
            frequency: 501.0,
            names: names(&["actual_q"]),
        }),
        Reply::Text(_)
    ));
    assert_eq!(client.ask(Request::Start), Reply::Start { accepted: false });
    assert_eq!(
        client.ask(Request::SetupInputs {
            names: names(&["input_int_register_24"]),
        }),
        Reply::SetupInputs(Setup {
            recipe: 0,
            slots: vec![Slot::NotFound]
        })
    );
    // Garbage ends the connection; the fake serves the next client.
    client.stream.write_all(&[0, 1, 2, 3]).unwrap();
    let mut rest = Vec::new();
    let _ = client.stream.read_to_end(&mut rest);
    let mut next = Client::connect(&fake);
    assert_eq!(
        next.ask(Request::ProtocolVersion(2)),
        Reply::ProtocolVersion { accepted: true }
    );
}

#[test]
fn the_dashboard_answers_and_changes_the_robot() {
    let fake = fake("127.0.0.1", Series::Cb3);
    let stream = TcpStream::connect(fake.addresses[2]).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(2)))
        .unwrap();
    let mut writer = stream.try_clone().unwrap();
    let mut reader = BufReader::new(stream);
    let mut greeting = String::new();
    reader.read_line(&mut greeting).unwrap();
    assert_eq!(greeting.trim_end(), dashboard::GREETING);
    let mut ask = |command: &str| {
        writeln!(writer, "{command}").unwrap();
        let mut line = String::new();
        reader.read_line(&mut line).unwrap();
        line.trim_end().to_owned()
    };
    assert_eq!(ask("robotmode"), "Robotmode: RUNNING");
    assert_eq!(ask("power off"), "Powering off");
    assert_eq!(ask("robotmode"), "Robotmode: POWER_OFF");
    assert_eq!(fake.with_robot(|r| r.robot_mode), robot_mode::POWER_OFF);
    assert_eq!(ask("power on"), "Powering on");
    assert_eq!(ask("brake release"), "Brake releasing");
    assert_eq!(ask("robotmode"), "Robotmode: RUNNING");
    assert_eq!(ask("safetystatus"), "Safetystatus: NORMAL");
    assert_eq!(ask("is in remote control"), "true");
    assert_eq!(ask("warp"), "could not understand: 'warp'");
    assert_eq!(ask("quit"), "Disconnected");
}

#[test]
fn ur_rtde_reads_what_the_fake_sent() {
    let Some(python) = std::env::var_os("REACHCAST_UR_RTDE_PYTHON") else {
        eprintln!(
            "skipped: REACHCAST_UR_RTDE_PYTHON names no interpreter with ur-rtde 1.6.5 (.ci/run installs one)"
        );
        return;
    };
    // ur-rtde always dials 30004 and 29999: this test has a loopback address of its own.
    let host = "127.0.0.113";
    let fake = Fake::start(
        host.parse::<IpAddr>().unwrap(),
        Ports::default(),
        Series::Cb3,
        Robot::at(Q),
    )
    .unwrap();
    fake.with_robot(|r| r.int_registers[12] = -77);
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/ur_rtde_client.py");
    let out = std::process::Command::new(python)
        .args([script, host, "12"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let read: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let floats = |v: &serde_json::Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    for list in ["default", "custom"] {
        assert_eq!(floats(&read[list]["q"]), Q, "{list}");
        assert_eq!(read[list]["safety_mode"], safety_mode::NORMAL, "{list}");
    }
    let default = &read["default"];
    assert_eq!(floats(&default["tcp"]), forward(&Q).to_array());
    assert_eq!(default["robot_mode"], robot_mode::RUNNING);
    assert_eq!(default["runtime_state"], 1);
    assert!(default["timestamp"].as_f64().unwrap() > 0.0);
    assert_eq!(read["custom"]["register"], -77);
    let dashboard = &read["dashboard"];
    assert_eq!(dashboard["robotmode"], "Robotmode: RUNNING");
    assert_eq!(dashboard["safetystatus"], "Safetystatus: NORMAL");
    assert_eq!(dashboard["remote"], true);
    assert_eq!(dashboard["program"], "STOPPED <unnamed>");
}
