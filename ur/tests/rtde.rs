//! The RTDE codec: packages laid out as the protocol says, every message back from its bytes,
//! and truncated, oversized or garbage bytes refused with an error, never a panic.

use proptest::prelude::*;
use reachcast_ur::rtde::{
    ControllerVersion, Level, Package, RawData, Recipe, Reply, Request, RtdeError, Setup, Slot,
    TextMessage, Value, VariableType, split,
};

fn whole(bytes: &[u8]) -> Package<'_> {
    let package = split(bytes).unwrap().expect("a whole package");
    assert_eq!(package.len, bytes.len());
    package
}

/// The outputs the driver asks for, in its order.
const DRIVER_OUTPUTS: [(&str, VariableType); 7] = [
    ("timestamp", VariableType::Double),
    ("actual_q", VariableType::Vector6d),
    ("actual_TCP_pose", VariableType::Vector6d),
    ("runtime_state", VariableType::Uint32),
    ("robot_mode", VariableType::Int32),
    ("safety_mode", VariableType::Int32),
    ("output_int_register_24", VariableType::Int32),
];

#[test]
fn packages_are_laid_out_as_the_protocol_says() {
    // Size (header included), type byte, big-endian fields.
    assert_eq!(
        Request::ProtocolVersion(2).encode().unwrap(),
        [0x00, 0x05, b'V', 0x00, 0x02]
    );
    assert_eq!(
        Request::ControllerVersion.encode().unwrap(),
        [0x00, 0x03, b'v']
    );
    assert_eq!(Request::Start.encode().unwrap(), [0x00, 0x03, b'S']);
    assert_eq!(Request::Pause.encode().unwrap(), [0x00, 0x03, b'P']);
    let setup = Request::SetupOutputs {
        frequency: 125.0,
        names: vec!["timestamp".into(), "actual_q".into()],
    }
    .encode()
    .unwrap();
    let mut expected = vec![0x00, 3 + 8 + 18, b'O'];
    expected.extend(125.0f64.to_be_bytes());
    expected.extend(b"timestamp,actual_q");
    assert_eq!(setup, expected);
    assert_eq!(
        Reply::ProtocolVersion { accepted: true }.encode().unwrap(),
        [0x00, 0x04, b'V', 0x01]
    );
    let reply = Reply::SetupOutputs(Setup {
        recipe: 1,
        slots: vec![
            Slot::Type(VariableType::Double),
            Slot::NotFound,
            Slot::Type(VariableType::Vector6d),
        ],
    })
    .encode()
    .unwrap();
    let mut expected = vec![0x00, 3 + 1 + 25, b'O', 1];
    expected.extend(b"DOUBLE,NOT_FOUND,VECTOR6D");
    assert_eq!(reply, expected);
    let text = Reply::Text(TextMessage {
        level: Level::Error,
        message: "no".into(),
        source: "rtde".into(),
    })
    .encode()
    .unwrap();
    assert_eq!(
        text,
        [
            0x00, 0x0c, b'M', 2, b'n', b'o', 4, b'r', b't', b'd', b'e', 1
        ]
    );
    let version = Reply::ControllerVersion(ControllerVersion {
        major: 5,
        minor: 11,
        bugfix: 6,
        build: 1_097_032,
    })
    .encode()
    .unwrap();
    assert_eq!(version.len(), 19);
    assert_eq!(&version[3..7], [0, 0, 0, 5]);
    assert_eq!(&version[15..19], 1_097_032u32.to_be_bytes());
}

#[test]
fn a_stream_splits_into_its_packages_and_waits_for_a_whole_one() {
    let mut stream = Request::ProtocolVersion(2).encode().unwrap();
    stream.extend(Request::Start.encode().unwrap());
    let first = split(&stream).unwrap().unwrap();
    assert_eq!(
        (first.kind, first.payload, first.len),
        (b'V', &[0, 2][..], 5)
    );
    let second = split(&stream[first.len..]).unwrap().unwrap();
    assert_eq!((second.kind, second.len), (b'S', 3));
    for cut in 0..5 {
        assert_eq!(split(&stream[..cut]).unwrap(), None, "{cut} bytes");
    }
    assert_eq!(split(&[0, 2, b'V']), Err(RtdeError::Undersized(2)));
}

#[test]
fn the_drivers_outputs_read_back_through_their_recipe() {
    let setup = Setup {
        recipe: 3,
        slots: DRIVER_OUTPUTS.iter().map(|&(_, t)| Slot::Type(t)).collect(),
    };
    let bytes = Reply::SetupOutputs(setup.clone()).encode().unwrap();
    let Reply::SetupOutputs(read) = Reply::decode(whole(&bytes)).unwrap() else {
        panic!("not an output setup")
    };
    let recipe = Recipe::from_setup(&read).unwrap();
    assert_eq!(recipe.size(), 8 + 48 + 48 + 4 + 4 + 4 + 4);
    let values = [
        Value::Double(1234.5),
        Value::Vector6d([0.0, -1.25, 1.5, -1.75, -1.5, 0.0]),
        Value::Vector6d([-0.6, -0.2, 0.4, 0.0, 3.0, 0.0]),
        Value::Uint32(2),
        Value::Int32(7),
        Value::Int32(1),
        Value::Int32(-42),
    ];
    let data = recipe.write(&values).unwrap();
    let package = Reply::Data(data).encode().unwrap();
    assert_eq!(package.len(), 3 + 1 + recipe.size());
    let Reply::Data(raw) = Reply::decode(whole(&package)).unwrap() else {
        panic!("not data")
    };
    assert_eq!(recipe.read(&raw).unwrap(), values);
}

#[test]
fn a_recipe_refuses_what_does_not_follow_it() {
    let recipe = Recipe {
        id: 1,
        types: vec![VariableType::Double, VariableType::Int32],
    };
    assert_eq!(
        recipe.write(&[Value::Double(1.0)]),
        Err(RtdeError::ValueCount {
            got: 1,
            expected: 2
        })
    );
    assert_eq!(
        recipe.write(&[Value::Double(1.0), Value::Uint32(1)]),
        Err(RtdeError::ValueType {
            index: 1,
            got: VariableType::Uint32,
            expected: VariableType::Int32
        })
    );
    let other = RawData {
        recipe: 2,
        bytes: vec![0; 12],
    };
    assert_eq!(
        recipe.read(&other),
        Err(RtdeError::Recipe {
            got: 2,
            expected: 1
        })
    );
    for len in [11, 13] {
        let data = RawData {
            recipe: 1,
            bytes: vec![0; len],
        };
        assert!(
            matches!(recipe.read(&data), Err(RtdeError::Length { len: l, .. }) if l == len),
            "{len} bytes"
        );
    }
    let refused = Setup {
        recipe: 0,
        slots: vec![Slot::Type(VariableType::Double), Slot::InUse],
    };
    assert_eq!(
        Recipe::from_setup(&refused),
        Err(RtdeError::Refused {
            index: 1,
            slot: Slot::InUse
        })
    );
    let flags = Recipe {
        id: 4,
        types: vec![VariableType::Bool],
    };
    assert_eq!(
        flags.read(&RawData {
            recipe: 4,
            bytes: vec![2]
        }),
        Err(RtdeError::Bool(2))
    );
}

#[test]
fn names_with_a_trailing_comma_are_read_and_names_that_cannot_be_sent_are_refused() {
    let mut package = vec![0, 0, b'O'];
    package.extend(500.0f64.to_be_bytes());
    package.extend(b"timestamp,actual_q,");
    let size = package.len() as u16;
    package[..2].copy_from_slice(&size.to_be_bytes());
    assert_eq!(
        Request::decode(whole(&package)).unwrap(),
        Request::SetupOutputs {
            frequency: 500.0,
            names: vec!["timestamp".into(), "actual_q".into()]
        }
    );
    for bad in ["", "a,b"] {
        let request = Request::SetupInputs {
            names: vec![bad.into()],
        };
        assert_eq!(request.encode(), Err(RtdeError::Name(bad.into())));
    }
    let long = TextMessage {
        level: Level::Info,
        message: "x".repeat(256),
        source: String::new(),
    };
    assert!(matches!(
        Request::Text(long).encode(),
        Err(RtdeError::TextTooLong { len: 256, .. })
    ));
    let huge = Request::Data(RawData {
        recipe: 1,
        bytes: vec![0; 70_000],
    });
    assert_eq!(huge.encode(), Err(RtdeError::Oversized(70_004)));
    assert_eq!(
        Reply::decode(whole(&[0, 3, b'X'])),
        Err(RtdeError::UnknownPackage(b'X'))
    );
}

fn name() -> impl Strategy<Value = String> {
    "[A-Za-z_][A-Za-z0-9_]{0,24}"
}

fn text() -> impl Strategy<Value = TextMessage> {
    (0u8..4, ".{0,40}", "[a-z]{0,12}").prop_map(|(level, message, source)| TextMessage {
        level: [Level::Exception, Level::Error, Level::Warning, Level::Info][usize::from(level)],
        message,
        source,
    })
}

fn slot() -> impl Strategy<Value = Slot> {
    prop_oneof![
        (0..VariableType::ALL.len()).prop_map(|i| Slot::Type(VariableType::ALL[i])),
        Just(Slot::NotFound),
        Just(Slot::InUse),
    ]
}

fn value() -> impl Strategy<Value = Value> {
    let f = any::<f64>().prop_filter("NaN has no equality", |x| !x.is_nan());
    prop_oneof![
        any::<bool>().prop_map(Value::Bool),
        any::<u8>().prop_map(Value::Uint8),
        any::<u32>().prop_map(Value::Uint32),
        any::<u64>().prop_map(Value::Uint64),
        any::<i32>().prop_map(Value::Int32),
        f.clone().prop_map(Value::Double),
        [f.clone(), f.clone(), f.clone()].prop_map(Value::Vector3d),
        proptest::array::uniform6(f).prop_map(Value::Vector6d),
        proptest::array::uniform6(any::<i32>()).prop_map(Value::Vector6Int32),
        proptest::array::uniform6(any::<u32>()).prop_map(Value::Vector6Uint32),
    ]
}

fn raw() -> impl Strategy<Value = RawData> {
    (any::<u8>(), proptest::collection::vec(any::<u8>(), 0..200))
        .prop_map(|(recipe, bytes)| RawData { recipe, bytes })
}

fn names() -> impl Strategy<Value = Vec<String>> {
    proptest::collection::vec(name(), 1..12)
}

fn setup() -> impl Strategy<Value = Setup> {
    (any::<u8>(), proptest::collection::vec(slot(), 1..12))
        .prop_map(|(recipe, slots)| Setup { recipe, slots })
}

fn request() -> impl Strategy<Value = Request> {
    prop_oneof![
        any::<u16>().prop_map(Request::ProtocolVersion),
        Just(Request::ControllerVersion),
        (1.0f64..500.0, names())
            .prop_map(|(frequency, names)| Request::SetupOutputs { frequency, names }),
        names().prop_map(|names| Request::SetupInputs { names }),
        Just(Request::Start),
        Just(Request::Pause),
        raw().prop_map(Request::Data),
        text().prop_map(Request::Text),
    ]
}

fn reply() -> impl Strategy<Value = Reply> {
    prop_oneof![
        any::<bool>().prop_map(|accepted| Reply::ProtocolVersion { accepted }),
        any::<[u32; 4]>().prop_map(|[major, minor, bugfix, build]| Reply::ControllerVersion(
            ControllerVersion {
                major,
                minor,
                bugfix,
                build
            }
        )),
        setup().prop_map(Reply::SetupOutputs),
        setup().prop_map(Reply::SetupInputs),
        any::<bool>().prop_map(|accepted| Reply::Start { accepted }),
        any::<bool>().prop_map(|accepted| Reply::Pause { accepted }),
        raw().prop_map(Reply::Data),
        text().prop_map(Reply::Text),
    ]
}

/// The package `bytes` with its last `cut` payload bytes gone and its size saying so: what a
/// sender that miscounted would send.
fn shortened(bytes: &[u8], cut: usize) -> Vec<u8> {
    let mut short = bytes[..bytes.len() - cut].to_vec();
    let size = short.len() as u16;
    short[..2].copy_from_slice(&size.to_be_bytes());
    short
}

/// For a package of fixed layout — every type but the setups and data, whose payload runs to its
/// end — checks that `decode` refuses it `cut` bytes shorter and `extra` bytes longer.
fn resized_is_refused<T: std::fmt::Debug>(
    bytes: &[u8],
    cut: usize,
    extra: usize,
    decode: impl Fn(Package<'_>) -> Result<T, RtdeError>,
) -> Result<(), TestCaseError> {
    if !matches!(bytes[2], b'V' | b'v' | b'S' | b'P' | b'M') {
        return Ok(());
    }
    if bytes.len() - 3 >= cut {
        let short = shortened(bytes, cut);
        prop_assert!(
            decode(whole(&short)).is_err(),
            "{cut} bytes short: {short:?}"
        );
    }
    let mut long = bytes.to_vec();
    long.extend(std::iter::repeat_n(0u8, extra));
    let long = shortened(&long, 0);
    prop_assert!(
        decode(whole(&long)).is_err(),
        "{extra} bytes long: {long:?}"
    );
    Ok(())
}

proptest! {
    #[test]
    fn every_request_reads_back_from_its_bytes(request in request()) {
        let bytes = request.encode().unwrap();
        prop_assert_eq!(Request::decode(whole(&bytes)).unwrap(), request);
    }

    #[test]
    fn every_reply_reads_back_from_its_bytes(reply in reply()) {
        let bytes = reply.encode().unwrap();
        prop_assert_eq!(Reply::decode(whole(&bytes)).unwrap(), reply);
    }

    #[test]
    fn every_value_reads_back_through_a_recipe_of_its_types(
        values in proptest::collection::vec(value(), 0..20), id in any::<u8>()
    ) {
        let recipe = Recipe { id, types: values.iter().map(Value::variable_type).collect() };
        let data = recipe.write(&values).unwrap();
        prop_assert_eq!(data.bytes.len(), recipe.size());
        prop_assert_eq!(recipe.read(&data).unwrap(), values);
    }

    #[test]
    fn a_package_cut_short_or_grown_is_an_error_where_its_layout_is_fixed(
        request in request(), reply in reply(), cut in 1usize..8, extra in 1usize..8
    ) {
        resized_is_refused(&request.encode().unwrap(), cut, extra, Request::decode)?;
        resized_is_refused(&reply.encode().unwrap(), cut, extra, Reply::decode)?;
    }

    #[test]
    fn garbage_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        let mut rest = bytes.as_slice();
        while let Ok(Some(package)) = split(rest) {
            let _ = Request::decode(package);
            let _ = Reply::decode(package);
            rest = &rest[package.len..];
        }
        // Any payload under any type byte, too.
        for kind in [b'V', b'v', b'M', b'O', b'I', b'S', b'P', b'U'] {
            let package = Package { kind, payload: &bytes, len: bytes.len() + 3 };
            let _ = Request::decode(package);
            let _ = Reply::decode(package);
        }
    }
}

#[derive(serde::Deserialize)]
struct Captured {
    custom: Session,
    default: Session,
}

#[derive(serde::Deserialize)]
struct Session {
    #[serde(default)]
    variables: Vec<String>,
    frequency: f64,
    packages: Vec<String>,
}

fn unhex(hex: &str) -> Vec<u8> {
    (0..hex.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
        .collect()
}

/// The requests of a third-party client, ur-rtde 1.6.5's `RTDEReceiveInterface`, as it sent them
/// (`tools/reference/capture_ur_rtde.py`).
fn captured() -> Captured {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tools/reference/fixtures/ur_rtde_requests.json"
    );
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn the_requests_of_ur_rtde_read_as_it_meant_them() {
    let captured = captured();
    for (session, custom) in [(&captured.custom, true), (&captured.default, false)] {
        let requests: Vec<(Vec<u8>, Request)> = session
            .packages
            .iter()
            .map(|hex| {
                let bytes = unhex(hex);
                let request = Request::decode(whole(&bytes)).unwrap();
                (bytes, request)
            })
            .collect();
        assert_eq!(requests[0].1, Request::ProtocolVersion(2));
        assert_eq!(requests[1].1, Request::ControllerVersion);
        let (_, setup) = requests
            .iter()
            .find(|(_, r)| matches!(r, Request::SetupOutputs { .. }))
            .expect("an output setup");
        let Request::SetupOutputs { frequency, names } = setup else {
            unreachable!()
        };
        assert_eq!(*frequency, session.frequency);
        if custom {
            assert_eq!(names, &session.variables);
            assert_eq!(requests.last().unwrap().1, Request::Start);
        } else {
            // Its default list: everything it can show, the driver's outputs among them.
            assert_eq!(names.len(), 58, "{names:?}");
            assert_eq!(names[0], "timestamp");
            for wanted in [
                "actual_q",
                "actual_TCP_pose",
                "robot_mode",
                "safety_mode",
                "runtime_state",
            ] {
                assert!(names.iter().any(|n| n == wanted), "{wanted} missing");
            }
        }
        // Written back, the same bytes but for the trailing comma ur-rtde puts after the names.
        for (bytes, request) in &requests {
            let ours = request.encode().unwrap();
            if bytes[2] == b'O' {
                assert_eq!(ours.len() + 1, bytes.len());
                assert_eq!(&ours[2..], &bytes[2..bytes.len() - 1]);
                assert_eq!(bytes.last(), Some(&b','));
            } else {
                assert_eq!(&ours, bytes);
            }
        }
    }
}
