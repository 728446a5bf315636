//! The twin of the `launch_file` fuzz target, run by `cargo test`: structured edits of
//! `config/pipeline.toml` (cut, flipped or inserted bytes, repeated or dropped lines and keys, any
//! value replaced by a hostile value or shape, processes repeated or dropped) never panic
//! `LaunchConfig::parse` and `check`, and a launch file that parses writes out and parses back as
//! itself. Edits that keep the file valid keep it a whole graph.

#[path = "../../fuzz/twins/edits.rs"]
mod edits;

use edits::{HOSTILE_VALUES, apply, edits};
use proptest::prelude::*;
use proptest::sample::{Index, select};
use reachcast_subscribers::launch::{LaunchConfig, LaunchError, PIPELINE};
use toml::{Table, Value};

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 256,
        ..ProptestConfig::default()
    }
}

/// Parses and checks `text`; a launch that parses must also write a file that parses as itself.
fn parse_and_check(text: &str) -> Result<Option<Result<(), LaunchError>>, TestCaseError> {
    let Ok(launch) = LaunchConfig::parse(text, "twin.toml") else {
        return Ok(None);
    };
    let again = LaunchConfig::parse(&launch.to_toml(), "rewritten.toml");
    prop_assert!(again.as_ref().is_ok_and(|l| *l == launch), "{again:?}");
    Ok(Some(launch.check()))
}

/// A hostile value as TOML: the value `text` spells where it is one (`nan`, `inf`, `-1`,
/// `1e308`, …), else the string.
fn toml_value(text: &str) -> Value {
    format!("v = {text}")
        .parse::<Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| text.into())
}

/// Every value of the launch's TOML tree, as paths of keys and array indices.
fn paths(value: &Value, at: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match value {
        Value::Table(table) => {
            for (key, item) in table {
                at.push(key.clone());
                paths(item, at, out);
                at.pop();
            }
        }
        Value::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                at.push(i.to_string());
                paths(item, at, out);
                at.pop();
            }
        }
        _ => {}
    }
    out.push(at.clone());
}

fn at_path<'a>(value: &'a mut Value, path: &[String]) -> &'a mut Value {
    path.iter().fold(value, |v, step| match v {
        Value::Table(table) => table.get_mut(step).unwrap(),
        Value::Array(items) => &mut items[step.parse::<usize>().unwrap()],
        _ => unreachable!("paths only step into tables and arrays"),
    })
}

/// The pipeline with the value at the `at`-th path replaced by `replacement`.
fn replaced(at: Index, replacement: Value) -> String {
    let mut root = Value::Table(PIPELINE.parse::<Table>().unwrap());
    let mut all = Vec::new();
    paths(&root, &mut Vec::new(), &mut all);
    // The root itself is the last path; a launch file's root stays a table.
    let path = &all[at.index(all.len() - 1)];
    *at_path(&mut root, path) = replacement;
    toml::to_string(&root).unwrap()
}

#[test]
fn the_pipeline_parses_and_is_a_whole_graph() {
    assert!(matches!(parse_and_check(PIPELINE), Ok(Some(Ok(())))));
}

#[test]
fn a_repeated_process_is_refused_by_name() {
    let pipeline = LaunchConfig::pipeline();
    for i in 0..pipeline.process.len() {
        let mut launch = pipeline.clone();
        launch.process.insert(i, launch.process[i].clone());
        let text = launch.to_toml();
        let error = LaunchConfig::parse(&text, "twin.toml")
            .unwrap()
            .check()
            .unwrap_err();
        assert!(
            matches!(&error, LaunchError::DuplicateProcess(name) if *name == pipeline.process[i].name),
            "{error}"
        );
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn an_edited_launch_file_is_refused_or_parsed_without_panic(edits in edits()) {
        if let Ok(text) = String::from_utf8(apply(PIPELINE.as_bytes(), &edits)) {
            parse_and_check(&text)?;
        }
    }

    #[test]
    fn a_launch_file_with_any_value_hostile_is_refused_or_parsed_without_panic(
        at in any::<Index>(),
        value in select(&HOSTILE_VALUES[..]),
    ) {
        parse_and_check(&replaced(at, toml_value(value)))?;
        for shape in [Value::Array(Vec::new()), Value::Table(Table::new()), Value::Boolean(false)] {
            parse_and_check(&replaced(at, shape))?;
        }
    }

    #[test]
    fn any_argument_without_a_variable_keeps_the_pipeline_whole(
        process in 0..4usize,
        arg in any::<Index>(),
        text in "[^{}]*",
    ) {
        let mut launch = LaunchConfig::pipeline();
        let args = &mut launch.process[process].args;
        let i = arg.index(args.len());
        args[i] = text.clone();
        let parsed = LaunchConfig::parse(&launch.to_toml(), "twin.toml").unwrap();
        prop_assert!(parsed.check().is_ok());
        prop_assert_eq!(&parsed.args(&parsed.process[process]).unwrap()[i], &text);
    }
}
