//! An MCAP file's records in file order, each with the byte offset where it starts, chunks opened.
//!
//! The `mcap` crate parses the records a rosbag's streams need and decompresses chunks (none,
//! zstd, lz4); the framing
//! around them (magic, then `opcode u8, length u64 LE, body` records, a footer, magic again) is
//! walked here, so that an error can say where in the file it is: a damaged rosbag is reported as
//! the file and the offset, which a person can then look at with a hex viewer or `mcap doctor`.

use mcap::records::{Record, op};
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

/// The first and last eight bytes of every MCAP file.
const MAGIC: &[u8] = mcap::MAGIC;

/// Bytes of a record's opcode and length.
const RECORD_HEADER: usize = 9;

/// The records a rosbag's streams are read from, the metadata that marks an exported session, and
/// the footer that ends the file. The others (header, indexes, statistics, attachments) are
/// stepped over unparsed: nothing in them is needed, and the `mcap` crate's parser panics on some
/// damaged attachments.
const USED: [u8; 6] = [
    op::FOOTER,
    op::SCHEMA,
    op::CHANNEL,
    op::MESSAGE,
    op::CHUNK,
    op::METADATA,
];

/// Largest uncompressed chunk accepted, bytes. Recorders write chunks of a few MiB at most; a
/// larger size is a damaged header, and the decompressor would allocate it before reading a byte.
const MAX_CHUNK_BYTES: u64 = 64 << 20;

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

/// Calls `visit` with every record of `bytes` that [`USED`] lists and the offset it starts at (a
/// chunk's records get the chunk's offset), in file order, through the closing magic; stops at the first record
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
        if !USED.contains(&opcode) {
            offset += RECORD_HEADER + length as usize;
            continue;
        }
        let record = mcap::parse_record(opcode, body).map_err(|e| {
            WalkError::Damage(Damage::at(offset, format!("record 0x{opcode:02x}: {e}")))
        })?;
        let is_footer = matches!(record, Record::Footer(_));
        if let Record::Chunk { header, data } = record {
            if let Some(reason) = implausible_size(&header, data.len()) {
                return Err(WalkError::Damage(Damage::at(offset, reason)));
            }
            visit_chunk(&rest[..RECORD_HEADER + length as usize], offset, &mut visit)?;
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

/// Calls `visit` with the records inside one chunk record (`bytes`, its opcode and length
/// included), all at the chunk's `offset`. A chunk with a CRC is decompressed and checked against
/// it before its first record is visited, so a damaged chunk gives none of its records as data
/// (one without a CRC is checked record by record, and an error anywhere still fails the walk);
/// no record longer than [`MAX_CHUNK_BYTES`] is allocated for.
fn visit_chunk<E>(
    bytes: &[u8],
    offset: usize,
    visit: &mut impl FnMut(u64, Record<'_>) -> Result<(), E>,
) -> Result<(), WalkError<E>> {
    let damage = |e: mcap::McapError| WalkError::Damage(Damage::at(offset, format!("chunk: {e}")));
    let options = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_prevalidate_chunk_crcs(true)
        .with_record_length_limit(MAX_CHUNK_BYTES as usize);
    let mut reader = LinearReader::new_with_options(options);
    let mut unread = bytes;
    while let Some(event) = reader.next_event() {
        match event.map_err(damage)? {
            LinearReadEvent::ReadRequest(need) => {
                let n = need.min(unread.len());
                reader.insert(n).copy_from_slice(&unread[..n]);
                reader.notify_read(n);
                unread = &unread[n..];
            }
            LinearReadEvent::Record { data, opcode } if USED.contains(&opcode) => {
                let record = mcap::parse_record(opcode, data).map_err(damage)?;
                visit(offset as u64, record).map_err(WalkError::Visit)?;
            }
            LinearReadEvent::Record { .. } => {}
        }
    }
    Ok(())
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
