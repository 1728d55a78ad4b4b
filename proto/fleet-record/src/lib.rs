//! MCAP recordings of what a robot and its planner saw and did.
//!
//! A recording is one MCAP file, or a numbered series of them when it is rotated by size
//! (`run.mcap`, `run-0001.mcap`, ...; each file stands alone, with its own schemas and
//! channels). Messages are ROS 2 types in CDR with `ros2msg` schemas (profile `ros2`), so
//! Foxglove, `ros2 bag` and the `mcap` readers open them without this project; the plan step's
//! decision is JSON with a JSON schema. Chunks are zstd-compressed. Log and publish times are
//! the stamp of what the message describes (the robot's clock or the simulation's), ns.
//!
//! [`ros`] turns the project's own types into the ROS messages the channels carry, and
//! [`read`] reads a file back.

pub mod read;
pub mod ros;

use mcap::records::MessageHeader;
use mcap::{Compression, WriteOptions, Writer};
use ros_msgs::cdr::CdrMessage;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// Why a recording could not be written, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("cannot create the recording {path}: {source} (is the folder there and writable?)")]
    Create {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot write the recording {path}: {source}")]
    Write {
        path: PathBuf,
        source: mcap::McapError,
    },
    #[error("cannot write a message of {topic} as JSON: {reason}")]
    Json { topic: String, reason: String },
    #[error("no ros2msg schema for {type_name}: ros_msgs::schema does not define it")]
    NoSchema { type_name: &'static str },
    #[error("a recording's files must be a positive number of MiB, got {mib}")]
    MaxSize { mib: f64 },
}

/// How a recording is written.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RecordOptions {
    /// Start a new file once the current one holds this many bytes; `None`: one file.
    pub max_file_bytes: Option<u64>,
}

impl RecordOptions {
    /// Files of at most `mib` MiB each (`--record-max-mib`); refused unless a positive number.
    pub fn of_mib(mib: f64) -> Result<Self, RecordError> {
        if !(mib.is_finite() && mib > 0.0) {
            return Err(RecordError::MaxSize { mib });
        }
        Ok(Self {
            max_file_bytes: Some((mib * 1024.0 * 1024.0) as u64),
        })
    }
}

/// The chunk size: small enough that rotation by size lands within a chunk of the limit.
const CHUNK_BYTES: u64 = 256 * 1024;

/// The chunk size for files of at most `max_file_bytes`: [`CHUNK_BYTES`], or a quarter of a
/// smaller limit, so that a small limit still rotates within a quarter of itself (chunks are
/// counted when written whole).
fn chunk_bytes(max_file_bytes: Option<u64>) -> u64 {
    max_file_bytes.map_or(CHUNK_BYTES, |max| (max / 4).clamp(1024, CHUNK_BYTES))
}

/// A `Write + Seek` that counts what reached the file, for rotation by size.
struct Counted {
    inner: BufWriter<File>,
    /// Shared with the [`OpenFile`]: mcap's writer does not lend its sink.
    position: Arc<AtomicU64>,
}

impl Write for Counted {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.position.fetch_add(n as u64, Ordering::Relaxed);
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

impl Seek for Counted {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        let at = self.inner.seek(pos)?;
        self.position.store(at, Ordering::Relaxed);
        Ok(at)
    }
}

/// One open file of the recording.
struct OpenFile {
    path: PathBuf,
    writer: Writer<Counted>,
    schemas: HashMap<&'static str, u16>,
    channels: HashMap<String, u16>,
    sequence: u32,
    /// Bytes that reached the file so far (chunks are written whole).
    position: Arc<AtomicU64>,
}

impl OpenFile {
    fn create(path: PathBuf, chunk_bytes: u64) -> Result<Self, RecordError> {
        let file = File::create(&path).map_err(|source| RecordError::Create {
            path: path.clone(),
            source,
        })?;
        let position = Arc::new(AtomicU64::new(0));
        let counted = Counted {
            inner: BufWriter::new(file),
            position: position.clone(),
        };
        let writer = WriteOptions::new()
            .profile("ros2")
            .library(concat!("fleet-record/", env!("CARGO_PKG_VERSION")))
            .compression(Some(Compression::Zstd))
            .compression_level(1)
            .chunk_size(Some(chunk_bytes))
            .create(counted)
            .map_err(|source| RecordError::Write {
                path: path.clone(),
                source,
            })?;
        Ok(Self {
            path,
            writer,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            sequence: 0,
            position,
        })
    }

    /// The channel of `topic`, added with its schema on first use.
    fn channel(
        &mut self,
        topic: &str,
        schema: (&'static str, &'static str, &dyn Fn() -> Option<String>),
        message_encoding: &str,
    ) -> Result<u16, RecordError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let (name, encoding, text) = schema;
        let schema_id = match self.schemas.get(name) {
            Some(&id) => id,
            None => {
                let data = text().ok_or(RecordError::NoSchema { type_name: name })?;
                let id = self
                    .writer
                    .add_schema(name, encoding, data.as_bytes())
                    .map_err(|source| RecordError::Write {
                        path: self.path.clone(),
                        source,
                    })?;
                self.schemas.insert(name, id);
                id
            }
        };
        // rosbag2's ros2 profile: the QoS the publisher offered, as YAML; none is known here.
        let metadata = BTreeMap::from([("offered_qos_profiles".to_owned(), String::new())]);
        let id = self
            .writer
            .add_channel(schema_id, topic, message_encoding, &metadata)
            .map_err(|source| RecordError::Write {
                path: self.path.clone(),
                source,
            })?;
        self.channels.insert(topic.to_owned(), id);
        Ok(id)
    }

    fn write(&mut self, channel_id: u16, time_ns: u64, data: &[u8]) -> Result<(), RecordError> {
        let header = MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        self.sequence = self.sequence.wrapping_add(1);
        let path = self.path.clone();
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|source| RecordError::Write { path, source })
    }

    fn finish(mut self) -> Result<PathBuf, RecordError> {
        let path = self.path.clone();
        self.writer.finish().map_err(|source| RecordError::Write {
            path: path.clone(),
            source,
        })?;
        let mut counted = self.writer.into_inner();
        counted.flush().map_err(|source| RecordError::Write {
            path: path.clone(),
            source: mcap::McapError::Io(source),
        })?;
        Ok(path)
    }
}

/// A recording being written. Dropping it without [`Recording::finish`] leaves the current
/// file without its summary (readers recover its messages by scanning, but it is best
/// finished).
pub struct Recording {
    first_path: PathBuf,
    options: RecordOptions,
    current: Option<OpenFile>,
    files: Vec<PathBuf>,
    messages: u64,
}

impl std::fmt::Debug for Recording {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recording")
            .field("first_path", &self.first_path)
            .field("files", &self.files.len())
            .field("messages", &self.messages)
            .finish()
    }
}

impl Recording {
    /// Starts a recording at `path` (its rotated files beside it, numbered).
    pub fn create(path: &Path, options: RecordOptions) -> Result<Self, RecordError> {
        let current = Some(OpenFile::create(
            path.to_path_buf(),
            chunk_bytes(options.max_file_bytes),
        )?);
        Ok(Self {
            first_path: path.to_path_buf(),
            options,
            current,
            files: Vec::new(),
            messages: 0,
        })
    }

    /// The `index`-th file of the series: `run.mcap`, then `run-0001.mcap`, ...
    fn nth_path(&self, index: usize) -> PathBuf {
        if index == 0 {
            return self.first_path.clone();
        }
        let stem = self
            .first_path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "recording".into());
        self.first_path
            .with_file_name(format!("{stem}-{index:04}.mcap"))
    }

    fn file(&mut self) -> Result<&mut OpenFile, RecordError> {
        let full = match (&self.current, self.options.max_file_bytes) {
            (Some(f), Some(max)) => f.position.load(Ordering::Relaxed) >= max,
            _ => false,
        };
        if full {
            if let Some(done) = self.current.take() {
                self.files.push(done.finish()?);
            }
        }
        if self.current.is_none() {
            let path = self.nth_path(self.files.len());
            self.current = Some(OpenFile::create(
                path,
                chunk_bytes(self.options.max_file_bytes),
            )?);
        }
        Ok(self.current.as_mut().expect("opened above"))
    }

    /// Writes `msg` on `topic` at `time_ns`.
    pub fn write_ros<M: CdrMessage>(
        &mut self,
        topic: &str,
        time_ns: u64,
        msg: &M,
    ) -> Result<(), RecordError> {
        let bytes = msg.encode();
        let file = self.file()?;
        let schema = || ros_msgs::schema::ros2msg(M::TYPE_NAME);
        let id = file.channel(topic, (M::TYPE_NAME, "ros2msg", &schema), "cdr")?;
        file.write(id, time_ns, &bytes)?;
        self.messages += 1;
        Ok(())
    }

    /// Writes `value` as JSON on `topic` at `time_ns`, its channel described by the JSON
    /// schema `json_schema` named `schema_name`.
    pub fn write_json<T: serde::Serialize>(
        &mut self,
        topic: &str,
        schema_name: &'static str,
        json_schema: &'static str,
        time_ns: u64,
        value: &T,
    ) -> Result<(), RecordError> {
        let bytes = serde_json::to_vec(value).map_err(|e| RecordError::Json {
            topic: topic.to_owned(),
            reason: e.to_string(),
        })?;
        let file = self.file()?;
        let id = file.channel(
            topic,
            (schema_name, "jsonschema", &|| Some(json_schema.to_owned())),
            "json",
        )?;
        file.write(id, time_ns, &bytes)?;
        self.messages += 1;
        Ok(())
    }

    /// How many messages have been written.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Ends the recording: the files written, in order.
    pub fn finish(mut self) -> Result<Vec<PathBuf>, RecordError> {
        if let Some(f) = self.current.take() {
            self.files.push(f.finish()?);
        }
        Ok(std::mem::take(&mut self.files))
    }
}
