//! The model-file loader (`motion::model::Model::from_json`): no input panics it, a model it
//! accepts reloads from its own JSON as an equal model, and runs frames through the online stages
//! without panicking (what the predictor and fsm processes do with it).
#![no_main]

use libfuzzer_sys::fuzz_target;
use reachcast_motion::CHANNELS;
use reachcast_motion::model::Model;
use reachcast_motion::online::{OnlineChain, Stamp};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(model) = Model::from_json(text) else {
        return;
    };
    let again = Model::from_json(&model.to_json()).expect("a model that loads reloads");
    assert_eq!(again, model);
    // A rest, then a movement: through the intention filter, the HMM, the GMMs and the FSM.
    let mut chain = OnlineChain::new(&model);
    for seq in 0..30 {
        let value = if seq < 10 { 0.0 } else { 1.0 };
        let _ = chain.step(Stamp { stream: 0, seq }, &[value; CHANNELS]);
    }
});
