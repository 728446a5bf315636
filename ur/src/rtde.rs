//! RTDE, the Real-Time Data Exchange of a Universal Robots controller (TCP port 30004), as a pure
//! codec: bytes to messages and back, no sockets. The driver and a fake controller share it, and
//! every package is tested without a network.
//!
//! Protocol version 2. A package is a big-endian `u16` size (the 3-byte header included), a `u8`
//! type, then its fields, big-endian. A client's request and the controller's reply share a type
//! byte but not a layout, so each direction has its own message: [`Request`] (client to
//! controller) and [`Reply`] (controller to client). A data package carries values in the order
//! of a [`Recipe`], which only the setup exchange that made it knows; so data packages decode to
//! [`RawData`] and the recipe reads them.

use std::fmt;

/// The controller's RTDE port.
pub const PORT: u16 = 30004;
/// The protocol version this codec speaks.
pub const PROTOCOL_VERSION: u16 = 2;
/// The header: `u16` size and `u8` type.
pub const HEADER: usize = 3;
/// The largest package the `u16` size can describe.
pub const MAX_PACKAGE: usize = u16::MAX as usize;

/// The type byte of each package.
mod kind {
    pub const PROTOCOL_VERSION: u8 = b'V';
    pub const CONTROLLER_VERSION: u8 = b'v';
    pub const TEXT_MESSAGE: u8 = b'M';
    pub const SETUP_OUTPUTS: u8 = b'O';
    pub const SETUP_INPUTS: u8 = b'I';
    pub const START: u8 = b'S';
    pub const PAUSE: u8 = b'P';
    pub const DATA: u8 = b'U';
}

/// What is wrong with bytes that should be RTDE, or with a message that cannot be sent.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RtdeError {
    /// A size below the header's own 3 bytes: the stream is out of step.
    #[error("package size {0} is below the 3-byte header")]
    Undersized(usize),
    /// A message that would not fit the `u16` size.
    #[error("a package of {0} bytes does not fit RTDE's 65535")]
    Oversized(usize),
    /// A type byte this protocol does not have.
    #[error("package type {0:#04x} is not an RTDE package")]
    UnknownPackage(u8),
    /// A payload shorter or longer than its package type says.
    #[error("{what}: payload of {len} bytes, {expected}")]
    Length {
        /// The package.
        what: &'static str,
        /// The payload's length.
        len: usize,
        /// What the package needs.
        expected: String,
    },
    /// Text that is not UTF-8.
    #[error("{0}: not UTF-8 text")]
    Text(&'static str),
    /// Text longer than its `u8` length allows.
    #[error("{what}: {len} bytes of text, at most 255")]
    TextTooLong {
        /// The field.
        what: &'static str,
        /// Its length in bytes.
        len: usize,
    },
    /// A variable type name the protocol does not have.
    #[error("`{0}` is not an RTDE variable type")]
    UnknownVariableType(String),
    /// A variable name that is empty or holds a comma, the list separator.
    #[error("variable name {0:?} is empty or holds a comma")]
    Name(String),
    /// A boolean byte that is neither 0 nor 1.
    #[error("boolean byte {0} is neither 0 nor 1")]
    Bool(u8),
    /// A text message's warning level beyond the four RTDE defines.
    #[error("text message level {0} is not 0-3")]
    Level(u8),
    /// A data package of another recipe than the one reading it.
    #[error("data package of recipe {got}, read with recipe {expected}")]
    Recipe {
        /// The package's recipe id.
        got: u8,
        /// The reading recipe's id.
        expected: u8,
    },
    /// A value of another type than its place in the recipe.
    #[error("value {index} is {got}, the recipe has {expected} there")]
    ValueType {
        /// Its place.
        index: usize,
        /// Its type.
        got: VariableType,
        /// The recipe's type at that place.
        expected: VariableType,
    },
    /// As many values as the recipe has types, or not.
    #[error("{got} values for a recipe of {expected}")]
    ValueCount {
        /// Values given.
        got: usize,
        /// Types in the recipe.
        expected: usize,
    },
    /// A setup the controller answered with `NOT_FOUND` or `IN_USE` for a variable.
    #[error("variable {index} of the setup is {slot}")]
    Refused {
        /// The variable's place in the setup.
        index: usize,
        /// What the controller said of it.
        slot: Slot,
    },
}

/// The type of an RTDE variable, as the setup replies name it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VariableType {
    /// `BOOL`: one byte, 0 or 1.
    Bool,
    /// `UINT8`.
    Uint8,
    /// `UINT32`.
    Uint32,
    /// `UINT64`.
    Uint64,
    /// `INT32`.
    Int32,
    /// `DOUBLE`: IEEE 754 binary64.
    Double,
    /// `VECTOR3D`: three doubles.
    Vector3d,
    /// `VECTOR6D`: six doubles.
    Vector6d,
    /// `VECTOR6INT32`.
    Vector6Int32,
    /// `VECTOR6UINT32`.
    Vector6Uint32,
}

impl VariableType {
    /// Every type.
    pub const ALL: [Self; 10] = [
        Self::Bool,
        Self::Uint8,
        Self::Uint32,
        Self::Uint64,
        Self::Int32,
        Self::Double,
        Self::Vector3d,
        Self::Vector6d,
        Self::Vector6Int32,
        Self::Vector6Uint32,
    ];

    /// Its name on the wire.
    pub fn name(self) -> &'static str {
        match self {
            Self::Bool => "BOOL",
            Self::Uint8 => "UINT8",
            Self::Uint32 => "UINT32",
            Self::Uint64 => "UINT64",
            Self::Int32 => "INT32",
            Self::Double => "DOUBLE",
            Self::Vector3d => "VECTOR3D",
            Self::Vector6d => "VECTOR6D",
            Self::Vector6Int32 => "VECTOR6INT32",
            Self::Vector6Uint32 => "VECTOR6UINT32",
        }
    }

    /// Bytes of one value.
    pub fn size(self) -> usize {
        match self {
            Self::Bool | Self::Uint8 => 1,
            Self::Uint32 | Self::Int32 => 4,
            Self::Uint64 | Self::Double => 8,
            Self::Vector3d => 24,
            Self::Vector6d => 48,
            Self::Vector6Int32 | Self::Vector6Uint32 => 24,
        }
    }

    /// The type of wire name `name`.
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == name)
    }
}

impl fmt::Display for VariableType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// What a setup reply says of one requested variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slot {
    /// The variable exists; its values have this type.
    Type(VariableType),
    /// `NOT_FOUND`: the controller has no variable of that name (or not in this software version).
    NotFound,
    /// `IN_USE`: an input another client already writes.
    InUse,
}

impl Slot {
    fn name(self) -> &'static str {
        match self {
            Self::Type(t) => t.name(),
            Self::NotFound => "NOT_FOUND",
            Self::InUse => "IN_USE",
        }
    }

    fn parse(name: &str) -> Result<Self, RtdeError> {
        match name {
            "NOT_FOUND" => Ok(Self::NotFound),
            "IN_USE" => Ok(Self::InUse),
            _ => VariableType::parse(name)
                .map(Self::Type)
                .ok_or_else(|| RtdeError::UnknownVariableType(name.to_owned())),
        }
    }
}

impl fmt::Display for Slot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One value of a data package.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(missing_docs)]
pub enum Value {
    Bool(bool),
    Uint8(u8),
    Uint32(u32),
    Uint64(u64),
    Int32(i32),
    Double(f64),
    Vector3d([f64; 3]),
    Vector6d([f64; 6]),
    Vector6Int32([i32; 6]),
    Vector6Uint32([u32; 6]),
}

impl Value {
    /// Its type.
    pub fn variable_type(&self) -> VariableType {
        match self {
            Self::Bool(_) => VariableType::Bool,
            Self::Uint8(_) => VariableType::Uint8,
            Self::Uint32(_) => VariableType::Uint32,
            Self::Uint64(_) => VariableType::Uint64,
            Self::Int32(_) => VariableType::Int32,
            Self::Double(_) => VariableType::Double,
            Self::Vector3d(_) => VariableType::Vector3d,
            Self::Vector6d(_) => VariableType::Vector6d,
            Self::Vector6Int32(_) => VariableType::Vector6Int32,
            Self::Vector6Uint32(_) => VariableType::Vector6Uint32,
        }
    }

    fn write(&self, out: &mut Vec<u8>) {
        match *self {
            Self::Bool(b) => out.push(u8::from(b)),
            Self::Uint8(v) => out.push(v),
            Self::Uint32(v) => out.extend(v.to_be_bytes()),
            Self::Uint64(v) => out.extend(v.to_be_bytes()),
            Self::Int32(v) => out.extend(v.to_be_bytes()),
            Self::Double(v) => out.extend(v.to_be_bytes()),
            Self::Vector3d(v) => v.iter().for_each(|x| out.extend(x.to_be_bytes())),
            Self::Vector6d(v) => v.iter().for_each(|x| out.extend(x.to_be_bytes())),
            Self::Vector6Int32(v) => v.iter().for_each(|x| out.extend(x.to_be_bytes())),
            Self::Vector6Uint32(v) => v.iter().for_each(|x| out.extend(x.to_be_bytes())),
        }
    }

    fn read(t: VariableType, r: &mut Reader<'_>) -> Result<Self, RtdeError> {
        Ok(match t {
            VariableType::Bool => Self::Bool(r.bool()?),
            VariableType::Uint8 => Self::Uint8(r.u8()?),
            VariableType::Uint32 => Self::Uint32(r.u32()?),
            VariableType::Uint64 => Self::Uint64(r.u64()?),
            VariableType::Int32 => Self::Int32(r.u32()? as i32),
            VariableType::Double => Self::Double(r.f64()?),
            VariableType::Vector3d => Self::Vector3d([r.f64()?, r.f64()?, r.f64()?]),
            VariableType::Vector6d => Self::Vector6d(r.array(Reader::f64)?),
            VariableType::Vector6Int32 => Self::Vector6Int32(r.array(|r| Ok(r.u32()? as i32))?),
            VariableType::Vector6Uint32 => Self::Vector6Uint32(r.array(Reader::u32)?),
        })
    }
}

/// How grave a text message is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
#[allow(missing_docs)]
pub enum Level {
    Exception = 0,
    Error = 1,
    Warning = 2,
    Info = 3,
}

/// A text message, in either direction (`M`): a log line, or the controller's word on an error.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TextMessage {
    /// How grave.
    pub level: Level,
    /// The message, at most 255 bytes.
    pub message: String,
    /// Who says it, at most 255 bytes.
    pub source: String,
}

/// The controller's software version (`v`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(missing_docs)]
pub struct ControllerVersion {
    pub major: u32,
    pub minor: u32,
    pub bugfix: u32,
    pub build: u32,
}

/// A setup reply (`O` or `I`): the recipe id and, for each requested variable, its type or why
/// it cannot be had.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Setup {
    /// The recipe's id (0 when refused, on some controllers).
    pub recipe: u8,
    /// One slot per requested variable, in the request's order.
    pub slots: Vec<Slot>,
}

/// A data package (`U`) as it travels: the recipe id and the values' bytes, which only the recipe
/// can read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawData {
    /// The recipe the values follow.
    pub recipe: u8,
    /// The values, in the recipe's order.
    pub bytes: Vec<u8>,
}

/// The types of a data package's values, in order, under an id: what a successful setup made.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Recipe {
    /// The id the controller gave it.
    pub id: u8,
    /// The values' types.
    pub types: Vec<VariableType>,
}

impl Recipe {
    /// The recipe a setup reply describes; an error names the first variable it refused.
    pub fn from_setup(setup: &Setup) -> Result<Self, RtdeError> {
        let types = setup
            .slots
            .iter()
            .enumerate()
            .map(|(index, slot)| match *slot {
                Slot::Type(t) => Ok(t),
                slot => Err(RtdeError::Refused { index, slot }),
            })
            .collect::<Result<_, _>>()?;
        Ok(Self {
            id: setup.recipe,
            types,
        })
    }

    /// Bytes of one data package's values.
    pub fn size(&self) -> usize {
        self.types.iter().map(|t| t.size()).sum()
    }

    /// The values of `data`, which must be of this recipe and of exactly its size.
    pub fn read(&self, data: &RawData) -> Result<Vec<Value>, RtdeError> {
        if data.recipe != self.id {
            return Err(RtdeError::Recipe {
                got: data.recipe,
                expected: self.id,
            });
        }
        let mut r = Reader::new("data package", &data.bytes);
        if data.bytes.len() != self.size() {
            return Err(r.wrong(format!("{} for its recipe", self.size())));
        }
        let values = self
            .types
            .iter()
            .map(|&t| Value::read(t, &mut r))
            .collect::<Result<_, _>>()?;
        r.finish()?;
        Ok(values)
    }

    /// A data package of `values`, which must follow this recipe's types.
    pub fn write(&self, values: &[Value]) -> Result<RawData, RtdeError> {
        if values.len() != self.types.len() {
            return Err(RtdeError::ValueCount {
                got: values.len(),
                expected: self.types.len(),
            });
        }
        let mut bytes = Vec::with_capacity(self.size());
        for (index, (value, &expected)) in values.iter().zip(&self.types).enumerate() {
            let got = value.variable_type();
            if got != expected {
                return Err(RtdeError::ValueType {
                    index,
                    got,
                    expected,
                });
            }
            value.write(&mut bytes);
        }
        Ok(RawData {
            recipe: self.id,
            bytes,
        })
    }
}

/// A message from a client to the controller.
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    /// `V`: the protocol version the client speaks.
    ProtocolVersion(u16),
    /// `v`: asks for the controller's software version.
    ControllerVersion,
    /// `O`: the variables the client wants, and how often.
    SetupOutputs {
        /// Packages a second (at most the controller's 125 or 500 Hz).
        frequency: f64,
        /// Variable names, in the order the data packages will carry them.
        names: Vec<String>,
    },
    /// `I`: the variables the client will write.
    SetupInputs {
        /// Variable names.
        names: Vec<String>,
    },
    /// `S`: start streaming the output recipes.
    Start,
    /// `P`: pause streaming.
    Pause,
    /// `U`: values of an input recipe.
    Data(RawData),
    /// `M`: a line for the controller's log.
    Text(TextMessage),
}

/// A message from the controller to a client.
#[derive(Debug, Clone, PartialEq)]
pub enum Reply {
    /// `V`: whether the controller speaks the requested protocol version.
    ProtocolVersion {
        /// It does.
        accepted: bool,
    },
    /// `v`: the controller's software version.
    ControllerVersion(ControllerVersion),
    /// `O`: the output recipe, or why not.
    SetupOutputs(Setup),
    /// `I`: the input recipe, or why not.
    SetupInputs(Setup),
    /// `S`: whether streaming started.
    Start {
        /// It did.
        accepted: bool,
    },
    /// `P`: whether streaming paused.
    Pause {
        /// It did.
        accepted: bool,
    },
    /// `U`: values of an output recipe.
    Data(RawData),
    /// `M`: the controller's word, often on an error.
    Text(TextMessage),
}

/// One whole package at the head of a byte stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Package<'a> {
    /// Its type byte.
    pub kind: u8,
    /// The bytes after the header.
    pub payload: &'a [u8],
    /// The bytes it takes in the stream, header included.
    pub len: usize,
}

/// The first package of `stream`, or `Ok(None)` while its bytes have not all arrived. A size
/// below the header is an error: the stream is out of step and cannot be resynchronised.
pub fn split(stream: &[u8]) -> Result<Option<Package<'_>>, RtdeError> {
    let Some(size) = stream.get(..2) else {
        return Ok(None);
    };
    let len = usize::from(u16::from_be_bytes([size[0], size[1]]));
    if len < HEADER {
        return Err(RtdeError::Undersized(len));
    }
    Ok(stream.get(..len).map(|package| Package {
        kind: package[2],
        payload: &package[HEADER..],
        len,
    }))
}

impl Request {
    /// The package of this request.
    pub fn encode(&self) -> Result<Vec<u8>, RtdeError> {
        match self {
            Self::ProtocolVersion(v) => package(kind::PROTOCOL_VERSION, |out| {
                out.extend(v.to_be_bytes());
                Ok(())
            }),
            Self::ControllerVersion => package(kind::CONTROLLER_VERSION, |_| Ok(())),
            Self::SetupOutputs { frequency, names } => package(kind::SETUP_OUTPUTS, |out| {
                out.extend(frequency.to_be_bytes());
                write_names(out, names)
            }),
            Self::SetupInputs { names } => {
                package(kind::SETUP_INPUTS, |out| write_names(out, names))
            }
            Self::Start => package(kind::START, |_| Ok(())),
            Self::Pause => package(kind::PAUSE, |_| Ok(())),
            Self::Data(data) => data_package(data),
            Self::Text(text) => text_package(text),
        }
    }

    /// The request `package` holds.
    pub fn decode(package: Package<'_>) -> Result<Self, RtdeError> {
        let p = package.payload;
        Ok(match package.kind {
            kind::PROTOCOL_VERSION => {
                let mut r = Reader::new("protocol version request", p);
                let v = r.u16()?;
                r.finish()?;
                Self::ProtocolVersion(v)
            }
            kind::CONTROLLER_VERSION => {
                Reader::new("controller version request", p).finish()?;
                Self::ControllerVersion
            }
            kind::SETUP_OUTPUTS => {
                let mut r = Reader::new("output setup", p);
                let frequency = r.f64()?;
                let names = read_names(r.text("output setup")?)?;
                Self::SetupOutputs { frequency, names }
            }
            kind::SETUP_INPUTS => {
                let mut r = Reader::new("input setup", p);
                Self::SetupInputs {
                    names: read_names(r.text("input setup")?)?,
                }
            }
            kind::START => {
                Reader::new("start request", p).finish()?;
                Self::Start
            }
            kind::PAUSE => {
                Reader::new("pause request", p).finish()?;
                Self::Pause
            }
            kind::DATA => Self::Data(read_data(p)?),
            kind::TEXT_MESSAGE => Self::Text(read_text(p)?),
            other => return Err(RtdeError::UnknownPackage(other)),
        })
    }
}

impl Reply {
    /// The package of this reply.
    pub fn encode(&self) -> Result<Vec<u8>, RtdeError> {
        match self {
            Self::ProtocolVersion { accepted } => package(kind::PROTOCOL_VERSION, |out| {
                out.push(u8::from(*accepted));
                Ok(())
            }),
            Self::ControllerVersion(v) => package(kind::CONTROLLER_VERSION, |out| {
                for n in [v.major, v.minor, v.bugfix, v.build] {
                    out.extend(n.to_be_bytes());
                }
                Ok(())
            }),
            Self::SetupOutputs(setup) => package(kind::SETUP_OUTPUTS, |out| {
                write_setup(out, setup);
                Ok(())
            }),
            Self::SetupInputs(setup) => package(kind::SETUP_INPUTS, |out| {
                write_setup(out, setup);
                Ok(())
            }),
            Self::Start { accepted } => package(kind::START, |out| {
                out.push(u8::from(*accepted));
                Ok(())
            }),
            Self::Pause { accepted } => package(kind::PAUSE, |out| {
                out.push(u8::from(*accepted));
                Ok(())
            }),
            Self::Data(data) => data_package(data),
            Self::Text(text) => text_package(text),
        }
    }

    /// The reply `package` holds.
    pub fn decode(package: Package<'_>) -> Result<Self, RtdeError> {
        let p = package.payload;
        let accepted = |what| -> Result<bool, RtdeError> {
            let mut r = Reader::new(what, p);
            let b = r.bool()?;
            r.finish()?;
            Ok(b)
        };
        Ok(match package.kind {
            kind::PROTOCOL_VERSION => Self::ProtocolVersion {
                accepted: accepted("protocol version reply")?,
            },
            kind::CONTROLLER_VERSION => {
                let mut r = Reader::new("controller version", p);
                let v = ControllerVersion {
                    major: r.u32()?,
                    minor: r.u32()?,
                    bugfix: r.u32()?,
                    build: r.u32()?,
                };
                r.finish()?;
                Self::ControllerVersion(v)
            }
            kind::SETUP_OUTPUTS => Self::SetupOutputs(read_setup("output setup reply", p)?),
            kind::SETUP_INPUTS => Self::SetupInputs(read_setup("input setup reply", p)?),
            kind::START => Self::Start {
                accepted: accepted("start reply")?,
            },
            kind::PAUSE => Self::Pause {
                accepted: accepted("pause reply")?,
            },
            kind::DATA => Self::Data(read_data(p)?),
            kind::TEXT_MESSAGE => Self::Text(read_text(p)?),
            other => return Err(RtdeError::UnknownPackage(other)),
        })
    }
}

/// A package of type `kind` whose payload `body` writes.
fn package(
    kind: u8,
    body: impl FnOnce(&mut Vec<u8>) -> Result<(), RtdeError>,
) -> Result<Vec<u8>, RtdeError> {
    let mut out = vec![0, 0, kind];
    body(&mut out)?;
    let size = u16::try_from(out.len()).map_err(|_| RtdeError::Oversized(out.len()))?;
    out[..2].copy_from_slice(&size.to_be_bytes());
    Ok(out)
}

fn write_names(out: &mut Vec<u8>, names: &[String]) -> Result<(), RtdeError> {
    for (i, name) in names.iter().enumerate() {
        if name.is_empty() || name.contains(',') {
            return Err(RtdeError::Name(name.clone()));
        }
        if i > 0 {
            out.push(b',');
        }
        out.extend(name.as_bytes());
    }
    Ok(())
}

/// The names of a comma-separated list; one trailing comma, as some clients send, is allowed.
fn read_names(list: &str) -> Result<Vec<String>, RtdeError> {
    let list = list.strip_suffix(',').unwrap_or(list);
    list.split(',')
        .map(|name| {
            if name.is_empty() {
                Err(RtdeError::Name(name.to_owned()))
            } else {
                Ok(name.to_owned())
            }
        })
        .collect()
}

fn write_setup(out: &mut Vec<u8>, setup: &Setup) {
    out.push(setup.recipe);
    for (i, slot) in setup.slots.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        out.extend(slot.name().as_bytes());
    }
}

fn read_setup(what: &'static str, p: &[u8]) -> Result<Setup, RtdeError> {
    let mut r = Reader::new(what, p);
    let recipe = r.u8()?;
    let list = r.text(what)?;
    let list = list.strip_suffix(',').unwrap_or(list);
    let slots = list.split(',').map(Slot::parse).collect::<Result<_, _>>()?;
    Ok(Setup { recipe, slots })
}

/// A data package: the same layout either way.
fn data_package(data: &RawData) -> Result<Vec<u8>, RtdeError> {
    package(kind::DATA, |out| {
        out.push(data.recipe);
        out.extend(&data.bytes);
        Ok(())
    })
}

fn read_data(p: &[u8]) -> Result<RawData, RtdeError> {
    let mut r = Reader::new("data package", p);
    let recipe = r.u8()?;
    Ok(RawData {
        recipe,
        bytes: r.rest().to_vec(),
    })
}

/// A text message: the same layout either way.
fn text_package(text: &TextMessage) -> Result<Vec<u8>, RtdeError> {
    package(kind::TEXT_MESSAGE, |out| {
        for (what, s) in [("message", &text.message), ("source", &text.source)] {
            let len =
                u8::try_from(s.len()).map_err(|_| RtdeError::TextTooLong { what, len: s.len() })?;
            out.push(len);
            out.extend(s.as_bytes());
        }
        out.push(text.level as u8);
        Ok(())
    })
}

fn read_text(p: &[u8]) -> Result<TextMessage, RtdeError> {
    let mut r = Reader::new("text message", p);
    let string = |r: &mut Reader<'_>, what| -> Result<String, RtdeError> {
        let len = usize::from(r.u8()?);
        let bytes = r.bytes(len)?;
        String::from_utf8(bytes.to_vec()).map_err(|_| RtdeError::Text(what))
    };
    let message = string(&mut r, "text message")?;
    let source = string(&mut r, "text message source")?;
    let level = match r.u8()? {
        0 => Level::Exception,
        1 => Level::Error,
        2 => Level::Warning,
        3 => Level::Info,
        l => return Err(RtdeError::Level(l)),
    };
    r.finish()?;
    Ok(TextMessage {
        level,
        message,
        source,
    })
}

/// Reads big-endian fields off a payload; running short, or bytes left over, is an error that
/// names the package.
struct Reader<'a> {
    what: &'static str,
    all: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn new(what: &'static str, all: &'a [u8]) -> Self {
        Self { what, all, at: 0 }
    }

    fn wrong(&self, expected: String) -> RtdeError {
        RtdeError::Length {
            what: self.what,
            len: self.all.len(),
            expected,
        }
    }

    fn bytes(&mut self, n: usize) -> Result<&'a [u8], RtdeError> {
        let end = self.at.saturating_add(n);
        let got = self
            .all
            .get(self.at..end)
            .ok_or_else(|| self.wrong(format!("at least {end} expected")))?;
        self.at = end;
        Ok(got)
    }

    fn fixed<const N: usize>(&mut self) -> Result<[u8; N], RtdeError> {
        let mut out = [0; N];
        out.copy_from_slice(self.bytes(N)?);
        Ok(out)
    }

    fn u8(&mut self) -> Result<u8, RtdeError> {
        Ok(self.fixed::<1>()?[0])
    }

    /// A boolean byte: 0 or 1, nothing else.
    fn bool(&mut self) -> Result<bool, RtdeError> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(RtdeError::Bool(b)),
        }
    }

    fn u16(&mut self) -> Result<u16, RtdeError> {
        self.fixed().map(u16::from_be_bytes)
    }

    fn u32(&mut self) -> Result<u32, RtdeError> {
        self.fixed().map(u32::from_be_bytes)
    }

    fn u64(&mut self) -> Result<u64, RtdeError> {
        self.fixed().map(u64::from_be_bytes)
    }

    fn f64(&mut self) -> Result<f64, RtdeError> {
        self.fixed().map(f64::from_be_bytes)
    }

    fn array<T: Copy + Default, const N: usize>(
        &mut self,
        each: impl Fn(&mut Self) -> Result<T, RtdeError>,
    ) -> Result<[T; N], RtdeError> {
        let mut out = [T::default(); N];
        for x in &mut out {
            *x = each(self)?;
        }
        Ok(out)
    }

    fn rest(&mut self) -> &'a [u8] {
        let rest = &self.all[self.at..];
        self.at = self.all.len();
        rest
    }

    /// The rest as UTF-8 text.
    fn text(&mut self, what: &'static str) -> Result<&'a str, RtdeError> {
        std::str::from_utf8(self.rest()).map_err(|_| RtdeError::Text(what))
    }

    fn finish(self) -> Result<(), RtdeError> {
        if self.at == self.all.len() {
            Ok(())
        } else {
            Err(self.wrong(format!("{} expected", self.at)))
        }
    }
}
