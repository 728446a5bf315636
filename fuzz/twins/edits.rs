//! Edits of a valid file as proptest strategies: the byte- and line-level mutations the fuzz
//! targets make, for the proptest twins that `cargo test` runs where nightly is absent. Each twin
//! includes this file as a module (`#[path = "../../fuzz/twins/edits.rs"]`), so the three crates
//! of the parsers share one copy without a crate between them.

use proptest::prelude::*;
use proptest::sample::Index;

/// One edit of a file's bytes or lines.
#[derive(Debug, Clone)]
pub enum Edit {
    /// Cut the file at a byte.
    Truncate(Index),
    /// Flip bits of a byte.
    Flip(Index, u8),
    /// Insert a byte.
    Insert(Index, u8),
    /// Repeat a line.
    DuplicateLine(Index),
    /// Remove a line.
    DropLine(Index),
}

/// One to four edits of any kind.
pub fn edits() -> impl Strategy<Value = Vec<Edit>> {
    let edit = prop_oneof![
        any::<Index>().prop_map(Edit::Truncate),
        (any::<Index>(), 1..=u8::MAX).prop_map(|(at, mask)| Edit::Flip(at, mask)),
        (any::<Index>(), any::<u8>()).prop_map(|(at, byte)| Edit::Insert(at, byte)),
        any::<Index>().prop_map(Edit::DuplicateLine),
        any::<Index>().prop_map(Edit::DropLine),
    ];
    prop::collection::vec(edit, 1..=4)
}

/// `text` with `edits` applied in order.
pub fn apply(text: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut out = text.to_vec();
    for edit in edits {
        match edit {
            Edit::Truncate(at) => out.truncate(at.index(out.len() + 1)),
            Edit::Flip(at, mask) => {
                if let Some(i) = (!out.is_empty()).then(|| at.index(out.len())) {
                    out[i] ^= mask;
                }
            }
            Edit::Insert(at, byte) => out.insert(at.index(out.len() + 1), *byte),
            Edit::DuplicateLine(at) | Edit::DropLine(at) => {
                let mut lines: Vec<Vec<u8>> = out
                    .split_inclusive(|&b| b == b'\n')
                    .map(<[u8]>::to_vec)
                    .collect();
                if lines.is_empty() {
                    continue;
                }
                let i = at.index(lines.len());
                if matches!(edit, Edit::DuplicateLine(_)) {
                    lines.insert(i, lines[i].clone());
                } else {
                    lines.remove(i);
                }
                out = lines.concat();
            }
        }
    }
    out
}

/// Field values that break a parser which trusts numbers: not numbers, not finite, beyond `f64`
/// or the integer types, negative, empty.
pub const HOSTILE_VALUES: [&str; 14] = [
    "NaN",
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e400",
    "-1",
    "-0",
    "0",
    "",
    "18446744073709551616",
    "-9223372036854775809",
    "abc",
];
