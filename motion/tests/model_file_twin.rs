//! The twin of the `model_file` fuzz target, run by `cargo test`: structured edits of a trained
//! model file (cut, flipped or inserted bytes; any value, array or object of the JSON replaced by
//! a hostile value or shape; array elements repeated or dropped; keys dropped) are either refused
//! by `Model::from_json` or give a model that reloads as itself and runs frames through the online
//! stages without panicking. The seed is the fuzz target's, a 4-class model that `reachcast train`
//! wrote for a simulated subject.

#[path = "../../fuzz/twins/edits.rs"]
mod edits;

use edits::{HOSTILE_VALUES, apply, edits};
use proptest::prelude::*;
use proptest::sample::{Index, select};
use reachcast_motion::CHANNELS;
use reachcast_motion::model::Model;
use reachcast_motion::online::{OnlineChain, Stamp};
use serde_json::Value;

const SEED: &str = include_str!("../../fuzz/corpus/model_file/trained-4-classes.json");

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 1024,
        ..ProptestConfig::default()
    }
}

/// What a model that loads must do: reload from its own JSON as itself, and run a rest then a
/// movement through the predictor and the decision FSM.
fn loads_and_runs(text: &str) -> Result<(), TestCaseError> {
    let Ok(model) = Model::from_json(text) else {
        return Ok(());
    };
    let again = Model::from_json(&model.to_json());
    prop_assert!(again.as_ref().is_ok_and(|m| *m == model), "{again:?}");
    let mut chain = OnlineChain::new(&model);
    for seq in 0..30 {
        let value = if seq < 10 { 0.0 } else { 1.0 };
        let stamp = Stamp { stream: 0, seq };
        let _ = chain.step(stamp, &[value; CHANNELS]);
    }
    Ok(())
}

/// JSON pointers to every value of `value`, itself included.
fn pointers(value: &Value, at: String, out: &mut Vec<String>) {
    match value {
        Value::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                pointers(item, format!("{at}/{i}"), out);
            }
        }
        Value::Object(map) => {
            for (key, item) in map {
                pointers(item, format!("{at}/{key}"), out);
            }
        }
        _ => {}
    }
    out.push(at);
}

/// One structural edit of the model's JSON.
#[derive(Debug, Clone)]
enum JsonEdit {
    /// Replace a value by a hostile one: raw JSON text where it is JSON, else a string.
    Replace(Index, &'static str),
    /// Replace a value by another shape.
    Reshape(Index, Value),
    /// Repeat an element of an array.
    Repeat(Index, Index),
    /// Drop an element of an array, or a key of an object.
    Drop(Index, Index),
}

fn json_edit() -> impl Strategy<Value = JsonEdit> {
    let shape = select(vec![
        Value::Null,
        serde_json::json!([]),
        serde_json::json!({}),
        serde_json::json!(true),
    ]);
    prop_oneof![
        (any::<Index>(), select(&HOSTILE_VALUES[..])).prop_map(|(at, v)| JsonEdit::Replace(at, v)),
        (any::<Index>(), shape).prop_map(|(at, v)| JsonEdit::Reshape(at, v)),
        (any::<Index>(), any::<Index>()).prop_map(|(at, i)| JsonEdit::Repeat(at, i)),
        (any::<Index>(), any::<Index>()).prop_map(|(at, i)| JsonEdit::Drop(at, i)),
    ]
}

/// The seed's JSON text with `edit` applied.
fn edited(edit: &JsonEdit) -> String {
    let mut value: Value = serde_json::from_str(SEED).unwrap();
    let mut all = Vec::new();
    pointers(&value, String::new(), &mut all);
    const MARK: &str = "\u{1}hostile\u{1}";
    let mut raw = None;
    match edit {
        JsonEdit::Replace(at, text) => {
            *value.pointer_mut(&all[at.index(all.len())]).unwrap() = MARK.into();
            raw = Some(match serde_json::from_str::<Value>(text) {
                Ok(_) => text.to_string(),
                Err(_) => Value::from(*text).to_string(),
            });
        }
        JsonEdit::Reshape(at, shape) => {
            *value.pointer_mut(&all[at.index(all.len())]).unwrap() = shape.clone();
        }
        JsonEdit::Repeat(at, i) | JsonEdit::Drop(at, i) => {
            let repeat = matches!(edit, JsonEdit::Repeat(..));
            match value.pointer_mut(&all[at.index(all.len())]).unwrap() {
                Value::Array(items) if !items.is_empty() => {
                    let i = i.index(items.len());
                    if repeat {
                        items.insert(i, items[i].clone());
                    } else {
                        items.remove(i);
                    }
                }
                Value::Object(map) if !map.is_empty() && !repeat => {
                    let key = map.keys().nth(i.index(map.len())).unwrap().clone();
                    map.remove(&key);
                }
                _ => {}
            }
        }
    }
    let text = value.to_string();
    match raw {
        Some(raw) => text.replace(&Value::from(MARK).to_string(), &raw),
        None => text,
    }
}

#[test]
fn the_seed_model_loads_and_runs() {
    let model = Model::from_json(SEED).unwrap();
    assert_eq!(model.classes, ["N", "E", "S", "W"]);
    loads_and_runs(SEED).unwrap();
}

#[test]
fn renamed_classes_keep_a_model_valid() {
    let mut value: Value = serde_json::from_str(SEED).unwrap();
    value["classes"] = serde_json::json!(["up", "right", "down", "left"]);
    let model = Model::from_json(&value.to_string()).unwrap();
    assert_eq!(model.classes[3], "left");
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn an_edited_model_file_is_refused_or_loads_and_runs(edits in edits()) {
        let text = apply(SEED.as_bytes(), &edits);
        if let Ok(text) = std::str::from_utf8(&text) {
            loads_and_runs(text)?;
        }
    }

    #[test]
    fn a_model_with_any_part_replaced_repeated_or_dropped_is_refused_or_loads_and_runs(
        edit in json_edit(),
    ) {
        loads_and_runs(&edited(&edit))?;
    }
}
