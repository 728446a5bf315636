//! An MCAP file's records in file order, each with the byte offset where it starts, chunks opened.
//!
//! The `mcap` crate parses each record and decompresses chunks (none, zstd, lz4); the framing
//! around them (magic, then `opcode u8, length u64 LE, body` records, a footer, magic again) is
//! walked here, so that an error can say where in the file it is: a damaged rosbag is reported as
//! the file and the offset, which a person can then look at with a hex viewer or `mcap doctor`.

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

/// The first and last eight bytes of every MCAP file.
const MAGIC: &[u8] = mcap::MAGIC;

/// Bytes of a record's opcode and length.
const RECORD_HEADER: usize = 9;

/// Largest uncompressed chunk accepted, bytes. rosbag2 writes chunks of under a MiB by default;
/// a size far beyond this is a damaged header, which would otherwise be allocated.
const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// Where a file stops being an MCAP file, and how.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Damage {
    /// Byte offset of the record (or of the chunk holding it) that could not be read.
    pub offset: u64,
    /// What is wrong there.
    pub reason: String,
}

impl Damage {
    fn at(offset: usize, reason: impl Into<String>) -> Self {
        Self {
            offset: offset as u64,
            reason: reason.into(),
        }
    }
}

/// Calls `visit` with every record of `bytes` and the offset it starts at (a chunk's records
/// get the chunk's offset), in file order, through the closing magic; stops at the first record
/// that cannot be read, or at the first error `visit` returns.
pub fn walk<E>(
    bytes: &[u8],
    mut visit: impl FnMut(u64, Record<'_>) -> Result<(), E>,
) -> Result<(), WalkError<E>> {
    if !bytes.starts_with(MAGIC) {
        return Err(WalkError::Damage(Damage::at(
            0,
            "not an MCAP file (no magic bytes at its start)",
        )));
    }
    let mut offset = MAGIC.len();
    loop {
        let rest = &bytes[offset..];
        if rest.is_empty() {
            return Err(WalkError::Damage(Damage::at(
                offset,
                "the file ends without a footer (truncated?)",
            )));
        }
        if rest.len() < RECORD_HEADER {
            return Err(WalkError::Damage(Damage::at(
                offset,
                format!(
                    "the file ends inside a record header ({} bytes left; truncated?)",
                    rest.len()
                ),
            )));
        }
        let opcode = rest[0];
        let length = u64::from_le_bytes(rest[1..RECORD_HEADER].try_into().expect("eight bytes"));
        let available = (rest.len() - RECORD_HEADER) as u64;
        if length > available {
            return Err(WalkError::Damage(Damage::at(
                offset,
                format!(
                    "a record of {length} bytes, but the file has {available} after its header (truncated?)"
                ),
            )));
        }
        let body = &rest[RECORD_HEADER..RECORD_HEADER + length as usize];
        let record = mcap::parse_record(opcode, body).map_err(|e| {
            WalkError::Damage(Damage::at(offset, format!("record 0x{opcode:02x}: {e}")))
        })?;
        let is_footer = matches!(record, Record::Footer(_));
        if let Record::Chunk { header, data } = record {
            if let Some(reason) = implausible_size(&header, data.len()) {
                return Err(WalkError::Damage(Damage::at(offset, reason)));
            }
            let records = chunk_records(&rest[..RECORD_HEADER + length as usize])
                .map_err(|e| WalkError::Damage(Damage::at(offset, format!("chunk: {e}"))))?;
            for inner in records {
                visit(offset as u64, inner).map_err(WalkError::Visit)?;
            }
        } else {
            visit(offset as u64, record).map_err(WalkError::Visit)?;
        }
        offset += RECORD_HEADER + length as usize;
        if is_footer {
            return match &bytes[offset..] {
                tail if tail == MAGIC => Ok(()),
                tail if MAGIC.starts_with(tail) => Err(WalkError::Damage(Damage::at(
                    offset,
                    "the file ends inside its closing magic (truncated?)",
                ))),
                _ => Err(WalkError::Damage(Damage::at(
                    offset,
                    "no closing magic after the footer",
                ))),
            };
        }
    }
}

/// The records inside one chunk record (`bytes`, its opcode and length included), read whole and
/// checked against the chunk's CRC before any is returned, so that a damaged chunk gives none of
/// its records as data; no record longer than [`MAX_CHUNK_BYTES`] is allocated for.
fn chunk_records(bytes: &[u8]) -> Result<Vec<Record<'static>>, mcap::McapError> {
    let options = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_prevalidate_chunk_crcs(true)
        .with_record_length_limit(MAX_CHUNK_BYTES as usize);
    let mut reader = LinearReader::new_with_options(options);
    let mut unread = bytes;
    let mut records = Vec::new();
    while let Some(event) = reader.next_event() {
        match event? {
            LinearReadEvent::ReadRequest(need) => {
                let n = need.min(unread.len());
                reader.insert(n).copy_from_slice(&unread[..n]);
                reader.notify_read(n);
                unread = &unread[n..];
            }
            LinearReadEvent::Record { data, opcode } => {
                records.push(mcap::parse_record(opcode, data)?.into_owned());
            }
        }
    }
    Ok(records)
}

/// Why a chunk's stated uncompressed size cannot be right, if it cannot: the decompressor
/// allocates that size before it reads a byte, so a damaged header must not reach it.
fn implausible_size(header: &mcap::records::ChunkHeader, compressed: usize) -> Option<String> {
    let size = header.uncompressed_size;
    if header.compression.is_empty() && size != compressed as u64 {
        Some(format!(
            "an uncompressed chunk of {compressed} bytes claims {size}"
        ))
    } else if size > MAX_CHUNK_BYTES {
        Some(format!(
            "a chunk claims {size} bytes uncompressed, more than the {MAX_CHUNK_BYTES} this reader accepts"
        ))
    } else {
        None
    }
}

/// Why [`walk`] stopped early.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum WalkError<E> {
    /// The file is damaged there.
    Damage(Damage),
    /// The visitor refused a record.
    Visit(E),
}
