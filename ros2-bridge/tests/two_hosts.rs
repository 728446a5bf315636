//! A cell on two hosts, on one machine: two network namespaces joined by a veth pair stand for the
//! sensor PC and the robot PC, each with an iceoryx2 isolation of its own, so the frames can cross
//! only on ROS 2. The launch files of `config/two-hosts/` run under the supervisor, their processes
//! inside their host's namespace. The session's commands are those of the one-host pipeline; with
//! the link cut mid-session and put back, no command comes from evidence across the cut, and the
//! chain decides again after it. Needs root (network namespaces) and skips with a message without.

use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use reachcast_motion::fsm::Action;
use reachcast_motion::online::DECISION_TIMEOUT;
use reachcast_shared_types::isolation::Isolation;
use reachcast_shared_types::transport::now_ns;
use reachcast_subscribers::launch::LaunchConfig;
use reachcast_subscribers::pipeline::{self, Faults, Observation, Sent, Until, session_launch};
use reachcast_subscribers::supervisor::Supervisor;
use reachcast_tests::SIM_SESSION;

fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("ip {}: {e}", args.join(" ")))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// Two namespaces, `<tag>a` and `<tag>b`, joined by a veth pair with an address at each end;
/// removed (with the pair) when dropped.
struct Hosts {
    names: [String; 2],
}

impl Hosts {
    /// The two hosts, or `None` with a message when this process may not make them.
    fn new(tag: &str) -> Option<Self> {
        // /proc/self belongs to the process's effective user.
        let root = std::fs::metadata("/proc/self").is_ok_and(|m| m.uid() == 0);
        if !root {
            eprintln!("skipped: network namespaces need root");
            return None;
        }
        let hosts = Self {
            names: [format!("{tag}a"), format!("{tag}b")],
        };
        let [a, b] = &hosts.names;
        let made = (|| {
            ip(&["netns", "add", a])?;
            ip(&["netns", "add", b])?;
            ip(&["link", "add", a, "type", "veth", "peer", "name", b])?;
            for (i, ns) in hosts.names.iter().enumerate() {
                ip(&["link", "set", ns, "netns", ns])?;
                let address = format!("10.77.0.{}/30", i + 1);
                ip(&["-n", ns, "addr", "add", &address, "dev", ns])?;
                ip(&["-n", ns, "link", "set", ns, "up"])?;
                ip(&["-n", ns, "link", "set", "lo", "up"])?;
            }
            Ok::<(), String>(())
        })();
        match made {
            Ok(()) => Some(hosts),
            Err(e) => {
                eprintln!("skipped: the two hosts could not be made: {e}");
                None
            }
        }
    }

    /// Takes the sensor PC's end of the link down or up.
    fn link(&self, up: bool) {
        let a = &self.names[0];
        ip(&["-n", a, "link", "set", a, if up { "up" } else { "down" }]).unwrap();
    }

    /// Runs every process of `config` inside host `host` (0 or 1), its bridges on `domain`.
    fn inside(&self, host: usize, config: &mut LaunchConfig, domain: u16) {
        let ip = ["/usr/sbin/ip", "/sbin/ip", "/usr/bin/ip", "/bin/ip"]
            .into_iter()
            .map(PathBuf::from)
            .find(|p| p.is_file())
            .expect("ip is installed");
        let programs: Vec<PathBuf> = config.process.iter().map(|p| config.program(p)).collect();
        for (p, program) in config.process.iter_mut().zip(programs) {
            let mut args = vec![
                "netns".to_string(),
                "exec".into(),
                self.names[host].clone(),
                program.display().to_string(),
            ];
            args.append(&mut p.args);
            if program.ends_with("ros2-bridge") {
                args.extend(["--domain".into(), domain.to_string()]);
            }
            p.args = args;
            p.program = Some(ip.clone());
        }
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for ns in &self.names {
            let _ = ip(&["netns", "del", ns]);
        }
        // A pair made but not yet moved into the namespaces.
        let _ = ip(&["link", "del", &self.names[0]]);
    }
}

/// A folder removed when dropped, also when the test fails.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn launch_file(name: &str, model: &Path, isolation: &str) -> LaunchConfig {
    let file = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../config/two-hosts")
        .join(name);
    let mut config = LaunchConfig::load(&file).unwrap();
    config.check().unwrap();
    config.set_var("model", model.display().to_string());
    config.isolation = Some(Isolation::private(isolation));
    config
}

fn actions(observation: &Observation) -> Vec<Action> {
    observation
        .commands
        .iter()
        .map(|c| Action::try_from(c).unwrap())
        .collect()
}

/// When the link was down, CLOCK_MONOTONIC ns (one clock for every namespace of a machine).
#[derive(Debug, Clone, Copy)]
struct Cut {
    down_ns: u64,
    up_ns: u64,
}

/// Runs the session across the two hosts, cutting the link `cut` into it for `for_` if asked; what
/// the robot PC's processes published, and when the link was down.
fn across(
    hosts: &Hosts,
    model: &Path,
    domain: u16,
    cut: Option<(Duration, Duration)>,
) -> (Observation, Option<Cut>) {
    let tag = &hosts.names[0];
    let mut sensor_pc = launch_file("sensor-pc.toml", model, &format!("{tag}-sensor"));
    let sensor = sensor_pc.process_mut("sensor").unwrap();
    sensor.args = ["--model", "{model}"]
        .into_iter()
        .chain(SIM_SESSION)
        .map(String::from)
        .collect();
    sensor.restart = false;
    sensor.finish = true;
    hosts.inside(0, &mut sensor_pc, domain);
    let mut robot_pc = launch_file("robot-pc.toml", model, &format!("{tag}-robot"));
    hosts.inside(1, &mut robot_pc, domain);

    // The session is 23 s; the robot PC watches from before the sensor PC starts until after.
    let watched = Duration::from_secs(36);
    std::thread::scope(|scope| {
        let robot = scope.spawn(|| pipeline::run(&robot_pc, Until::Elapsed(watched), |_| {}));
        // The robot PC's bridge is up, and has announced itself, before the first frame.
        std::thread::sleep(Duration::from_secs(2));
        let claim = sensor_pc.isolation().claim().unwrap();
        let mut supervisor = Supervisor::start(&sensor_pc, &claim, &mut |_| {}).unwrap();
        let started = Instant::now();
        let mut link = cut.map(|(at, _)| (at, None));
        let mut when = None;
        while !supervisor.finished() && started.elapsed() < Duration::from_secs(32) {
            supervisor.poll(&mut |_| {}).unwrap();
            match (link, cut) {
                (Some((at, None)), _) if started.elapsed() >= at => {
                    hosts.link(false);
                    link = Some((at, Some(now_ns())));
                }
                (Some((at, Some(down_ns))), Some((_, length)))
                    if started.elapsed() >= at + length =>
                {
                    hosts.link(true);
                    when = Some(Cut {
                        down_ns,
                        up_ns: now_ns(),
                    });
                    link = None;
                }
                _ => {}
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        assert!(supervisor.finished(), "the sensor PC's session never ended");
        supervisor.stop();
        claim.release().unwrap();
        (robot.join().unwrap().unwrap(), when)
    })
}

#[test]
fn two_hosts_give_the_one_host_commands_and_a_cut_link_gives_no_stale_command() {
    let tag = format!("rc{}", std::process::id() % 100_000);
    let Some(whole_hosts) = Hosts::new(&format!("{tag}w")) else {
        return;
    };
    let Some(cut_hosts) = Hosts::new(&format!("{tag}c")) else {
        return;
    };
    reachcast_tests::process_binaries();
    let dir =
        Scratch(std::env::temp_dir().join(format!("reachcast-two-hosts-{}", std::process::id())));
    let model = reachcast_tests::saved_model(&dir.0, 4, 3);
    let domain = 40 + (std::process::id() % 50) as u16;

    // Three runs at once, each a cell of its own: the session on one host, its frames in
    // lock-step through the same stages (what the session gives); on two hosts; and on two hosts
    // with the link down for 1.5 s, 11 s in — in the middle of the second trial's movements.
    let (reference, (whole, _), (cut, when)) = std::thread::scope(|scope| {
        let reference = scope.spawn(|| {
            let one_host = session_launch(
                &model,
                SIM_SESSION.map(String::from).to_vec(),
                true,
                &Isolation::private("one-host"),
            )
            .unwrap();
            let timeout = Duration::from_secs(60);
            pipeline::run(&one_host, Until::Finished { timeout }, |_| {}).unwrap()
        });
        let whole = scope.spawn(|| across(&whole_hosts, &model, domain, None));
        let cut = across(
            &cut_hosts,
            &model,
            domain + 1,
            Some((Duration::from_secs(11), Duration::from_millis(1500))),
        );
        (reference.join().unwrap(), whole.join().unwrap(), cut)
    });

    let expected = actions(&reference);
    assert!(expected.len() >= 6, "{expected:?}");
    let faults = Faults::of(&whole, Sent::AsSeen);
    assert_eq!(actions(&whole), expected, "{faults:?}");
    assert!(faults.clean, "{faults:?}");

    let when = when.expect("the link was cut and put back");
    let faults = Faults::of(&cut, Sent::AsSeen);
    assert_eq!(faults.stale_commands, 0, "{faults:?}");
    assert!(faults.exits.is_empty(), "{faults:?}");
    // Nothing is decided while no frame comes (the FSM's silence is DECISION_TIMEOUT).
    let quiet_from = when.down_ns + DECISION_TIMEOUT.as_nanos() as u64;
    let during: Vec<_> = cut
        .commands
        .iter()
        .filter(|c| c.t_sent_ns > quiet_from && c.t_sent_ns < when.up_ns)
        .collect();
    assert!(
        during.is_empty(),
        "commands while the link was down: {during:?}"
    );
    // The frames after the cut are of streams of their own, and the chain decides again in them.
    let streams = |from: u64, to: u64| -> std::collections::BTreeSet<u64> {
        cut.statuses
            .iter()
            .filter(|s| (from..to).contains(&s.t_sent_ns))
            .map(|s| s.stream)
            .collect()
    };
    let (before, after) = (streams(0, when.down_ns), streams(when.up_ns, u64::MAX));
    assert!(
        !after.is_empty() && before.is_disjoint(&after),
        "{before:?} {after:?}"
    );
    let targets_after = cut
        .commands
        .iter()
        .filter(|c| after.contains(&c.stream) && c.t_sent_ns > when.up_ns)
        .filter(|c| matches!(Action::try_from(*c), Ok(Action::GoTo { .. })))
        .count();
    assert!(targets_after >= 1, "no target commanded after the cut");
    eprintln!(
        "two hosts: {} commands as on one host; cut: {} commands, {} of them targets after it",
        expected.len(),
        cut.commands.len(),
        targets_after
    );
}
