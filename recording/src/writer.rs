//! [`RunWriter`]: one run's MCAP file, one channel per topic of `services::ALL`, each message
//! in CDR with its `ros2msg` schema (see [`crate::format`], [`crate::messages`]).
//!
//! Crash safety: the writer keeps one chunk in memory and writes it whole on
//! [`RunWriter::flush_chunk`] (the recorder calls it at least every 100 ms), so the file on
//! disk ends with complete chunks, or with a partly written last one after a crash;
//! [`crate::reader::read_run`] reads such a file up to its last complete chunk.
//! [`RunWriter::sync`] also asks the OS to put what was flushed on the disk (a power loss).
//! [`RunWriter::create`] never truncates an existing file.

use crate::format::{LIBRARY, MESSAGE_ENCODING, PROFILE, SCHEMA_ENCODING};
use crate::Recordable;
use arm_interfaces::{
    services, Diagnostics, JointCommand, JointState, OperatorRequest, ParameterEvent,
    PlannerStatus, Trajectory,
};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Why a recording could not be created or written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunWriteError {
    /// The file could not be created (missing directory, no permission, already there).
    #[error("cannot create recording '{path}': {source}")]
    Create {
        /// The path.
        path: PathBuf,
        /// The OS's reason.
        #[source]
        source: std::io::Error,
    },
    /// Writing failed (disk full, I/O error); the file holds what was flushed before.
    #[error("cannot write recording '{path}': {source}")]
    Write {
        /// The path.
        path: PathBuf,
        /// The reason (e.g. "No space left on device").
        #[source]
        source: std::io::Error,
    },
    /// A message's topic has no channel (not one of `services::ALL`).
    #[error("topic '{0}' is not recorded")]
    UnknownTopic(String),
}

/// Writes one run's MCAP file (see the module doc). Chunks are kept in memory until
/// [`RunWriter::flush_chunk`]; [`RunWriter::finish`] writes the summary and footer.
pub struct RunWriter {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    /// The same file, to sync it while the mcap writer owns the stream.
    file: File,
    path: PathBuf,
    channels: BTreeMap<&'static str, u16>,
    counts: BTreeMap<&'static str, u64>,
    buf: Vec<u8>,
    unflushed: usize,
}

impl std::fmt::Debug for RunWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunWriter")
            .field("path", &self.path)
            .field("counts", &self.counts)
            .finish()
    }
}

/// True if `path` is a regular file (or a link to one).
fn is_regular(path: &Path) -> bool {
    std::fs::metadata(path).is_ok_and(|m| m.is_file())
}

/// The io error of an mcap failure.
fn io_error(e: mcap::McapError) -> std::io::Error {
    match e {
        mcap::McapError::Io(e) => e,
        other => std::io::Error::other(other),
    }
}

impl RunWriter {
    /// Creates the file at `path` and writes the header, schemas and channels of every topic
    /// of `services::ALL`, flushed to the OS at once. An existing regular file is refused, never
    /// truncated (an earlier run's recording survives a mistaken path); an existing device or
    /// FIFO (`/dev/full`, a pipe) is written as it is.
    pub fn create(path: &Path) -> Result<Self, RunWriteError> {
        let new = File::options().write(true).create_new(true).open(path);
        let file = match new {
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && !is_regular(path) => {
                File::options().write(true).open(path)
            }
            other => other,
        }
        .map_err(|source| RunWriteError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        Self::start(file, path)
    }

    /// Writes the header, schemas and channels into `file`; `path` names it in errors.
    fn start(file: File, path: &Path) -> Result<Self, RunWriteError> {
        let create = |source| RunWriteError::Create {
            path: path.to_path_buf(),
            source,
        };
        let sync = file.try_clone().map_err(create)?;
        let w = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(LIBRARY)
            .compression(None)
            .chunk_size(None)
            .use_chunks(true)
            .disable_seeking(true)
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(|e| create(io_error(e)))?;
        let mut sut = RunWriter {
            writer: Some(w),
            file: sync,
            path: path.to_path_buf(),
            channels: BTreeMap::new(),
            counts: BTreeMap::new(),
            buf: Vec::with_capacity(4096),
            unflushed: 0,
        };
        sut.add::<JointState>()?;
        sut.add::<JointCommand>()?;
        sut.add::<Trajectory>()?;
        sut.add::<PlannerStatus>()?;
        sut.add::<Diagnostics>()?;
        sut.add::<OperatorRequest>()?;
        sut.add::<ParameterEvent>()?;
        debug_assert!(services::ALL.iter().all(|t| sut.channels.contains_key(t)));
        sut.flush_chunk()?;
        Ok(sut)
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Messages written so far, per topic.
    pub fn counts(&self) -> &BTreeMap<&'static str, u64> {
        &self.counts
    }

    /// Messages written since the last [`RunWriter::flush_chunk`].
    pub fn unflushed(&self) -> usize {
        self.unflushed
    }

    /// The mcap writer, or the error of an earlier failure.
    fn writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>, RunWriteError> {
        match self.writer.as_mut() {
            Some(w) => Ok(w),
            None => Err(RunWriteError::Write {
                path: self.path.clone(),
                source: std::io::Error::other(
                    "an earlier write failed; the file holds what was flushed before",
                ),
            }),
        }
    }

    /// Turns a failure into an error and abandons the mcap writer: after an I/O error the mcap
    /// crate's writer may be left without its stream, and finishing it (also on drop) would
    /// panic. The file keeps every chunk flushed before the failure.
    fn fail(&mut self, source: std::io::Error) -> RunWriteError {
        if let Some(w) = self.writer.take() {
            std::mem::forget(w);
        }
        RunWriteError::Write {
            path: self.path.clone(),
            source,
        }
    }

    /// Registers `T`'s schema and channel.
    fn add<T: Recordable>(&mut self) -> Result<(), RunWriteError> {
        let schema = T::schema_text();
        let w = self.writer()?;
        let r = w
            .add_schema(T::SCHEMA_NAME, SCHEMA_ENCODING, schema.as_bytes())
            .and_then(|sid| w.add_channel(sid, T::TOPIC, MESSAGE_ENCODING, &BTreeMap::new()));
        match r {
            Ok(cid) => {
                self.channels.insert(T::TOPIC, cid);
                Ok(())
            }
            Err(e) => Err(self.fail(io_error(e))),
        }
    }

    /// Appends `msg` to the current chunk. Log and publish time: the message's publish stamp,
    /// or `receive_ns` (`CLOCK_MONOTONIC`, ns) if it has none.
    pub fn write<T: Recordable>(&mut self, msg: &T, receive_ns: u64) -> Result<(), RunWriteError> {
        let Some(&channel_id) = self.channels.get(T::TOPIC) else {
            return Err(RunWriteError::UnknownTopic(T::TOPIC.into()));
        };
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        msg.encode(&mut buf);
        let time = msg.publish_stamp_ns().unwrap_or(receive_ns);
        let count = self.counts.entry(T::TOPIC).or_insert(0);
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: *count as u32,
            log_time: time,
            publish_time: time,
        };
        *count += 1;
        let r = self.writer()?.write_to_known_channel(&header, &buf);
        self.buf = buf;
        if let Err(e) = r {
            return Err(self.fail(io_error(e)));
        }
        self.unflushed += 1;
        Ok(())
    }

    /// Writes a metadata record (`name` and key/value pairs) into the current position of the
    /// file (the recorder's end-of-run counts, for example).
    pub fn write_metadata(
        &mut self,
        name: &str,
        metadata: BTreeMap<String, String>,
    ) -> Result<(), RunWriteError> {
        let record = mcap::records::Metadata {
            name: name.to_string(),
            metadata,
        };
        if let Err(e) = self.writer()?.write_metadata(&record) {
            return Err(self.fail(io_error(e)));
        }
        Ok(())
    }

    /// Closes the current chunk, writes it and flushes the file to the OS, so that it survives
    /// a crash of this process.
    pub fn flush_chunk(&mut self) -> Result<(), RunWriteError> {
        if let Err(e) = self.writer()?.flush() {
            return Err(self.fail(io_error(e)));
        }
        self.unflushed = 0;
        Ok(())
    }

    /// Asks the OS to put everything flushed so far on the disk (`fdatasync`), so that it
    /// survives a power loss too. Takes milliseconds on a slow disk: not per message.
    pub fn sync(&mut self) -> Result<(), RunWriteError> {
        self.writer()?;
        self.file.sync_data().map_err(|e| self.fail(e))
    }

    /// Writes the last chunk, the summary and the footer, and syncs the file to disk.
    pub fn finish(mut self) -> Result<(), RunWriteError> {
        if let Err(e) = self.writer()?.finish() {
            return Err(self.fail(io_error(e)));
        }
        let w = self.writer.take().expect("checked above");
        let file = match w.into_inner().into_inner() {
            Ok(f) => f,
            Err(e) => return Err(self.fail(e.into_error())),
        };
        file.sync_all().map_err(|e| self.fail(e))
    }
}

impl Drop for RunWriter {
    fn drop(&mut self) {
        if let Some(mut w) = self.writer.take() {
            // Best effort: a failure here leaves the file readable up to its last chunk.
            if w.finish().is_err() {
                std::mem::forget(w);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn creating_a_recording_in_a_missing_directory_names_the_path() {
        let err = RunWriter::create(Path::new("/nonexistent-dir/run.mcap")).unwrap_err();
        assert!(matches!(err, RunWriteError::Create { .. }));
        assert!(
            err.to_string().contains("/nonexistent-dir/run.mcap"),
            "{err}"
        );
    }

    #[test]
    fn an_existing_file_is_never_overwritten() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        std::fs::write(&path, b"an earlier run").unwrap();
        let err = RunWriter::create(&path).unwrap_err();
        assert!(matches!(err, RunWriteError::Create { .. }), "{err}");
        assert_eq!(std::fs::read(&path).unwrap(), b"an earlier run");
    }

    #[test]
    fn a_full_disk_is_reported_as_a_write_error() {
        // /dev/full accepts the open and fails every write with ENOSPC.
        if !Path::new("/dev/full").exists() {
            return;
        }
        let err = match RunWriter::create(Path::new("/dev/full")) {
            Err(e) => e,
            Ok(mut w) => {
                w.write(&JointState::zeroed(3), 0).unwrap();
                w.flush_chunk().unwrap_err()
            }
        };
        assert!(
            matches!(
                err,
                RunWriteError::Write { .. } | RunWriteError::Create { .. }
            ),
            "{err}"
        );
        assert!(err.to_string().contains("No space left"), "{err}");
    }

    #[test]
    fn a_synced_recording_keeps_its_chunks() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let mut w = RunWriter::create(&path).unwrap();
        w.write(&JointState::zeroed(2), 0).unwrap();
        w.flush_chunk().unwrap();
        w.sync().unwrap();
        let run = crate::reader::read_run(&path).unwrap();
        assert_eq!(run.states.len(), 1);
        w.finish().unwrap();
    }
}
