//! The take file: writer and reader (layout in `docs/formats/take.md`).
//!
//! Durability comes from the layout rather than from the writer being careful: the file is
//! only ever appended to, every chunk carries its own length and CRC, and each chunk is
//! `sync_data`ed before the next one is started. Whatever a crash leaves at the tail fails
//! its length or CRC check, and the reader stops there with every earlier frame intact.

use super::codec;
use super::{TakeError, TakeHeader};
use crate::grasp::MAX_FINGERS;
use crate::record::{MAX_OBJECTS, TickRecord};
use flate2::Compression;
use flate2::read::DeflateDecoder;
use flate2::write::DeflateEncoder;
use std::fs::{File, OpenOptions};
use std::io::{BufReader, ErrorKind, Read, Write};
use std::path::{Path, PathBuf};

/// First 8 bytes of every take file.
pub const MAGIC: &[u8; 8] = b"GRSPTAKE";
/// Layout version written by this build; readers accept versions up to this one.
pub const FORMAT_VERSION: u32 = 1;
/// First 4 bytes of every chunk: lets a human with a hex dump find chunk boundaries.
const CHUNK_MAGIC: &[u8; 4] = b"CHNK";
/// Magic, frame count, flags, stored length, raw length, CRC32.
const CHUNK_HEADER_BYTES: usize = 24;
/// Chunk flag: the payload is raw deflate (RFC 1951) of the frame bytes.
const FLAG_DEFLATE: u32 = 1;
/// Chunk flag: the end-of-take marker written by [`TakeWriter::finish`] (no frames).
const FLAG_END: u32 = 2;
/// Headers are a few hundred bytes; a larger length field means a corrupt file, and
/// refusing it avoids allocating whatever a flipped bit asks for.
const MAX_HEADER_JSON: u32 = 1 << 20;
/// Keeps a chunk's raw length (≤ ~2.5 kB per frame) well inside its u32 field.
const MAX_CHUNK_FRAMES: usize = 1_000_000;

/// How a [`TakeWriter`] cuts and stores chunks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TakeOptions {
    /// Frames per chunk, i.e. the most a crash can lose. `0` = `rate_hz` frames (one second).
    pub chunk_frames: usize,
    /// Deflate each chunk (fast level). Costs little CPU on the recorder thread and, on
    /// typical takes, roughly halves the file (see the format doc for measured rates).
    pub compress: bool,
}

impl Default for TakeOptions {
    fn default() -> Self {
        Self {
            chunk_frames: 0,
            compress: true,
        }
    }
}

/// Frames, chunks and bytes written so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TakeStats {
    pub frames: u64,
    /// Chunks holding frames (the end marker is not counted).
    pub chunks: u64,
    /// Bytes in the file, header included.
    pub bytes: u64,
}

/// Appends [`TickRecord`]s to a new take file, one `fsync`ed chunk at a time.
///
/// Not for the real-time thread (it does file I/O); see [`super::Recorder`].
pub struct TakeWriter {
    file: File,
    path: PathBuf,
    chunk_frames: usize,
    compress: bool,
    /// Encoded frames of the chunk being assembled.
    pending: Vec<u8>,
    pending_frames: usize,
    /// Reused for the assembled chunk so a steady recording does not allocate per chunk.
    chunk: Vec<u8>,
    stats: TakeStats,
    /// Set after a failed write: the file tail is now undefined, so later chunks would be
    /// unreadable anyway and are refused instead.
    failed: bool,
    finished: bool,
}

impl TakeWriter {
    /// Creates `path` (which must not exist) with default options: one-second deflated chunks.
    pub fn create(path: impl AsRef<Path>, header: &TakeHeader) -> Result<TakeWriter, TakeError> {
        Self::create_with(path, header, TakeOptions::default())
    }

    pub fn create_with(
        path: impl AsRef<Path>,
        header: &TakeHeader,
        options: TakeOptions,
    ) -> Result<TakeWriter, TakeError> {
        let path = path.as_ref().to_path_buf();
        validate_header(header).map_err(|reason| TakeError::InvalidInput {
            path: path.clone(),
            reason: format!("invalid take header: {reason}"),
        })?;
        let json = serde_json::to_vec(header).map_err(|e| TakeError::InvalidInput {
            path: path.clone(),
            reason: format!("take header does not serialise: {e}"),
        })?;
        let chunk_frames = match options.chunk_frames {
            0 => (header.rate_hz.round() as usize).max(1),
            n => n,
        };
        if chunk_frames > MAX_CHUNK_FRAMES {
            return Err(TakeError::InvalidInput {
                path,
                reason: format!(
                    "{chunk_frames} frames per chunk exceeds {MAX_CHUNK_FRAMES} (chunk lengths are u32); use a smaller chunk_frames or rate_hz"
                ),
            });
        }
        let file = match OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(f) => f,
            Err(e) if e.kind() == ErrorKind::AlreadyExists => {
                return Err(TakeError::Exists { path });
            }
            Err(source) => return Err(TakeError::Write { path, source }),
        };
        let mut w = TakeWriter {
            file,
            path,
            chunk_frames,
            compress: options.compress,
            pending: Vec::new(),
            pending_frames: 0,
            chunk: Vec::new(),
            stats: TakeStats::default(),
            failed: false,
            finished: false,
        };
        let mut head = Vec::with_capacity(json.len() + 20);
        head.extend_from_slice(MAGIC);
        head.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        head.extend_from_slice(&(json.len() as u32).to_le_bytes());
        head.extend_from_slice(&json);
        let crc = crc32fast::hash(&head[8..]);
        head.extend_from_slice(&crc.to_le_bytes());
        w.write_synced_bytes(&head)?;
        sync_parent_dir(&w.path);
        Ok(w)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn stats(&self) -> TakeStats {
        self.stats
    }

    pub fn chunk_frames(&self) -> usize {
        self.chunk_frames
    }

    /// Buffers one frame; every `chunk_frames` frames, writes and syncs a chunk.
    pub fn append(&mut self, record: &TickRecord) -> Result<(), TakeError> {
        codec::check_record(record).map_err(|reason| TakeError::InvalidInput {
            path: self.path.clone(),
            reason: format!("record cannot be stored: {reason}"),
        })?;
        codec::encode(record, &mut self.pending);
        self.pending_frames += 1;
        if self.pending_frames >= self.chunk_frames {
            self.write_chunk(0)?;
        }
        Ok(())
    }

    /// Writes the frames buffered so far as a (short) chunk and syncs it, so a crash from
    /// now on loses nothing before this point: called when something went wrong (a device
    /// fault), where the next second is the likeliest to be lost. Nothing when none are.
    pub fn flush(&mut self) -> Result<(), TakeError> {
        if self.pending_frames > 0 {
            self.write_chunk(0)?;
        }
        Ok(())
    }

    /// Writes the buffered frames and the end marker, and syncs the file.
    pub fn finish(mut self) -> Result<TakeStats, TakeError> {
        self.finished = true;
        if self.pending_frames > 0 {
            self.write_chunk(0)?;
        }
        self.write_chunk(FLAG_END)?;
        self.file.sync_all().map_err(|source| TakeError::Write {
            path: self.path.clone(),
            source,
        })?;
        Ok(self.stats)
    }

    fn write_chunk(&mut self, flags: u32) -> Result<(), TakeError> {
        let frames = self.pending_frames as u32;
        let raw_len = self.pending.len() as u32;
        let mut flags = flags;
        self.chunk.clear();
        self.chunk.resize(CHUNK_HEADER_BYTES, 0);
        if self.compress && frames > 0 {
            flags |= FLAG_DEFLATE;
            let mut enc = DeflateEncoder::new(std::mem::take(&mut self.chunk), Compression::fast());
            let written = enc.write_all(&self.pending).and_then(|()| enc.finish());
            self.chunk = written.map_err(|source| TakeError::Write {
                path: self.path.clone(),
                source,
            })?;
        } else {
            self.chunk.extend_from_slice(&self.pending);
        }
        let stored_len = (self.chunk.len() - CHUNK_HEADER_BYTES) as u32;
        let mut fields = [0u8; 16];
        fields[0..4].copy_from_slice(&frames.to_le_bytes());
        fields[4..8].copy_from_slice(&flags.to_le_bytes());
        fields[8..12].copy_from_slice(&stored_len.to_le_bytes());
        fields[12..16].copy_from_slice(&raw_len.to_le_bytes());
        let mut crc = crc32fast::Hasher::new();
        crc.update(&fields);
        crc.update(&self.chunk[CHUNK_HEADER_BYTES..]);
        self.chunk[0..4].copy_from_slice(CHUNK_MAGIC);
        self.chunk[4..20].copy_from_slice(&fields);
        self.chunk[20..24].copy_from_slice(&crc.finalize().to_le_bytes());
        let chunk = std::mem::take(&mut self.chunk);
        let result = self.write_synced_bytes(&chunk);
        self.chunk = chunk;
        result?;
        self.pending.clear();
        self.pending_frames = 0;
        self.stats.frames += u64::from(frames);
        if frames > 0 {
            self.stats.chunks += 1;
        }
        Ok(())
    }

    fn write_synced_bytes(&mut self, bytes: &[u8]) -> Result<(), TakeError> {
        if self.failed {
            return Err(TakeError::Write {
                path: self.path.clone(),
                source: std::io::Error::other("an earlier write to this take failed"),
            });
        }
        let written = self
            .file
            .write_all(bytes)
            .and_then(|()| self.file.flush())
            .and_then(|()| self.file.sync_data());
        if let Err(source) = written {
            self.failed = true;
            return Err(TakeError::Write {
                path: self.path.clone(),
                source,
            });
        }
        self.stats.bytes += bytes.len() as u64;
        Ok(())
    }
}

impl Drop for TakeWriter {
    /// A writer dropped without `finish` (an early return, a panic unwinding) still saves its
    /// buffered frames; the take then reads as truncated, which is what it is.
    fn drop(&mut self) {
        if !self.finished && !self.failed && self.pending_frames > 0 {
            let _ = self.write_chunk(0);
        }
    }
}

/// Makes the new file's directory entry durable too (a power cut right after creation could
/// otherwise lose the whole file). Best effort: not every filesystem allows it.
fn sync_parent_dir(path: &Path) {
    #[cfg(unix)]
    if let Some(dir) = path.parent() {
        let dir = if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        };
        if let Ok(d) = File::open(dir) {
            let _ = d.sync_all();
        }
    }
}

fn validate_header(h: &TakeHeader) -> Result<(), String> {
    if h.fingers == 0 || h.fingers > MAX_FINGERS {
        return Err(format!(
            "fingers = {} (must be 1..={MAX_FINGERS})",
            h.fingers
        ));
    }
    if !(h.rate_hz.is_finite() && h.rate_hz > 0.0) {
        return Err(format!("rate_hz = {} (must be finite and > 0)", h.rate_hz));
    }
    if h.objects.len() > MAX_OBJECTS {
        return Err(format!(
            "{} objects (at most {MAX_OBJECTS})",
            h.objects.len()
        ));
    }
    if !h.created_unix_s.is_finite() || h.objects.iter().any(|o| !o.mass_kg.is_finite()) {
        return Err("non-finite created_unix_s or mass_kg (JSON cannot hold it)".into());
    }
    Ok(())
}

/// A whole take in memory: what [`Take::open`] recovered.
#[derive(Clone, Debug)]
pub struct Take {
    pub header: TakeHeader,
    /// Every frame of every intact chunk, in recording order.
    pub frames: Vec<TickRecord>,
    /// The file did not end with the end marker after intact chunks: it was cut off (crash,
    /// kill, full disk) or damaged. `frames` holds everything before the damage.
    pub truncated: bool,
}

impl Take {
    /// Reads a take file. A damaged tail is not an error (see [`Take::truncated`]); a file that
    /// is not a take, is from a newer graspxr or has a damaged header is.
    pub fn open(path: impl AsRef<Path>) -> Result<Take, TakeError> {
        TakeReader::open(path)?.read_all()
    }

    /// Reads a take from any byte stream; `path` only names it in errors.
    pub fn read_from<R: Read>(reader: R, path: impl Into<PathBuf>) -> Result<Take, TakeError> {
        TakeReader::new(reader, path)?.read_all()
    }

    /// Time from the first to the last frame, seconds (0 for fewer than two frames).
    pub fn duration_s(&self) -> f64 {
        match (self.frames.first(), self.frames.last()) {
            (Some(a), Some(b)) => b.time_s - a.time_s,
            _ => 0.0,
        }
    }
}

/// Streams a take chunk by chunk, for takes too long to hold in memory.
pub struct TakeReader<R> {
    reader: R,
    path: PathBuf,
    header: TakeHeader,
    done: bool,
    truncated: bool,
    stored: Vec<u8>,
    raw: Vec<u8>,
}

impl TakeReader<BufReader<File>> {
    pub fn open(path: impl AsRef<Path>) -> Result<Self, TakeError> {
        let path = path.as_ref();
        let file = File::open(path).map_err(|source| TakeError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::new(BufReader::with_capacity(1 << 16, file), path)
    }
}

impl<R: Read> TakeReader<R> {
    /// Reads and checks the header; chunks are read by [`Self::next_chunk`].
    pub fn new(mut reader: R, path: impl Into<PathBuf>) -> Result<Self, TakeError> {
        let path = path.into();
        let header = read_header(&mut reader, &path)?;
        Ok(Self {
            reader,
            path,
            header,
            done: false,
            truncated: false,
            stored: Vec::new(),
            raw: Vec::new(),
        })
    }

    pub fn header(&self) -> &TakeHeader {
        &self.header
    }

    /// Whether reading stopped at a cut-off or damaged chunk (meaningful once
    /// [`Self::next_chunk`] has returned `Ok(false)`).
    pub fn truncated(&self) -> bool {
        self.truncated
    }

    /// Appends the next intact chunk's frames to `out`; `Ok(false)` when there are no more
    /// (end marker, end of file, or a damaged chunk, which sets [`Self::truncated`]).
    /// Errors only for I/O failures other than the file ending.
    pub fn next_chunk(&mut self, out: &mut Vec<TickRecord>) -> Result<bool, TakeError> {
        if self.done {
            return Ok(false);
        }
        match self.read_chunk(out) {
            Ok(Chunk::Frames) => Ok(true),
            Ok(Chunk::End) => {
                self.done = true;
                Ok(false)
            }
            Ok(Chunk::Damaged) => {
                self.done = true;
                self.truncated = true;
                Ok(false)
            }
            Err(source) => {
                self.done = true;
                Err(TakeError::Read {
                    path: self.path.clone(),
                    source,
                })
            }
        }
    }

    pub fn read_all(mut self) -> Result<Take, TakeError> {
        let mut frames = Vec::new();
        while self.next_chunk(&mut frames)? {}
        Ok(Take {
            header: self.header,
            frames,
            truncated: self.truncated,
        })
    }

    fn read_chunk(&mut self, out: &mut Vec<TickRecord>) -> std::io::Result<Chunk> {
        let mut head = [0u8; CHUNK_HEADER_BYTES];
        if read_full(&mut self.reader, &mut head)? < CHUNK_HEADER_BYTES {
            // A clean end of file without the end marker is a cut-off take too.
            return Ok(Chunk::Damaged);
        }
        let field = |i: usize| u32::from_le_bytes([head[i], head[i + 1], head[i + 2], head[i + 3]]);
        let (frames, flags, stored_len, raw_len, crc) =
            (field(4), field(8), field(12), field(16), field(20));
        if &head[0..4] != CHUNK_MAGIC || flags & !(FLAG_DEFLATE | FLAG_END) != 0 {
            return Ok(Chunk::Damaged);
        }
        self.stored.clear();
        let got = (&mut self.reader)
            .take(u64::from(stored_len))
            .read_to_end(&mut self.stored)?;
        if got < stored_len as usize {
            return Ok(Chunk::Damaged);
        }
        let mut hasher = crc32fast::Hasher::new();
        hasher.update(&head[4..20]);
        hasher.update(&self.stored);
        if hasher.finalize() != crc {
            return Ok(Chunk::Damaged);
        }
        if flags & FLAG_END != 0 {
            return Ok(if frames == 0 && stored_len == 0 {
                Chunk::End
            } else {
                Chunk::Damaged
            });
        }
        let raw: &[u8] = if flags & FLAG_DEFLATE != 0 {
            self.raw.clear();
            let limit = u64::from(raw_len) + 1;
            let inflated = DeflateDecoder::new(&self.stored[..])
                .take(limit)
                .read_to_end(&mut self.raw);
            if inflated.is_err() {
                return Ok(Chunk::Damaged);
            }
            &self.raw
        } else {
            &self.stored
        };
        if raw.len() != raw_len as usize {
            return Ok(Chunk::Damaged);
        }
        let start = out.len();
        let mut cursor = raw;
        for _ in 0..frames {
            match codec::decode(&mut cursor) {
                Some(r) => out.push(r),
                None => {
                    out.truncate(start);
                    return Ok(Chunk::Damaged);
                }
            }
        }
        if !cursor.is_empty() {
            out.truncate(start);
            return Ok(Chunk::Damaged);
        }
        Ok(Chunk::Frames)
    }
}

enum Chunk {
    Frames,
    End,
    Damaged,
}

/// Reads until `buf` is full or the stream ends; returns how many bytes were read.
fn read_full(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

fn read_header(r: &mut impl Read, path: &Path) -> Result<TakeHeader, TakeError> {
    let io = |source| TakeError::Read {
        path: path.to_path_buf(),
        source,
    };
    let corrupt = |reason: &str| TakeError::CorruptHeader {
        path: path.to_path_buf(),
        reason: reason.to_owned(),
    };
    let cut = "the file ends inside the header; it was cut off before recording started";
    let mut fixed = [0u8; 16];
    let got = read_full(r, &mut fixed).map_err(io)?;
    let magic_len = got.min(MAGIC.len());
    if got == 0 {
        return Err(TakeError::NotATake {
            path: path.to_path_buf(),
            reason: "the file is empty".into(),
        });
    }
    if fixed[..magic_len] != MAGIC[..magic_len] {
        return Err(TakeError::NotATake {
            path: path.to_path_buf(),
            reason: "it does not start with GRSPTAKE".into(),
        });
    }
    if got < 12 {
        return Err(corrupt(cut));
    }
    let version = u32::from_le_bytes([fixed[8], fixed[9], fixed[10], fixed[11]]);
    if version > FORMAT_VERSION {
        return Err(TakeError::NewerVersion {
            path: path.to_path_buf(),
            found: version,
            supported: FORMAT_VERSION,
        });
    }
    if version == 0 {
        return Err(corrupt("format version 0 does not exist"));
    }
    if got < 16 {
        return Err(corrupt(cut));
    }
    let len = u32::from_le_bytes([fixed[12], fixed[13], fixed[14], fixed[15]]);
    if len > MAX_HEADER_JSON {
        return Err(corrupt(&format!(
            "header length {len} exceeds {MAX_HEADER_JSON} bytes"
        )));
    }
    let mut json = vec![0u8; len as usize + 4];
    if read_full(r, &mut json).map_err(io)? < json.len() {
        return Err(corrupt(cut));
    }
    let (json, crc_bytes) = json.split_at(len as usize);
    let stored_crc = u32::from_le_bytes([crc_bytes[0], crc_bytes[1], crc_bytes[2], crc_bytes[3]]);
    let mut hasher = crc32fast::Hasher::new();
    hasher.update(&fixed[8..16]);
    hasher.update(json);
    if hasher.finalize() != stored_crc {
        return Err(corrupt("header checksum mismatch"));
    }
    let header: TakeHeader = serde_json::from_slice(json)
        .map_err(|e| corrupt(&format!("header JSON does not parse: {e}")))?;
    validate_header(&header).map_err(|e| corrupt(&e))?;
    Ok(header)
}
