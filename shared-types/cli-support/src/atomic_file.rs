//! Output files that appear whole or not at all.
//!
//! The content goes to a uniquely named temporary file in the target's directory
//! ([`tempfile::NamedTempFile`]); [`AtomicFile::commit`] flushes and fsyncs it, renames it over the
//! target and fsyncs the directory, so that after a crash either the old file or the whole new one
//! is there. Dropped without `commit` (an error, a panic, a signal handled by unwinding to `main`),
//! the temporary file is removed. A target that is a directory, or that is one of the command's
//! input files (same device and inode), is refused before anything is written.
//!
//! The target `-` is standard output, as command-line users expect: the content is buffered and
//! written there at [`AtomicFile::commit`] (a file format that must be written by path, a PNG,
//! cannot go there: [`AtomicFile::temp_path`] is `None`).

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

use tempfile::NamedTempFile;

/// Why an output file could not be created or committed.
#[derive(Debug, thiserror::Error)]
pub enum AtomicFileError {
    /// The output path is a directory.
    #[error("output '{0}' is a directory")]
    IsDirectory(PathBuf),
    /// The output path is the input's.
    #[error("output '{output}' is the input '{input}': refusing to overwrite it")]
    IsInput {
        /// The output.
        output: PathBuf,
        /// The input.
        input: PathBuf,
    },
    /// The temporary file beside the output could not be created.
    #[error("cannot create a temporary file beside '{path}': {source}")]
    Create {
        /// The output.
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
    /// Writing or renaming into place failed.
    #[error("cannot write '{path}': {source}")]
    Write {
        /// The output.
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
    /// Standard output was given for output that must be a file.
    #[error("output '-' (standard output) cannot take {what}: give a file name")]
    NotForStdout {
        /// What cannot go to standard output.
        what: &'static str,
    },
}

impl AtomicFileError {
    /// True when the error is the caller's choice of path (exit code 2), not an I/O failure.
    pub fn is_bad_path(&self) -> bool {
        matches!(
            self,
            AtomicFileError::IsDirectory(_)
                | AtomicFileError::IsInput { .. }
                | AtomicFileError::NotForStdout { .. }
        )
    }
}

/// Checks that `target` can be an output: not a directory, not one of `inputs`. Call it before a
/// long computation so that a bad path fails at once.
pub fn check_output(target: &Path, inputs: &[&Path]) -> Result<(), AtomicFileError> {
    if is_stdout(target) {
        return Ok(());
    }
    let Ok(meta) = std::fs::metadata(target) else {
        return Ok(()); // does not exist yet (or unreadable: the create will say why)
    };
    if meta.is_dir() {
        return Err(AtomicFileError::IsDirectory(target.to_path_buf()));
    }
    for input in inputs {
        if let Ok(im) = std::fs::metadata(input) {
            if im.dev() == meta.dev() && im.ino() == meta.ino() {
                return Err(AtomicFileError::IsInput {
                    output: target.to_path_buf(),
                    input: input.to_path_buf(),
                });
            }
        }
    }
    Ok(())
}

/// Whether `target` names standard output (`-`).
pub fn is_stdout(target: &Path) -> bool {
    target.as_os_str() == "-"
}

/// A file being written; dropped without [`AtomicFile::commit`], it is removed.
pub struct AtomicFile {
    target: PathBuf,
    sink: Sink,
}

/// Where the content goes until the commit.
enum Sink {
    Temp(BufWriter<NamedTempFile>),
    /// For `-`: held in memory, so that a failed run writes nothing to standard output either.
    Stdout(Vec<u8>),
}

impl AtomicFile {
    /// Starts writing `target` (which must not be a directory).
    pub fn create(target: impl AsRef<Path>) -> Result<AtomicFile, AtomicFileError> {
        Self::create_checked(target, &[])
    }

    /// Starts writing `target`, refusing a directory or any of `inputs`.
    pub fn create_checked(
        target: impl AsRef<Path>,
        inputs: &[&Path],
    ) -> Result<AtomicFile, AtomicFileError> {
        let target = target.as_ref().to_path_buf();
        check_output(&target, inputs)?;
        if is_stdout(&target) {
            return Ok(AtomicFile {
                target,
                sink: Sink::Stdout(Vec::new()),
            });
        }
        let dir = parent_dir(&target);
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "output".to_string());
        // The temporary name keeps the target's extension, for writers that choose a format by it.
        let suffix = match target.extension() {
            Some(ext) => format!(".partial.{}", ext.to_string_lossy()),
            None => ".partial".to_string(),
        };
        // 0666 less the umask, as `File::create` (and so the logs) would have it, instead of
        // tempfile's 0600.
        let temp = tempfile::Builder::new()
            .prefix(&format!(".{name}."))
            .suffix(&suffix)
            .permissions(std::fs::Permissions::from_mode(0o666))
            .tempfile_in(&dir)
            .map_err(|source| AtomicFileError::Create {
                path: target.clone(),
                source,
            })?;
        Ok(AtomicFile {
            target,
            sink: Sink::Temp(BufWriter::new(temp)),
        })
    }

    /// The path the file will have once committed.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// The temporary file's path, for a library that insists on writing by path (an image
    /// encoder): what it writes there is what [`AtomicFile::commit`] renames over the target;
    /// `None` for standard output.
    pub fn temp_path(&self) -> Option<&Path> {
        match &self.sink {
            Sink::Temp(w) => Some(w.get_ref().path()),
            Sink::Stdout(_) => None,
        }
    }

    /// Flushes and fsyncs the temporary file, renames it over the target and fsyncs the directory.
    pub fn commit(self) -> Result<(), AtomicFileError> {
        let target = self.target;
        let write_err = |source| AtomicFileError::Write {
            path: target.clone(),
            source,
        };
        let writer = match self.sink {
            Sink::Temp(w) => w,
            Sink::Stdout(bytes) => {
                let mut out = io::stdout().lock();
                return out
                    .write_all(&bytes)
                    .and_then(|()| out.flush())
                    .map_err(write_err);
            }
        };
        let temp = writer.into_inner().map_err(|e| write_err(e.into_error()))?;
        temp.as_file().sync_all().map_err(write_err)?;
        temp.persist(&target).map_err(|e| write_err(e.error))?;
        // The rename is durable only once the directory is synced.
        File::open(parent_dir(&target))
            .and_then(|d| d.sync_all())
            .map_err(write_err)?;
        Ok(())
    }
}

fn parent_dir(target: &Path) -> PathBuf {
    match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Writes `bytes` to `target` atomically.
pub fn write_atomic(target: impl AsRef<Path>, bytes: &[u8]) -> Result<(), AtomicFileError> {
    let mut f = AtomicFile::create(target)?;
    let path = f.target().to_path_buf();
    f.write_all(bytes)
        .map_err(|source| AtomicFileError::Write { path, source })?;
    f.commit()
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match &mut self.sink {
            Sink::Temp(w) => w.write(buf),
            Sink::Stdout(v) => v.write(buf),
        }
    }

    fn flush(&mut self) -> io::Result<()> {
        match &mut self.sink {
            Sink::Temp(w) => w.flush(),
            Sink::Stdout(_) => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entries(dir: &Path) -> usize {
        std::fs::read_dir(dir)
            .map(|d| d.count())
            .unwrap_or(usize::MAX)
    }

    #[test]
    fn uncommitted_file_leaves_nothing_and_committed_file_appears() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let target = dir.path().join("out.csv");
        {
            let mut f = AtomicFile::create(&target)?;
            writeln!(f, "half")?;
        }
        assert!(!target.exists());
        assert_eq!(entries(dir.path()), 0);
        let mut f = AtomicFile::create(&target)?;
        writeln!(f, "whole")?;
        f.commit()?;
        assert_eq!(std::fs::read_to_string(&target)?, "whole\n");
        assert_eq!(entries(dir.path()), 1);
        Ok(())
    }

    #[test]
    fn dash_is_standard_output_and_leaves_no_file() -> anyhow::Result<()> {
        // (The test's working directory is the crate's; nothing there is named '-'.)
        let dash = Path::new("-");
        assert!(!dash.exists());
        check_output(dash, &[])?;
        let mut f = AtomicFile::create(dash)?;
        assert!(f.temp_path().is_none());
        writeln!(f, "to stdout")?;
        f.commit()?;
        assert!(!dash.exists(), "no file named '-'");
        Ok(())
    }

    #[test]
    fn a_committed_file_has_the_mode_of_a_created_one() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let created = dir.path().join("created.log");
        File::create(&created)?;
        let atomic = dir.path().join("report.json");
        write_atomic(&atomic, b"{}")?;
        let mode = |p: &Path| -> anyhow::Result<u32> { Ok(p.metadata()?.mode() & 0o777) };
        assert_eq!(mode(&atomic)?, mode(&created)?);
        Ok(())
    }

    #[test]
    fn a_directory_target_is_refused_and_leaves_nothing() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let sub = dir.path().join("existing");
        std::fs::create_dir(&sub)?;
        let err = AtomicFile::create(&sub).err();
        assert!(matches!(err, Some(AtomicFileError::IsDirectory(_))));
        assert!(err.is_some_and(|e| e.is_bad_path()));
        assert_eq!(entries(&sub), 0);
        assert_eq!(entries(dir.path()), 1);
        Ok(())
    }

    #[test]
    fn the_input_file_is_never_the_output() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let input = dir.path().join("meas.csv");
        std::fs::write(&input, "t,x_meas,y_meas\n")?;
        // same file through another path
        let alias = dir.path().join(".").join("meas.csv");
        let err = AtomicFile::create_checked(&alias, &[&input]).err();
        assert!(matches!(err, Some(AtomicFileError::IsInput { .. })));
        assert_eq!(std::fs::read_to_string(&input)?, "t,x_meas,y_meas\n");
        Ok(())
    }

    #[test]
    fn two_writers_of_one_target_do_not_share_a_temp_file() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let target = dir.path().join("report.json");
        let mut a = AtomicFile::create(&target)?;
        let mut b = AtomicFile::create(&target)?;
        a.write_all(b"a")?;
        b.write_all(b"b")?;
        a.commit()?;
        b.commit()?;
        assert_eq!(std::fs::read_to_string(&target)?, "b");
        assert_eq!(entries(dir.path()), 1);
        Ok(())
    }
}
