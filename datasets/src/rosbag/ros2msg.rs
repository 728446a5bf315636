//! ROS 2 message definitions as rosbag2 embeds them in MCAP files, and CDR decoding with them.
//!
//! A rosbag2 MCAP file carries, for each topic, a schema of encoding `ros2msg`: the `.msg` text of
//! the topic's type followed by the text of every type it uses, each after a line of `=` and a
//! `MSG: pkg/Name` line. [`MessageDefinition::parse`] reads that text; [`MessageDefinition::reader`]
//! turns dotted paths to numeric fields (`angular_velocity.x`, `data`) into a [`FieldReader`] that
//! pulls those numbers out of each CDR-serialised message (XCDR1, what Fast DDS and Cyclone DDS
//! write), walking over every field in between — strings, sequences and nested messages included.
//!
//! Nothing taken from a message is trusted: every length is checked against the bytes left before
//! it is used, so a corrupt message is a [`CdrError`] naming its byte offset, never a panic or a
//! huge allocation.

use std::collections::{HashMap, HashSet};
use std::sync::Arc;

/// Deepest nesting of message types accepted; deeper (or recursive) definitions are an error, so that
/// walking a message can never exhaust the stack.
const MAX_DEPTH: usize = 64;

/// Size of the CDR encapsulation header that precedes every message.
const HEADER_LEN: usize = 4;

/// Most padding a DDS payload carries after its last field.
const MAX_PADDING: usize = 3;

/// Why a `ros2msg` schema could not be parsed, or a path could not be read with it. Lines are 1-based
/// within the schema text.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SchemaError {
    /// A line that is neither a field, a constant, a comment nor a section header.
    #[error("type `{type_name}`, line {line}: cannot parse `{text}`: {reason}")]
    BadLine {
        /// The type whose section holds the line.
        type_name: String,
        /// The line, 1-based.
        line: usize,
        /// The line's text, without its comment.
        text: String,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A type name or array suffix that is not valid (`int32[x]`, `a/b/c/d`).
    #[error("type `{type_name}`, line {line}: bad type `{type_text}`")]
    BadType {
        /// The type whose section holds the line.
        type_name: String,
        /// The line, 1-based.
        line: usize,
        /// The type as written.
        type_text: String,
    },
    /// A field whose type is a message that the schema does not define (no `MSG:` section for it).
    #[error(
        "type `{type_name}`, line {line}: unknown type `{unknown}` (no `MSG:` section defines it)"
    )]
    UnknownType {
        /// The type whose section holds the field.
        type_name: String,
        /// The line of the field, 1-based.
        line: usize,
        /// The unknown type, normalised to `pkg/Name`.
        unknown: String,
    },
    /// A separator line not followed by a `MSG: pkg/Name` line.
    #[error("line {line}: expected `MSG: pkg/Name` after a separator, found `{text}`")]
    BadSection {
        /// The line, 1-based.
        line: usize,
        /// What was found instead.
        text: String,
    },
    /// Two `MSG:` sections for the same type (or one for the root type).
    #[error("type `{type_name}`, line {line}: defined twice")]
    DuplicateType {
        /// The type, normalised to `pkg/Name`.
        type_name: String,
        /// The line of the second definition, 1-based.
        line: usize,
    },
    /// Two fields of one type with the same name.
    #[error("type `{type_name}`, line {line}: second field named `{field}`")]
    DuplicateField {
        /// The type.
        type_name: String,
        /// The line of the second field, 1-based.
        line: usize,
        /// The repeated name.
        field: String,
    },
    /// A type that contains itself, or types nested deeper than the walker allows.
    #[error("type `{type_name}`, line {line}: recursive or nested deeper than {MAX_DEPTH} types")]
    TooDeep {
        /// The type at which the limit was hit.
        type_name: String,
        /// The line of the field that nests it, 1-based.
        line: usize,
    },
    /// A path with an empty component (`""`, `a..b`, `.x`).
    #[error("path `{path}`: empty field name")]
    EmptyPath {
        /// The path asked for.
        path: String,
    },
    /// A path naming a field its type does not have.
    #[error("path `{path}`: type `{type_name}` has no field `{field}`")]
    NoSuchField {
        /// The path asked for.
        path: String,
        /// The type that was searched.
        type_name: String,
        /// The missing field.
        field: String,
    },
    /// A path that goes on past a field that is not a single nested message.
    #[error("path `{path}`: `{field}` is {found}, not a message with fields")]
    NotAMessage {
        /// The path asked for.
        path: String,
        /// The field the path goes through.
        field: String,
        /// What the field is.
        found: String,
    },
    /// A path that ends at something other than numbers (a string, a message).
    #[error("path `{path}`: ends at {found}, not a number or array of numbers")]
    NotNumeric {
        /// The path asked for.
        path: String,
        /// What the path ends at.
        found: String,
    },
}

/// Why a CDR message could not be decoded. Offsets count from the message's first byte (the
/// encapsulation header); `field` is the dotted path of the field being decoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CdrError {
    /// The message ends before a value it must hold.
    #[error(
        "message too short: {needed} bytes needed at byte {offset} ({field}), {len} in the message"
    )]
    TooShort {
        /// Where the value (with its alignment padding) starts.
        offset: usize,
        /// Bytes needed from `offset`.
        needed: usize,
        /// Length of the whole message.
        len: usize,
        /// The field being decoded.
        field: String,
    },
    /// An encapsulation other than plain CDR (`00 00` big-endian, `00 01` little-endian).
    #[error(
        "unsupported encapsulation {:02x} {:02x} at byte 0 (only CDR, 00 00 / 00 01)",
        .bytes[0],
        .bytes[1]
    )]
    Encapsulation {
        /// Bytes 0 and 1 of the message.
        bytes: [u8; 2],
    },
    /// A string whose last byte is not the NUL its length includes.
    #[error("string at byte {offset} ({field}) of length {len} does not end in NUL")]
    StringNotTerminated {
        /// Where the string's length field starts.
        offset: usize,
        /// Its length as written, NUL included.
        len: usize,
        /// The field being decoded.
        field: String,
    },
    /// A sequence whose count cannot fit in the bytes left: corrupt, or the wrong schema.
    #[error("sequence at byte {offset} ({field}) claims {count} elements, only {left} bytes left")]
    SequenceTooLong {
        /// Where the sequence's count starts.
        offset: usize,
        /// The count as written.
        count: u32,
        /// Bytes left after the count.
        left: usize,
        /// The field being decoded.
        field: String,
    },
    /// A bounded sequence (`T[<=N]`) with more than N elements.
    #[error("bounded sequence at byte {offset} ({field}) has {count} elements, bound {bound}")]
    BoundExceeded {
        /// Where the sequence's count starts.
        offset: usize,
        /// The count as written.
        count: u32,
        /// The schema's bound.
        bound: usize,
        /// The field being decoded.
        field: String,
    },
    /// More bytes after the last field than padding can explain: the message is not of this type.
    #[error(
        "{len} bytes after the last field at byte {offset}: the message has more than its type"
    )]
    TrailingBytes {
        /// Where the last field ends.
        offset: usize,
        /// Bytes left after it.
        len: usize,
    },
    /// A value this decoder cannot walk over (`wstring`, whose width differs between middlewares).
    #[error("unsupported {what} at byte {offset} ({field})")]
    Unsupported {
        /// Where the value starts.
        offset: usize,
        /// What it is.
        what: &'static str,
        /// The field being decoded.
        field: String,
    },
}

impl CdrError {
    /// Prefixes the field path with the name of the field that contains it, as the error unwinds.
    fn within(mut self, name: &str) -> Self {
        let field = match &mut self {
            CdrError::TooShort { field, .. }
            | CdrError::StringNotTerminated { field, .. }
            | CdrError::SequenceTooLong { field, .. }
            | CdrError::BoundExceeded { field, .. }
            | CdrError::Unsupported { field, .. } => field,
            CdrError::Encapsulation { .. } | CdrError::TrailingBytes { .. } => return self,
        };
        *field = if field.is_empty() {
            name.to_owned()
        } else {
            format!("{name}.{field}")
        };
        self
    }
}

/// A numeric primitive: what a path may end at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Prim {
    Bool,
    /// `byte`, `char` and `uint8`: one unsigned byte.
    U8,
    I8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
}

impl Prim {
    /// Size on the wire, which is also its alignment.
    fn size(self) -> usize {
        match self {
            Prim::Bool | Prim::U8 | Prim::I8 => 1,
            Prim::I16 | Prim::U16 => 2,
            Prim::I32 | Prim::U32 | Prim::F32 => 4,
            Prim::I64 | Prim::U64 | Prim::F64 => 8,
        }
    }

    /// Its name in a schema, for errors.
    fn name(self) -> &'static str {
        match self {
            Prim::Bool => "bool",
            Prim::U8 => "uint8",
            Prim::I8 => "int8",
            Prim::I16 => "int16",
            Prim::U16 => "uint16",
            Prim::I32 => "int32",
            Prim::U32 => "uint32",
            Prim::I64 => "int64",
            Prim::U64 => "uint64",
            Prim::F32 => "float32",
            Prim::F64 => "float64",
        }
    }

    /// The value of `b` (exactly [`Prim::size`] bytes). 64-bit integers beyond 2^53 lose precision.
    fn decode(self, b: &[u8], big_endian: bool) -> f64 {
        fn arr<const N: usize>(b: &[u8], big_endian: bool) -> [u8; N] {
            let mut a = [0u8; N];
            for (dst, src) in a.iter_mut().zip(b) {
                *dst = *src;
            }
            if big_endian {
                a.reverse();
            }
            a
        }
        match self {
            Prim::Bool => f64::from(u8::from(b.first().is_some_and(|&v| v != 0))),
            Prim::U8 => f64::from(b.first().copied().unwrap_or(0)),
            Prim::I8 => f64::from(i8::from_le_bytes(arr(b, big_endian))),
            Prim::I16 => f64::from(i16::from_le_bytes(arr(b, big_endian))),
            Prim::U16 => f64::from(u16::from_le_bytes(arr(b, big_endian))),
            Prim::I32 => f64::from(i32::from_le_bytes(arr(b, big_endian))),
            Prim::U32 => f64::from(u32::from_le_bytes(arr(b, big_endian))),
            Prim::I64 => i64::from_le_bytes(arr(b, big_endian)) as f64,
            Prim::U64 => u64::from_le_bytes(arr(b, big_endian)) as f64,
            Prim::F32 => f64::from(f32::from_le_bytes(arr(b, big_endian))),
            Prim::F64 => f64::from_le_bytes(arr(b, big_endian)),
        }
    }
}

/// What one element of a field is.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Elem {
    Prim(Prim),
    String,
    WString,
    /// A nested message: index into the definition's type table.
    Msg(usize),
}

/// How many elements a field has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Arity {
    Single,
    /// `T[N]`: N elements, no count on the wire.
    Fixed(usize),
    /// `T[]` (`None`) or `T[<=N]`: a uint32 count, then the elements.
    Seq(Option<usize>),
}

#[derive(Debug, Clone)]
struct Field {
    name: String,
    elem: Elem,
    arity: Arity,
    /// 1-based line of the field in the schema text.
    line: usize,
}

#[derive(Debug, Clone)]
struct MsgType {
    /// Normalised `pkg/Name`.
    name: String,
    fields: Vec<Field>,
}

/// An element type as parsed, before nested names are resolved to table indices.
enum RawElem {
    Builtin(Elem),
    Named(String),
}

struct RawField {
    name: String,
    elem: RawElem,
    arity: Arity,
    line: usize,
}

struct RawType {
    name: String,
    fields: Vec<RawField>,
}

/// A message type parsed from its `ros2msg` schema text, with the types it uses.
///
/// Kept so that one parse of a schema serves every reader made with it.
#[derive(Debug, Clone)]
pub struct MessageDefinition {
    /// The root type is `types[0]`.
    types: Arc<[MsgType]>,
}

impl MessageDefinition {
    /// Parses a schema: `name` is the MCAP schema name (e.g. "sensor_msgs/msg/Imu"), `text` the schema data as UTF-8.
    ///
    /// Every nested type the definitions use must have its `MSG:` section (`builtin_interfaces/Time`
    /// and `Duration` excepted, which are built in), so that an incomplete schema fails here rather
    /// than on the first message.
    pub fn parse(name: &str, text: &str) -> Result<Self, SchemaError> {
        let root_name = normalise(name).unwrap_or_else(|| name.to_owned());
        let mut raw = vec![RawType {
            name: root_name,
            fields: Vec::new(),
        }];
        let mut type_names = HashSet::from([raw[0].name.clone()]);
        let mut field_names: HashSet<String> = HashSet::new();
        let mut after_separator = false;
        for (i, full_line) in text.lines().enumerate() {
            let line = i + 1;
            let trimmed = full_line.trim();
            if trimmed.len() >= 3 && trimmed.bytes().all(|b| b == b'=') {
                after_separator = true;
                continue;
            }
            let content = strip_comment(trimmed).trim();
            if content.is_empty() {
                continue;
            }
            if let Some(rest) = content.strip_prefix("MSG:") {
                let type_text = rest.trim();
                let Some(type_name) = normalise(type_text) else {
                    return Err(SchemaError::BadSection {
                        line,
                        text: content.to_owned(),
                    });
                };
                if !type_names.insert(type_name.clone()) {
                    return Err(SchemaError::DuplicateType { type_name, line });
                }
                field_names.clear();
                raw.push(RawType {
                    name: type_name,
                    fields: Vec::new(),
                });
                after_separator = false;
                continue;
            }
            if after_separator {
                return Err(SchemaError::BadSection {
                    line,
                    text: content.to_owned(),
                });
            }
            let current = raw.last_mut().expect("the root type is always there");
            if let Some(field) = parse_field(&current.name, content, line)? {
                if !field_names.insert(field.name.clone()) {
                    return Err(SchemaError::DuplicateField {
                        type_name: current.name.clone(),
                        line,
                        field: field.name,
                    });
                }
                current.fields.push(field);
            }
        }
        let types = resolve(raw)?;
        check_depth(&types)?;
        Ok(MessageDefinition {
            types: types.into(),
        })
    }

    /// A reader of numeric fields named by dotted paths ("angular_velocity.x", "data", "header.stamp.sec").
    /// Each path must end at a numeric primitive (bool counts as 0/1) or a fixed array / (bounded) sequence of numeric primitives.
    ///
    /// Paths are checked here, once, so that reading each message only walks bytes. A path may go
    /// through single nested messages only, not through arrays of them.
    pub fn reader(&self, paths: &[&str]) -> Result<FieldReader, SchemaError> {
        let root_fields = self.types.first().map_or(0, |t| t.fields.len());
        let mut plan = vec![Action::Skip; root_fields];
        for (out, path) in paths.iter().enumerate() {
            let parts: Vec<&str> = path.split('.').collect();
            if parts.iter().any(|p| p.is_empty()) {
                return Err(SchemaError::EmptyPath {
                    path: (*path).to_owned(),
                });
            }
            self.plan_path(&mut plan, 0, &parts, path, out)?;
        }
        Ok(FieldReader {
            types: Arc::clone(&self.types),
            plan,
            outputs: paths.len(),
        })
    }

    /// Adds to `actions` (those of type `ty`) what reading the rest of a path, `parts`, takes.
    fn plan_path(
        &self,
        actions: &mut [Action],
        ty: usize,
        parts: &[&str],
        path: &str,
        out: usize,
    ) -> Result<(), SchemaError> {
        let (Some(part), Some(msg)) = (parts.first(), self.types.get(ty)) else {
            return Ok(());
        };
        let found = msg.fields.iter().position(|f| f.name == *part);
        let (Some(index), Some(action)) = (found, found.and_then(|i| actions.get_mut(i))) else {
            return Err(SchemaError::NoSuchField {
                path: path.to_owned(),
                type_name: msg.name.clone(),
                field: (*part).to_owned(),
            });
        };
        let field = &msg.fields[index];
        if parts.len() == 1 {
            if !matches!(field.elem, Elem::Prim(_)) {
                return Err(SchemaError::NotNumeric {
                    path: path.to_owned(),
                    found: self.describe(field),
                });
            }
            match action {
                Action::Leaf(outs) => outs.push(out),
                _ => *action = Action::Leaf(vec![out]),
            }
            return Ok(());
        }
        let (Elem::Msg(sub), Arity::Single) = (&field.elem, field.arity) else {
            return Err(SchemaError::NotAMessage {
                path: path.to_owned(),
                field: (*part).to_owned(),
                found: self.describe(field),
            });
        };
        if !matches!(action, Action::Nested(_)) {
            let n = self.types.get(*sub).map_or(0, |t| t.fields.len());
            *action = Action::Nested(vec![Action::Skip; n]);
        }
        match action {
            Action::Nested(inner) => self.plan_path(inner, *sub, &parts[1..], path, out),
            _ => Ok(()),
        }
    }

    /// A field's type in words, for errors.
    fn describe(&self, field: &Field) -> String {
        let elem = match &field.elem {
            Elem::Prim(p) => p.name().to_owned(),
            Elem::String => "string".to_owned(),
            Elem::WString => "wstring".to_owned(),
            Elem::Msg(t) => format!("message `{}`", self.types[*t].name),
        };
        match field.arity {
            Arity::Single => elem,
            Arity::Fixed(n) => format!("an array of {n} {elem}"),
            Arity::Seq(_) => format!("a sequence of {elem}"),
        }
    }
}

/// What to do with one field of a type while walking a message.
#[derive(Debug, Clone)]
enum Action {
    Skip,
    /// Decode its numbers into these outputs.
    Leaf(Vec<usize>),
    /// A nested message some path goes into: one action per field of its type.
    Nested(Vec<Action>),
}

/// Reads chosen numeric fields out of CDR messages of one type.
///
/// Made by [`MessageDefinition::reader`], which resolved the paths, so that decoding a message is one
/// walk over its bytes.
#[derive(Debug, Clone)]
pub struct FieldReader {
    types: Arc<[MsgType]>,
    /// One action per field of the root type.
    plan: Vec<Action>,
    /// Number of paths.
    outputs: usize,
}

impl FieldReader {
    /// Decodes one CDR-serialised message (with its 4-byte encapsulation header) and returns, per path given to `reader`, its numbers in order (a scalar gives one).
    ///
    /// The whole message is walked, not only up to the last path, so a message that does not match
    /// the schema is an error rather than numbers read from the wrong place: so are more than 3
    /// bytes after the last field (DDS pads a payload to a multiple of 4, no further).
    pub fn read(&self, cdr: &[u8]) -> Result<Vec<Vec<f64>>, CdrError> {
        if cdr.len() < HEADER_LEN {
            return Err(CdrError::TooShort {
                offset: 0,
                needed: HEADER_LEN,
                len: cdr.len(),
                field: "encapsulation header".to_owned(),
            });
        }
        let big_endian = match [cdr[0], cdr[1]] {
            [0, 0] => true,
            [0, 1] => false,
            bytes => return Err(CdrError::Encapsulation { bytes }),
        };
        let mut cur = Cursor {
            data: cdr,
            pos: HEADER_LEN,
            big_endian,
        };
        let mut out = vec![Vec::new(); self.outputs];
        self.walk_type(0, Some(&self.plan), &mut cur, &mut out)?;
        let left = cdr.len() - cur.pos;
        if left > MAX_PADDING {
            return Err(CdrError::TrailingBytes {
                offset: cur.pos,
                len: left,
            });
        }
        Ok(out)
    }

    /// Walks one message of type `ty`, decoding what `plan` asks for.
    fn walk_type(
        &self,
        ty: usize,
        plan: Option<&[Action]>,
        cur: &mut Cursor,
        out: &mut [Vec<f64>],
    ) -> Result<(), CdrError> {
        let Some(msg) = self.types.get(ty) else {
            return Ok(());
        };
        if msg.fields.is_empty() {
            // structure_needs_at_least_one_field: a dummy uint8.
            cur.take(1, 1)?;
            return Ok(());
        }
        for (i, field) in msg.fields.iter().enumerate() {
            let action = plan.and_then(|p| p.get(i));
            self.walk_field(field, action, cur, out)
                .map_err(|e| e.within(&field.name))?;
        }
        Ok(())
    }

    /// Walks one field: decodes it if it is a leaf of some path, goes into it if a path does, skips it
    /// otherwise.
    fn walk_field(
        &self,
        field: &Field,
        action: Option<&Action>,
        cur: &mut Cursor,
        out: &mut [Vec<f64>],
    ) -> Result<(), CdrError> {
        match (&field.elem, action) {
            (Elem::Prim(p), Some(Action::Leaf(outs))) => {
                let n = cur.count(field.arity, p.size())?;
                let bytes = cur.take_array(p.size(), n)?;
                let values: Vec<f64> = bytes
                    .chunks_exact(p.size())
                    .map(|b| p.decode(b, cur.big_endian))
                    .collect();
                for &o in outs {
                    if let Some(slot) = out.get_mut(o) {
                        slot.clone_from(&values);
                    }
                }
                Ok(())
            }
            (Elem::Prim(p), _) => {
                let n = cur.count(field.arity, p.size())?;
                cur.take_array(p.size(), n).map(|_| ())
            }
            (Elem::String, _) => {
                let n = cur.count(field.arity, 4)?;
                for _ in 0..n {
                    cur.string()?;
                }
                Ok(())
            }
            (Elem::WString, _) => {
                let n = cur.count(field.arity, 4)?;
                if n == 0 {
                    return Ok(());
                }
                Err(CdrError::Unsupported {
                    offset: cur.pos,
                    what: "wstring",
                    field: String::new(),
                })
            }
            (Elem::Msg(t), Some(Action::Nested(sub))) if field.arity == Arity::Single => {
                self.walk_type(*t, Some(sub), cur, out)
            }
            (Elem::Msg(t), _) => {
                if field.arity == Arity::Single {
                    return self.walk_type(*t, None, cur, out);
                }
                let n = cur.count(field.arity, 1)?;
                for i in 0..n {
                    let before = cur.pos;
                    self.walk_type(*t, None, cur, out)
                        .map_err(|e| e.within(&format!("[{i}]")))?;
                    if cur.pos == before {
                        // An element of no bytes: every further one is the same nothing.
                        break;
                    }
                }
                Ok(())
            }
        }
    }
}

/// A position in one message.
struct Cursor<'a> {
    data: &'a [u8],
    pos: usize,
    big_endian: bool,
}

impl<'a> Cursor<'a> {
    /// The next `size` bytes after padding to `align` (relative to the end of the header).
    fn take(&mut self, size: usize, align: usize) -> Result<&'a [u8], CdrError> {
        let rel = self.pos - HEADER_LEN;
        let pad = if align > 1 && !rel.is_multiple_of(align) {
            align - rel % align
        } else {
            0
        };
        let too_short = || CdrError::TooShort {
            offset: self.pos,
            needed: pad.saturating_add(size),
            len: self.data.len(),
            field: String::new(),
        };
        let start = self.pos + pad;
        let end = start.checked_add(size).ok_or_else(too_short)?;
        let bytes = self.data.get(start..end).ok_or_else(too_short)?;
        self.pos = end;
        Ok(bytes)
    }

    /// `n` contiguous elements of `size` bytes each, aligned to `size`. No padding is consumed for
    /// zero elements, as Fast CDR writes them.
    fn take_array(&mut self, size: usize, n: usize) -> Result<&'a [u8], CdrError> {
        if n == 0 {
            return Ok(&[]);
        }
        let total = size.checked_mul(n).ok_or(CdrError::TooShort {
            offset: self.pos,
            needed: usize::MAX,
            len: self.data.len(),
            field: String::new(),
        })?;
        self.take(total, size)
    }

    /// A uint32 (a count or a length), and the offset it starts at after its padding.
    fn u32(&mut self) -> Result<(usize, u32), CdrError> {
        let b = self.take(4, 4)?;
        let mut a = [0u8; 4];
        a.copy_from_slice(b);
        let value = if self.big_endian {
            u32::from_be_bytes(a)
        } else {
            u32::from_le_bytes(a)
        };
        Ok((self.pos - 4, value))
    }

    /// The number of elements of a field: fixed, or a sequence's count checked against its bound and
    /// against the bytes left (each element needs at least `min_size` of them).
    fn count(&mut self, arity: Arity, min_size: usize) -> Result<usize, CdrError> {
        match arity {
            Arity::Single => Ok(1),
            Arity::Fixed(n) => Ok(n),
            Arity::Seq(bound) => {
                let (offset, count) = self.u32()?;
                let n = usize::try_from(count).unwrap_or(usize::MAX);
                if let Some(bound) = bound
                    && n > bound
                {
                    return Err(CdrError::BoundExceeded {
                        offset,
                        count,
                        bound,
                        field: String::new(),
                    });
                }
                let left = self.data.len().saturating_sub(self.pos);
                if n.saturating_mul(min_size.max(1)) > left {
                    return Err(CdrError::SequenceTooLong {
                        offset,
                        count,
                        left,
                        field: String::new(),
                    });
                }
                Ok(n)
            }
        }
    }

    /// Walks over one string: a uint32 length that includes the NUL, then the bytes.
    fn string(&mut self) -> Result<(), CdrError> {
        let (offset, len) = self.u32()?;
        let n = usize::try_from(len).unwrap_or(usize::MAX);
        if n == 0 {
            // Not what ROS 2 writes (an empty string is just its NUL), but unambiguous.
            return Ok(());
        }
        let bytes = self.take(n, 1)?;
        if bytes.last() != Some(&0) {
            return Err(CdrError::StringNotTerminated {
                offset,
                len: n,
                field: String::new(),
            });
        }
        Ok(())
    }
}

/// `pkg/msg/Name` and `pkg/Name` to `pkg/Name`; `None` for anything else.
fn normalise(name: &str) -> Option<String> {
    let parts: Vec<&str> = name.split('/').collect();
    let valid = |s: &str| {
        s.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
            && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
    };
    match parts.as_slice() {
        [pkg, ty] | [pkg, _, ty] if valid(pkg) && valid(ty) => Some(format!("{pkg}/{ty}")),
        _ => None,
    }
}

/// The line without its `#` comment; a `#` inside a quoted string is not a comment.
fn strip_comment(line: &str) -> &str {
    let mut quote: Option<char> = None;
    let mut escaped = false;
    for (i, c) in line.char_indices() {
        match quote {
            Some(q) => {
                if escaped {
                    escaped = false;
                } else if c == '\\' {
                    escaped = true;
                } else if c == q {
                    quote = None;
                }
            }
            None => match c {
                '#' => return &line[..i],
                '"' | '\'' => quote = Some(c),
                _ => {}
            },
        }
    }
    line
}

/// One line of a type's section (comment stripped, not empty): a field, or `None` for a constant.
fn parse_field(
    type_name: &str,
    content: &str,
    line: usize,
) -> Result<Option<RawField>, SchemaError> {
    let bad_line = |reason| SchemaError::BadLine {
        type_name: type_name.to_owned(),
        line,
        text: content.to_owned(),
        reason,
    };
    let Some((type_text, rest)) = content.split_once(char::is_whitespace) else {
        return Err(bad_line("a field needs a type and a name"));
    };
    let rest = rest.trim_start();
    let name_end = rest
        .find(|c: char| c.is_whitespace() || c == '=')
        .unwrap_or(rest.len());
    let (name, after) = rest.split_at(name_end);
    let valid_name = name.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !valid_name {
        return Err(bad_line("not a valid field name"));
    }
    if after.trim_start().starts_with('=') {
        // A constant: part of the type's interface, not of its messages.
        return Ok(None);
    }
    // Whatever follows the name is a default value, which does not change the wire format.
    let (elem, arity) = parse_type(type_name, type_text).ok_or_else(|| SchemaError::BadType {
        type_name: type_name.to_owned(),
        line,
        type_text: type_text.to_owned(),
    })?;
    Ok(Some(RawField {
        name: name.to_owned(),
        elem,
        arity,
        line,
    }))
}

/// `T`, `T[N]`, `T[]`, `T[<=N]`; bare nested names resolve in the package of `type_name`.
fn parse_type(type_name: &str, text: &str) -> Option<(RawElem, Arity)> {
    let (base, arity) = match text.strip_suffix(']') {
        Some(head) => {
            let (base, inner) = head.rsplit_once('[')?;
            let arity = if inner.is_empty() {
                Arity::Seq(None)
            } else if let Some(bound) = inner.strip_prefix("<=") {
                Arity::Seq(Some(parse_size(bound)?))
            } else {
                Arity::Fixed(parse_size(inner)?)
            };
            (base, arity)
        }
        None => (text, Arity::Single),
    };
    let prim = |p| Some(RawElem::Builtin(Elem::Prim(p)));
    let elem = match base {
        "bool" => prim(Prim::Bool),
        "byte" | "char" | "uint8" => prim(Prim::U8),
        "int8" => prim(Prim::I8),
        "int16" => prim(Prim::I16),
        "uint16" => prim(Prim::U16),
        "int32" => prim(Prim::I32),
        "uint32" => prim(Prim::U32),
        "int64" => prim(Prim::I64),
        "uint64" => prim(Prim::U64),
        "float32" => prim(Prim::F32),
        "float64" => prim(Prim::F64),
        "string" => Some(RawElem::Builtin(Elem::String)),
        "wstring" => Some(RawElem::Builtin(Elem::WString)),
        "time" => Some(RawElem::Named(TIME.to_owned())),
        "duration" => Some(RawElem::Named(DURATION.to_owned())),
        "Header" => Some(RawElem::Named("std_msgs/Header".to_owned())),
        _ => {
            // The bound of a bounded string does not change the wire format.
            if let Some(bound) = base.strip_prefix("string<=") {
                parse_size(bound)?;
                Some(RawElem::Builtin(Elem::String))
            } else if let Some(bound) = base.strip_prefix("wstring<=") {
                parse_size(bound)?;
                Some(RawElem::Builtin(Elem::WString))
            } else if base.contains('/') {
                normalise(base).map(RawElem::Named)
            } else {
                // A bare name resolves in the package of the type that uses it (in a type without
                // a package it stays bare, and so is unknown unless the root has that name).
                let key = match type_name.split_once('/') {
                    Some((pkg, _)) => normalise(&format!("{pkg}/{base}"))?,
                    None => normalise(&format!("x/{base}")).map(|_| base.to_owned())?,
                };
                Some(RawElem::Named(key))
            }
        }
    }?;
    Some((elem, arity))
}

fn parse_size(s: &str) -> Option<usize> {
    if s.is_empty() || !s.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    s.parse().ok()
}

const TIME: &str = "builtin_interfaces/Time";
const DURATION: &str = "builtin_interfaces/Duration";

/// Resolves nested names to table indices; `builtin_interfaces/Time` and `Duration` are supplied if
/// the schema does not define them.
fn resolve(mut raw: Vec<RawType>) -> Result<Vec<MsgType>, SchemaError> {
    for builtin in [TIME, DURATION] {
        let used = raw.iter().any(|t| {
            t.fields
                .iter()
                .any(|f| matches!(&f.elem, RawElem::Named(n) if n == builtin))
        });
        if used && !raw.iter().any(|t| t.name == builtin) {
            let field = |name: &str, p| RawField {
                name: name.to_owned(),
                elem: RawElem::Builtin(Elem::Prim(p)),
                arity: Arity::Single,
                line: 0,
            };
            raw.push(RawType {
                name: builtin.to_owned(),
                fields: vec![field("sec", Prim::I32), field("nanosec", Prim::U32)],
            });
        }
    }
    let index: HashMap<String, usize> = raw
        .iter()
        .enumerate()
        .map(|(i, t)| (t.name.clone(), i))
        .collect();
    raw.into_iter()
        .map(|t| {
            let fields = t
                .fields
                .into_iter()
                .map(|f| {
                    let elem = match f.elem {
                        RawElem::Builtin(e) => e,
                        RawElem::Named(n) => match index.get(&n) {
                            Some(&i) => Elem::Msg(i),
                            None => {
                                return Err(SchemaError::UnknownType {
                                    type_name: t.name.clone(),
                                    line: f.line,
                                    unknown: n,
                                });
                            }
                        },
                    };
                    Ok(Field {
                        name: f.name,
                        elem,
                        arity: f.arity,
                        line: f.line,
                    })
                })
                .collect::<Result<Vec<_>, _>>()?;
            Ok(MsgType {
                name: t.name,
                fields,
            })
        })
        .collect()
}

/// Rejects types nested in themselves or more than [`MAX_DEPTH`] deep below the root, by a depth-first
/// walk that records each type's height (so that a type used in many places is walked once).
fn check_depth(types: &[MsgType]) -> Result<(), SchemaError> {
    fn height(
        types: &[MsgType],
        ty: usize,
        depth: usize,
        state: &mut [Visit],
    ) -> Result<usize, SchemaError> {
        match state.get(ty) {
            Some(Visit::Done(h)) => return Ok(*h),
            Some(Visit::New) => {}
            Some(Visit::OnPath) | None => return Ok(0),
        }
        state[ty] = Visit::OnPath;
        let mut h = 1;
        for field in &types[ty].fields {
            if let Elem::Msg(sub) = field.elem {
                let too_deep = || SchemaError::TooDeep {
                    type_name: types[ty].name.clone(),
                    line: field.line,
                };
                if depth + 1 >= MAX_DEPTH || matches!(state.get(sub), Some(Visit::OnPath)) {
                    return Err(too_deep());
                }
                let sub_h = height(types, sub, depth + 1, state)?;
                if depth + sub_h >= MAX_DEPTH {
                    return Err(too_deep());
                }
                h = h.max(sub_h + 1);
            }
        }
        state[ty] = Visit::Done(h);
        Ok(h)
    }
    let mut state = vec![Visit::New; types.len()];
    height(types, 0, 0, &mut state).map(|_| ())
}

/// Where [`check_depth`] is with a type.
#[derive(Debug, Clone, Copy)]
enum Visit {
    New,
    OnPath,
    /// Walked: the number of types in its longest chain of nesting, itself included.
    Done(usize),
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Writes CDR the way Fast CDR does: alignment relative to the end of the header.
    struct Writer {
        bytes: Vec<u8>,
        big_endian: bool,
    }

    impl Writer {
        fn new(big_endian: bool) -> Self {
            let kind = if big_endian { 0 } else { 1 };
            Self {
                bytes: vec![0, kind, 0, 0],
                big_endian,
            }
        }
        fn align(&mut self, n: usize) {
            while !(self.bytes.len() - HEADER_LEN).is_multiple_of(n) {
                self.bytes.push(0);
            }
        }
        fn put<const N: usize>(&mut self, le: [u8; N]) -> &mut Self {
            self.align(N);
            let mut b = le;
            if self.big_endian {
                b.reverse();
            }
            self.bytes.extend_from_slice(&b);
            self
        }
        fn string(&mut self, s: &str) -> &mut Self {
            self.put((s.len() as u32 + 1).to_le_bytes());
            self.bytes.extend_from_slice(s.as_bytes());
            self.bytes.push(0);
            self
        }
    }

    const SCHEMA: &str = "\
# A comment line, then a constant that is not on the wire.
int32 LIMIT = 7
string NAME = \"a # not a comment\"
Header header
string<=8 label   # bounded: same wire format
float64[2] pair
Inner[] inners
Inner inner
int16[<=4] small
uint8 flag 1  # a default value
================================================================================
MSG: demo/Inner
float32 value
================================================================================
MSG: std_msgs/Header
# Standard metadata.
builtin_interfaces/Time stamp
string frame_id
";

    fn message(big_endian: bool) -> Vec<u8> {
        let mut w = Writer::new(big_endian);
        w.put(17i32.to_le_bytes())
            .put(5u32.to_le_bytes())
            .string("arm");
        w.string("left");
        w.put(1.5f64.to_le_bytes()).put((-2.0f64).to_le_bytes());
        w.put(2u32.to_le_bytes())
            .put(0.5f32.to_le_bytes())
            .put(0.25f32.to_le_bytes());
        w.put(3.0f32.to_le_bytes());
        w.put(3u32.to_le_bytes());
        for v in [-1i16, 300, 2] {
            w.put(v.to_le_bytes());
        }
        w.put([9u8]);
        w.bytes
    }

    fn reader() -> FieldReader {
        MessageDefinition::parse("demo/msg/Sample", SCHEMA)
            .unwrap()
            .reader(&[
                "header.stamp.sec",
                "pair",
                "inner.value",
                "small",
                "flag",
                "header.stamp.nanosec",
            ])
            .unwrap()
    }

    #[test]
    fn fields_after_strings_sequences_and_nested_types_are_found_in_either_byte_order() {
        let want = vec![
            vec![17.0],
            vec![1.5, -2.0],
            vec![3.0],
            vec![-1.0, 300.0, 2.0],
            vec![9.0],
            vec![5.0],
        ];
        assert_eq!(reader().read(&message(false)).unwrap(), want);
        assert_eq!(reader().read(&message(true)).unwrap(), want);
    }

    #[test]
    fn every_truncation_is_an_error_and_trailing_padding_is_not() {
        let whole = message(false);
        let sut = reader();
        for len in 0..whole.len() {
            assert!(sut.read(&whole[..len]).is_err(), "cut at {len}");
        }
        let mut padded = whole.clone();
        padded.extend_from_slice(&[0, 0, 0]);
        assert!(sut.read(&padded).is_ok());
        padded.push(0);
        assert_eq!(
            sut.read(&padded).unwrap_err(),
            CdrError::TrailingBytes {
                offset: whole.len(),
                len: 4
            }
        );
    }

    #[test]
    fn a_corrupt_count_is_refused_before_it_is_used() {
        let mut bytes = message(false);
        // The `inners` count, after header (4 + 4 + 8), label (4 + 5, then padding to 8) and
        // `pair` (16): at byte 4 + 48.
        assert_eq!(bytes[52..56], 2u32.to_le_bytes());
        bytes[52..56].copy_from_slice(&u32::MAX.to_le_bytes());
        let err = reader().read(&bytes).unwrap_err();
        assert!(
            matches!(&err, CdrError::SequenceTooLong { offset: 52, field, .. } if field == "inners"),
            "{err}"
        );
        let mut bytes = message(false);
        let small = bytes.len() - 1 - 6 - 4;
        bytes[small..small + 4].copy_from_slice(&5u32.to_le_bytes());
        let err = reader().read(&bytes).unwrap_err();
        assert!(
            matches!(err, CdrError::BoundExceeded { bound: 4, .. }),
            "{err}"
        );
    }

    #[test]
    fn an_unterminated_string_and_a_foreign_encapsulation_are_errors() {
        let mut bytes = message(false);
        // The NUL of header.frame_id ("arm") at 4 + 12 + 3.
        bytes[4 + 12 + 3] = b'x';
        let err = reader().read(&bytes).unwrap_err();
        assert!(
            matches!(&err, CdrError::StringNotTerminated { field, .. } if field == "header.frame_id"),
            "{err}"
        );
        let mut bytes = message(false);
        bytes[1] = 3;
        assert_eq!(
            reader().read(&bytes).unwrap_err(),
            CdrError::Encapsulation { bytes: [0, 3] }
        );
    }

    #[test]
    fn schemas_that_cannot_be_walked_are_refused_with_the_line() {
        let parse = |text| MessageDefinition::parse("demo/msg/Loop", text).unwrap_err();
        assert!(matches!(
            parse("Loop[] children\n"),
            SchemaError::TooDeep { line: 1, .. }
        ));
        assert!(matches!(
            parse("int32 a\nMissing b\n"),
            SchemaError::UnknownType { line: 2, ref unknown, .. } if unknown == "demo/Missing"
        ));
        assert!(matches!(
            parse("int32[x] a\n"),
            SchemaError::BadType { line: 1, .. }
        ));
        assert!(matches!(
            parse("int32 a\nint32 a\n"),
            SchemaError::DuplicateField { line: 2, .. }
        ));
        assert!(matches!(
            parse("int32 a\n=====\nint32 b\n"),
            SchemaError::BadSection { line: 3, .. }
        ));
    }

    #[test]
    fn paths_are_checked_when_the_reader_is_made() {
        let definition = MessageDefinition::parse("demo/msg/Sample", SCHEMA).unwrap();
        let err = |path| definition.reader(&[path]).unwrap_err();
        assert!(matches!(
            err("header.frame_id"),
            SchemaError::NotNumeric { .. }
        ));
        assert!(matches!(
            err("inners.value"),
            SchemaError::NotAMessage { .. }
        ));
        assert!(matches!(err("header.seq"), SchemaError::NoSuchField { .. }));
        assert!(matches!(err("pair..x"), SchemaError::EmptyPath { .. }));
        assert!(matches!(err("LIMIT"), SchemaError::NoSuchField { .. }));
    }
}
