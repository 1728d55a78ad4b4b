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
//!
//! What writes the messages is a [`Sink`]: a [`Recording`] (MCAP files) or anything else that
//! takes channels of the same kind, such as `planner-server`'s live Foxglove server.
//! [`Sinks`] encodes each message once and gives it to every sink it holds.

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

/// A channel as a sink declares it on first use: its topic, how its messages and its schema
/// are encoded, and whether a late reader should get its last message (ROS's "transient
/// local": a recording repeats it at the start of each rotated file, a live server sends it to
/// each new subscriber).
#[derive(Clone, Copy)]
pub struct ChannelSpec<'a> {
    pub topic: &'a str,
    /// `cdr` or `json`.
    pub message_encoding: &'static str,
    pub schema_name: &'static str,
    /// `ros2msg` or `jsonschema`.
    pub schema_encoding: &'static str,
    /// The schema's text, asked for only when the channel is new.
    pub schema: &'a dyn Fn() -> Option<String>,
    pub latched: bool,
}

impl std::fmt::Debug for ChannelSpec<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ChannelSpec")
            .field("topic", &self.topic)
            .field("schema_name", &self.schema_name)
            .field("latched", &self.latched)
            .finish_non_exhaustive()
    }
}

impl ChannelSpec<'_> {
    /// The schema's text, or why there is none.
    pub fn schema_text(&self) -> Result<String, RecordError> {
        (self.schema)().ok_or(RecordError::NoSchema {
            type_name: self.schema_name,
        })
    }
}

/// Where messages go, already encoded: a [`Recording`], a live server.
pub trait Sink: Send {
    /// Writes one message of `channel` stamped `time_ns`.
    fn write(
        &mut self,
        channel: &ChannelSpec<'_>,
        time_ns: u64,
        bytes: &[u8],
    ) -> Result<(), RecordError>;

    /// Ends what this sink writes: the files it wrote, in order (none for a live server).
    fn finish(self: Box<Self>) -> Result<Vec<PathBuf>, RecordError>;

    /// Whether a message on `topic` would be kept. A sink that drops what nobody asked for
    /// says so, and a message no sink wants need not be made.
    fn wants(&self, _topic: &str) -> bool {
        true
    }

    /// Says that the messages written so far make whole groups (a plan step's), so that a
    /// recording rotates here rather than inside a group.
    fn boundary(&mut self) -> Result<(), RecordError> {
        Ok(())
    }
}

/// Encodes ROS and JSON messages once and writes them to every sink it holds.
#[derive(Default)]
pub struct Sinks {
    sinks: Vec<Box<dyn Sink>>,
    messages: u64,
}

impl std::fmt::Debug for Sinks {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sinks")
            .field("sinks", &self.sinks.len())
            .field("messages", &self.messages)
            .finish()
    }
}

/// The channel of ROS message type `M` on `topic`.
fn ros_channel<'a, M: CdrMessage>(
    topic: &'a str,
    schema: &'a dyn Fn() -> Option<String>,
) -> ChannelSpec<'a> {
    ChannelSpec {
        topic,
        message_encoding: "cdr",
        schema_name: M::TYPE_NAME,
        schema_encoding: "ros2msg",
        schema,
        latched: false,
    }
}

fn ros_schema<M: CdrMessage>() -> Option<String> {
    ros_msgs::schema::ros2msg(M::TYPE_NAME)
}

/// `value` as JSON, or an error naming `topic`.
fn json_bytes<T: serde::Serialize>(topic: &str, value: &T) -> Result<Vec<u8>, RecordError> {
    serde_json::to_vec(value).map_err(|e| RecordError::Json {
        topic: topic.to_owned(),
        reason: e.to_string(),
    })
}

/// A JSON channel: its messages described by the JSON schema `json_schema` named
/// `schema_name`.
#[derive(Clone, Copy, Debug)]
pub struct JsonChannel {
    pub schema_name: &'static str,
    pub json_schema: &'static str,
    pub latched: bool,
}

impl Sinks {
    pub fn new(sinks: Vec<Box<dyn Sink>>) -> Self {
        Self { sinks, messages: 0 }
    }

    pub fn push(&mut self, sink: Box<dyn Sink>) {
        self.sinks.push(sink);
    }

    pub fn is_empty(&self) -> bool {
        self.sinks.is_empty()
    }

    /// How many messages have been written (each once, whatever the number of sinks).
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Ends every sink: the files they wrote, in order.
    pub fn finish(self) -> Result<Vec<PathBuf>, RecordError> {
        Sink::finish(Box::new(self))
    }
}

impl Sink for Sinks {
    fn write(
        &mut self,
        channel: &ChannelSpec<'_>,
        time_ns: u64,
        bytes: &[u8],
    ) -> Result<(), RecordError> {
        for sink in &mut self.sinks {
            sink.write(channel, time_ns, bytes)?;
        }
        self.messages += 1;
        Ok(())
    }

    /// Ends every sink: the files they wrote, in order.
    fn finish(self: Box<Self>) -> Result<Vec<PathBuf>, RecordError> {
        let mut files = Vec::new();
        for sink in self.sinks {
            files.extend(sink.finish()?);
        }
        Ok(files)
    }

    fn wants(&self, topic: &str) -> bool {
        self.sinks.iter().any(|s| s.wants(topic))
    }

    fn boundary(&mut self) -> Result<(), RecordError> {
        self.sinks.iter_mut().try_for_each(|s| s.boundary())
    }
}

/// Typed messages into any [`Sink`]: ROS messages as CDR, values as JSON, each encoded once.
pub trait WriteMessages: Sink {
    /// Writes `msg` on `topic` at `time_ns`.
    fn write_ros<M: CdrMessage>(
        &mut self,
        topic: &str,
        time_ns: u64,
        msg: &M,
    ) -> Result<(), RecordError> {
        let schema = ros_schema::<M>;
        self.write(&ros_channel::<M>(topic, &schema), time_ns, &msg.encode())
    }

    /// Writes `value` as JSON on `topic` at `time_ns`.
    fn write_json<T: serde::Serialize>(
        &mut self,
        topic: &str,
        channel: JsonChannel,
        time_ns: u64,
        value: &T,
    ) -> Result<(), RecordError> {
        let bytes = json_bytes(topic, value)?;
        let schema = || Some(channel.json_schema.to_owned());
        let spec = ChannelSpec {
            topic,
            message_encoding: "json",
            schema_name: channel.schema_name,
            schema_encoding: "jsonschema",
            schema: &schema,
            latched: channel.latched,
        };
        self.write(&spec, time_ns, &bytes)
    }
}

impl<S: Sink + ?Sized> WriteMessages for S {}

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

    /// The channel of `spec`, added with its schema on first use.
    fn channel(&mut self, spec: &ChannelSpec<'_>) -> Result<u16, RecordError> {
        if let Some(&id) = self.channels.get(spec.topic) {
            return Ok(id);
        }
        let schema_id = match self.schemas.get(spec.schema_name) {
            Some(&id) => id,
            None => {
                let data = spec.schema_text()?;
                let id = self
                    .writer
                    .add_schema(spec.schema_name, spec.schema_encoding, data.as_bytes())
                    .map_err(|source| RecordError::Write {
                        path: self.path.clone(),
                        source,
                    })?;
                self.schemas.insert(spec.schema_name, id);
                id
            }
        };
        // rosbag2's ros2 profile: the QoS the publisher offered, as YAML; none is known here.
        let metadata = BTreeMap::from([("offered_qos_profiles".to_owned(), String::new())]);
        let id = self
            .writer
            .add_channel(schema_id, spec.topic, spec.message_encoding, &metadata)
            .map_err(|source| RecordError::Write {
                path: self.path.clone(),
                source,
            })?;
        self.channels.insert(spec.topic.to_owned(), id);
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
    /// The last message of each latched channel, written again at the start of each rotated
    /// file so that every file stands alone.
    latched: BTreeMap<String, Latched>,
    /// Whether the writer marks groups ([`Sink::boundary`]): the recording then rotates only
    /// at a boundary, so that no group is cut between two files.
    grouped: bool,
}

/// A latched channel's last message, with what its channel needs to be declared again.
struct Latched {
    message_encoding: &'static str,
    schema_name: &'static str,
    schema_encoding: &'static str,
    schema: String,
    time_ns: u64,
    bytes: Vec<u8>,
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
            latched: BTreeMap::new(),
            grouped: false,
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

    /// Ends the current file if it is full.
    fn rotate_if_full(&mut self) -> Result<(), RecordError> {
        let full = match (&self.current, self.options.max_file_bytes) {
            // A file holds at least one message, whatever the limit.
            (Some(f), Some(max)) => f.sequence > 0 && f.position.load(Ordering::Relaxed) >= max,
            _ => false,
        };
        if full {
            if let Some(done) = self.current.take() {
                self.files.push(done.finish()?);
            }
        }
        Ok(())
    }

    fn file(&mut self) -> Result<&mut OpenFile, RecordError> {
        if !self.grouped {
            self.rotate_if_full()?;
        }
        if self.current.is_none() {
            let path = self.nth_path(self.files.len());
            let mut file = OpenFile::create(path, chunk_bytes(self.options.max_file_bytes))?;
            for (topic, l) in &self.latched {
                let schema = || Some(l.schema.clone());
                let id = file.channel(&ChannelSpec {
                    topic,
                    message_encoding: l.message_encoding,
                    schema_name: l.schema_name,
                    schema_encoding: l.schema_encoding,
                    schema: &schema,
                    latched: true,
                })?;
                file.write(id, l.time_ns, &l.bytes)?;
            }
            self.current = Some(file);
        }
        Ok(self.current.as_mut().expect("opened above"))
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

impl Sink for Recording {
    fn write(
        &mut self,
        channel: &ChannelSpec<'_>,
        time_ns: u64,
        bytes: &[u8],
    ) -> Result<(), RecordError> {
        let file = self.file()?;
        let id = file.channel(channel)?;
        file.write(id, time_ns, bytes)?;
        self.messages += 1;
        if channel.latched {
            let schema = match self.latched.remove(channel.topic) {
                Some(l) => l.schema,
                None => channel.schema_text()?,
            };
            self.latched.insert(
                channel.topic.to_owned(),
                Latched {
                    message_encoding: channel.message_encoding,
                    schema_name: channel.schema_name,
                    schema_encoding: channel.schema_encoding,
                    schema,
                    time_ns,
                    bytes: bytes.to_vec(),
                },
            );
        }
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<Vec<PathBuf>, RecordError> {
        Recording::finish(*self)
    }

    fn boundary(&mut self) -> Result<(), RecordError> {
        self.grouped = true;
        self.rotate_if_full()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SETTINGS: JsonChannel = JsonChannel {
        schema_name: "test/Settings",
        json_schema: r#"{"type":"object"}"#,
        latched: true,
    };
    const STEP: JsonChannel = JsonChannel {
        schema_name: "test/Step",
        json_schema: r#"{"type":"integer"}"#,
        latched: false,
    };

    /// (topic, log time) of every message of `path`, in order.
    fn read(path: &Path) -> Vec<(String, u64)> {
        let bytes = std::fs::read(path).expect("a file");
        mcap::MessageStream::new(&bytes)
            .expect("an MCAP file")
            .map(|m| {
                let m = m.expect("a message");
                (m.channel.topic.clone(), m.log_time)
            })
            .collect()
    }

    /// Steps of two messages each into files rotated after every byte: with boundaries, each
    /// file holds whole steps and starts with the latched settings; without, the series still
    /// holds every message once.
    #[test]
    fn rotated_files_hold_whole_groups_and_start_with_the_latched_messages() {
        let dir = tempfile::tempdir().expect("tempdir");
        let options = RecordOptions {
            max_file_bytes: Some(1),
        };
        let mut rec = Recording::create(&dir.path().join("run.mcap"), options).expect("created");
        rec.write_json("/settings", SETTINGS, 0, &serde_json::json!({"v": 1}))
            .expect("written");
        for step in 1..=3u64 {
            rec.boundary().expect("a boundary");
            rec.write_json("/a", STEP, step, &step).expect("written");
            rec.write_json("/b", STEP, step, &step).expect("written");
        }
        let files = rec.finish().expect("finished");
        let all: Vec<_> = files.iter().map(|f| read(f)).collect();
        assert_eq!(files.len(), 4, "{all:?}");
        assert_eq!(read(&files[0]), [("/settings".to_owned(), 0)]);
        for (i, f) in files[1..].iter().enumerate() {
            let step = i as u64 + 1;
            assert_eq!(
                read(f),
                [
                    ("/settings".to_owned(), 0),
                    ("/a".to_owned(), step),
                    ("/b".to_owned(), step)
                ],
                "{}",
                f.display()
            );
        }
    }
}
