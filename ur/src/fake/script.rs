//! The URScript the fake controller understands: the subset [`crate::urscript`] writes — one
//! `def name():` … `end` program of `movej`, `stopj` and `write_output_integer_register` — and
//! nothing else, so a driver that sends anything more is caught by its tests.

use crate::kinematics::Joints;
use crate::variables::REGISTERS;

/// One statement of a program.
#[derive(Debug, Clone, PartialEq)]
pub enum Statement {
    /// `movej([q1, …, q6], a=…, v=…)`: to joints `q` at joint acceleration `a` and speed `v`.
    MoveJ {
        /// Where to.
        q: Joints,
        /// rad/s².
        a: f64,
        /// rad/s.
        v: f64,
    },
    /// `stopj(a)`: stop the arm, decelerating at `a` (the fake stops it at once).
    StopJ {
        /// rad/s².
        a: f64,
    },
    /// `write_output_integer_register(n, value)`.
    WriteRegister {
        /// 0-47.
        register: usize,
        /// What to write.
        value: i32,
    },
}

/// A program as the controller received it.
#[derive(Debug, Clone, PartialEq)]
pub struct Program {
    /// Its `def` name.
    pub name: String,
    /// Its statements, in order.
    pub body: Vec<Statement>,
}

/// Why text is not a program of the subset; the line is 1-based.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("URScript line {line}: {what}")]
pub struct SyntaxError {
    /// Where.
    pub line: usize,
    /// What is wrong.
    pub what: String,
}

/// Where a complete program ends in `buffer` (just past its `end` line), if one has arrived.
pub fn complete(buffer: &str) -> Option<usize> {
    let mut offset = 0;
    for line in buffer.split_inclusive('\n') {
        offset += line.len();
        if line.ends_with('\n') && line.trim() == "end" {
            return Some(offset);
        }
    }
    None
}

/// Parses one program.
pub fn parse(text: &str) -> Result<Program, SyntaxError> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(n, l)| (n + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let (first, head) = lines.next().ok_or(SyntaxError {
        line: 1,
        what: "no program".into(),
    })?;
    let name = head
        .strip_prefix("def ")
        .and_then(|rest| rest.strip_suffix("():"))
        .filter(|name| {
            !name.is_empty()
                && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                && !name.starts_with(|c: char| c.is_ascii_digit())
        })
        .ok_or_else(|| error(first, format!("expected `def name():`, found {head:?}")))?;
    let mut body = Vec::new();
    for (line, text) in lines.by_ref() {
        if text == "end" {
            return match lines.next() {
                None => Ok(Program {
                    name: name.into(),
                    body,
                }),
                Some((line, extra)) => Err(error(line, format!("{extra:?} after `end`"))),
            };
        }
        body.push(statement(text).map_err(|what| error(line, what))?);
    }
    Err(error(
        text.lines().count(),
        format!("`def {name}():` has no `end`"),
    ))
}

fn error(line: usize, what: String) -> SyntaxError {
    SyntaxError { line, what }
}

fn statement(text: &str) -> Result<Statement, String> {
    let (function, args) = text
        .strip_suffix(')')
        .and_then(|t| t.split_once('('))
        .ok_or_else(|| format!("{text:?} is not a call"))?;
    match function.trim() {
        "movej" => {
            let (q, rest) = args
                .trim()
                .strip_prefix('[')
                .and_then(|t| t.split_once(']'))
                .ok_or("movej needs a joint vector [q1, …, q6]")?;
            let q: Vec<f64> = q.split(',').map(number).collect::<Result<_, _>>()?;
            let q = Joints::try_from(q.as_slice())
                .map_err(|_| format!("movej needs 6 joints, got {}", q.len()))?;
            let (mut a, mut v) = (None, None);
            for keyword in rest.split(',').map(str::trim).filter(|k| !k.is_empty()) {
                match keyword.split_once('=').map(|(k, x)| (k.trim(), x)) {
                    Some(("a", x)) => a = Some(number(x)?),
                    Some(("v", x)) => v = Some(number(x)?),
                    _ => return Err(format!("movej: unexpected argument {keyword:?}")),
                }
            }
            Ok(Statement::MoveJ {
                q,
                // URScript's defaults.
                a: a.unwrap_or(1.4),
                v: v.unwrap_or(1.05),
            })
        }
        "stopj" => Ok(Statement::StopJ { a: number(args)? }),
        "write_output_integer_register" => {
            let (register, value) = args
                .split_once(',')
                .ok_or("write_output_integer_register takes a register and a value")?;
            let register: usize = register
                .trim()
                .parse()
                .ok()
                .filter(|&r| r < REGISTERS)
                .ok_or_else(|| format!("output integer register {register:?} is not 0-47"))?;
            let value = value
                .trim()
                .parse()
                .map_err(|_| format!("{value:?} is not an integer"))?;
            Ok(Statement::WriteRegister { register, value })
        }
        other => Err(format!("the fake does not run {other:?}")),
    }
}

fn number(text: &str) -> Result<f64, String> {
    text.trim()
        .parse::<f64>()
        .ok()
        .filter(|x| x.is_finite())
        .ok_or_else(|| format!("{text:?} is not a finite number"))
}
