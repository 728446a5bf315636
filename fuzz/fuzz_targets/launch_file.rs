//! The launch-file parser (`subscribers::launch::LaunchConfig::parse`, then `check`): no input
//! panics them, and a launch file that parses writes out and parses back as itself.
#![no_main]

use libfuzzer_sys::fuzz_target;
use reachcast_subscribers::launch::LaunchConfig;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(config) = LaunchConfig::parse(text, "fuzz.toml") else {
        return;
    };
    let _ = config.check();
    let again = LaunchConfig::parse(&config.to_toml(), "rewritten.toml")
        .expect("a launch file that parses writes one that parses");
    assert_eq!(again, config);
});
