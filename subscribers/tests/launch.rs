//! The launch file says what the processes do: each process's topics in `config/pipeline.toml`
//! are the ones its handler publishes and subscribes to.

use reachcast_publishers::SensorHandler;
use reachcast_shared_types::messages::{
    FsmStatus, Prediction, RobotCommand, RobotStatus, SensorFrame,
};
use reachcast_shared_types::serve::Ports;
use reachcast_subscribers::handlers::{FsmHandler, PredictorHandler, RobotDriverHandler};
use reachcast_subscribers::launch::LaunchConfig;

fn ports<P: Ports>() -> (Vec<String>, Vec<String>) {
    let names = |topics: &[&str]| {
        let mut v: Vec<String> = topics.iter().map(|t| t.to_string()).collect();
        v.sort();
        v
    };
    (names(P::PUBLISHES), names(P::SUBSCRIBES))
}

#[test]
fn every_process_of_the_launch_file_declares_its_handlers_topics() {
    let pipeline = LaunchConfig::pipeline();
    let declared = |name: &str| {
        let p = pipeline.process.iter().find(|p| p.name == name).unwrap();
        let mut publishes = p.publishes.clone();
        let mut subscribes = p.subscribes.clone();
        publishes.sort();
        subscribes.sort();
        (publishes, subscribes)
    };
    assert_eq!(
        declared("sensor"),
        ports::<SensorHandler<'static, Vec<SensorFrame>>>()
    );
    assert_eq!(
        declared("predictor"),
        ports::<PredictorHandler<Vec<Prediction>>>()
    );
    assert_eq!(
        declared("fsm"),
        ports::<FsmHandler<Vec<FsmStatus>, Vec<RobotCommand>>>()
    );
    assert_eq!(
        declared("robot-driver"),
        ports::<RobotDriverHandler<Vec<RobotStatus>>>()
    );
    assert_eq!(pipeline.process.len(), 4);
}
