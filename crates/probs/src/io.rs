//! Reading input files and writing results safely.
//!
//! - [`read_regular_file`]: only regular files are read (a FIFO, a device or a socket would
//!   block or stream forever), never more than a stated number of bytes.
//! - [`write_atomic`]: a result file is either absent, the old version, or complete; the
//!   temporary file has a random name and is created exclusively (a planted symlink at a
//!   predictable name cannot redirect the write).
//! - [`ResultFolder`]: a whole result folder written beside its destination and moved into
//!   place at once, replacing the old folder whole.

use crate::error::{Error, Result};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// The largest input file read ([`read_regular_file`] callers' default): 4 GiB.
pub const MAX_INPUT_BYTES: u64 = 4 << 30;

/// What kind of file `metadata` describes, for messages ("FIFO", "directory", …).
fn file_kind(metadata: &std::fs::Metadata) -> &'static str {
    let kind = metadata.file_type();
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if kind.is_fifo() {
            return "a FIFO";
        }
        if kind.is_char_device() {
            return "a character device";
        }
        if kind.is_block_device() {
            return "a block device";
        }
        if kind.is_socket() {
            return "a socket";
        }
    }
    if kind.is_dir() {
        "a directory"
    } else if kind.is_file() {
        "a regular file"
    } else {
        "not a regular file"
    }
}

/// Reads a whole regular file of at most `limit` bytes.
///
/// The file is checked before it is opened (a FIFO would block the open) and again through
/// the open handle (in case it was swapped in between; on Linux the open does not block
/// either way).
///
/// # Errors
/// [`Error::NotRegularFile`] naming the file and what it is, [`Error::TooLarge`] when it holds
/// more than `limit` bytes, [`Error::Io`] when it cannot be read.
pub fn read_regular_file(path: &Path, limit: u64) -> Result<Vec<u8>> {
    let refuse = |metadata: &std::fs::Metadata| Error::NotRegularFile {
        path: path.to_path_buf(),
        kind: file_kind(metadata),
    };
    let metadata = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if !metadata.is_file() {
        return Err(refuse(&metadata));
    }
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::fs::OpenOptionsExt;
        // O_NONBLOCK: opening a FIFO swapped in after the check must not block; it does
        // nothing for a regular file.
        options.custom_flags(rustix::fs::OFlags::NONBLOCK.bits() as i32);
    }
    let file = options.open(path).map_err(|e| Error::io(path, e))?;
    let metadata = file.metadata().map_err(|e| Error::io(path, e))?;
    if !metadata.is_file() {
        return Err(refuse(&metadata));
    }
    if metadata.len() > limit {
        return Err(Error::too_large(
            format!("{}: file size", path.display()),
            metadata.len(),
            limit,
            "bytes; split the input into smaller files",
        ));
    }
    let mut bytes = Vec::with_capacity(metadata.len() as usize);
    file.take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > limit {
        return Err(Error::too_large(
            format!("{}: file size", path.display()),
            bytes.len() as u64,
            limit,
            "bytes; split the input into smaller files",
        ));
    }
    Ok(bytes)
}

/// The directory a path lives in (`.` for a bare file name).
fn parent_of(path: &Path) -> &Path {
    path.parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
}

/// A builder of temporary files and folders whose permissions are those of a plain
/// `File::create` or `create_dir` (`0o666` and `0o777` less the umask): `tempfile` creates them
/// private to their owner, and a result is moved into place as it is, so without this every
/// output would be unreadable to other users whatever their umask.
fn public_builder<'a>(prefix: &'a str, folder: bool) -> tempfile::Builder<'a, 'static> {
    let mut builder = tempfile::Builder::new();
    builder.prefix(prefix).suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(if folder {
            0o777
        } else {
            0o666
        }));
    }
    #[cfg(not(unix))]
    let _ = folder;
    builder
}

/// Writes `bytes` to `path` through a temporary file in the same directory and a rename, so a
/// reader never sees a half-written file. The temporary file has a random name, is created
/// exclusively (`O_EXCL`), and is removed on failure. A file it replaces keeps its permissions;
/// a new one gets those of a plain `File::create` (the umask applies).
///
/// # Errors
/// [`Error::Io`] naming the file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let result = (|| {
        let prefix = format!(".{name}.");
        let mut file = public_builder(&prefix, false).tempfile_in(parent_of(path))?;
        if let Ok(existing) = std::fs::metadata(path) {
            file.as_file().set_permissions(existing.permissions())?;
        }
        file.write_all(bytes)?;
        file.as_file().sync_all()?;
        file.persist(path).map_err(|e| e.error)?;
        Ok(())
    })();
    result.map_err(|source| Error::io(path, source))
}

/// A result folder under construction: a fresh folder beside the destination (random name,
/// created exclusively), filled by the caller and moved into place by [`ResultFolder::commit`].
/// Dropped without a commit (an error, a panic), the temporary folder is removed and the
/// destination is untouched.
///
/// The replacement is one step on Linux: `renameat2(RENAME_EXCHANGE)` swaps the new folder
/// with the old one atomically, then the old one (now at the temporary name) is removed. A
/// kill at any moment leaves the destination whole-old or whole-new; at worst a hidden
/// `.NAME.*.tmp` folder is left beside it. Where the exchange is not available (other
/// systems, file systems without it), the old folder is renamed away first and the new one
/// renamed in: between those two renames the destination does not exist (the old folder is
/// complete beside it, under `.NAME.*.old`).
#[derive(Debug)]
pub struct ResultFolder {
    destination: PathBuf,
    temporary: Option<tempfile::TempDir>,
}

impl ResultFolder {
    /// Creates the temporary folder beside `destination` (whose parent folders are created
    /// when missing), once [`ResultFolder::check`] allows replacing `destination`.
    ///
    /// # Errors
    /// Those of [`ResultFolder::check`]; [`Error::Io`] naming the folder.
    pub fn new(destination: &Path, markers: &[&str]) -> Result<Self> {
        Self::check(destination, markers)?;
        let parent = parent_of(destination);
        std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        let name = destination
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "out".into());
        let prefix = format!(".{name}.");
        let temporary = public_builder(&prefix, true)
            .tempdir_in(parent)
            .map_err(|e| Error::io(parent, e))?;
        Ok(Self {
            destination: destination.to_path_buf(),
            temporary: Some(temporary),
        })
    }

    /// Whether a result folder may replace `destination`, without writing anything (so that a
    /// command can refuse before its work): an existing `destination` is replaced only when it
    /// is empty or holds one of the `markers` (files an earlier result folder holds), so a
    /// folder of other files is never deleted by mistake.
    ///
    /// # Errors
    /// [`Error::Io`] naming the folder; [`Error::OutputFolder`] when `destination` exists and
    /// is not a folder, or is a folder of something else.
    pub fn check(destination: &Path, markers: &[&str]) -> Result<()> {
        let refuse = |reason: String| Error::OutputFolder {
            path: destination.to_path_buf(),
            reason,
        };
        if let Ok(metadata) = std::fs::symlink_metadata(destination) {
            if !metadata.is_dir() {
                return Err(refuse(format!(
                    "it is {}, not a folder (the result folder is replaced whole)",
                    file_kind(&metadata)
                )));
            }
            let empty = std::fs::read_dir(destination)
                .map_err(|e| Error::io(destination, e))?
                .next()
                .is_none();
            if !empty && !markers.iter().any(|m| destination.join(m).exists()) {
                return Err(refuse(format!(
                    "it holds files but no {} of an earlier result, and the result folder is replaced whole; choose a new folder",
                    markers.join(" or ")
                )));
            }
        }
        Ok(())
    }

    /// The folder to write into.
    pub fn path(&self) -> &Path {
        self.temporary
            .as_ref()
            .map(tempfile::TempDir::path)
            .expect("a result folder is committed only once")
    }

    /// Moves the folder into place, replacing the destination whole (see the type's
    /// documentation for the guarantees).
    ///
    /// # Errors
    /// [`Error::Io`] naming the destination; the temporary folder is then removed and the
    /// destination is unchanged.
    pub fn commit(mut self) -> Result<()> {
        let temporary = self
            .temporary
            .take()
            .expect("a result folder is committed only once");
        sync_folder(temporary.path());
        let destination = self.destination.clone();
        // A folder it replaces keeps its permissions (set now, once the folder is filled, as
        // they may forbid writing into it).
        if let Ok(existing) = std::fs::metadata(&destination) {
            std::fs::set_permissions(temporary.path(), existing.permissions())
                .map_err(|e| Error::io(&destination, e))?;
        }
        let fail = |e| Error::io(&destination, e);
        if std::fs::symlink_metadata(&destination).is_err() {
            // No old folder: a plain rename (it fails, leaving nothing, if one appeared).
            let from = temporary.path().to_path_buf();
            std::fs::rename(&from, &destination).map_err(fail)?;
            let _ = temporary.keep();
            sync_folder(parent_of(&destination));
            return Ok(());
        }
        #[cfg(target_os = "linux")]
        {
            let from = temporary.path().to_path_buf();
            let exchanged = rustix::fs::renameat_with(
                rustix::fs::CWD,
                &from,
                rustix::fs::CWD,
                &destination,
                rustix::fs::RenameFlags::EXCHANGE,
            );
            if exchanged.is_ok() {
                // The old folder is now at the temporary name: dropping removes it.
                sync_folder(parent_of(&destination));
                drop(temporary);
                return Ok(());
            }
        }
        // Fallback: rename the old folder away, the new one in, remove the old one.
        let aside = tempfile::Builder::new()
            .prefix(&format!(
                ".{}.",
                destination
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default()
            ))
            .suffix(".old")
            .tempdir_in(parent_of(&destination))
            .map_err(fail)?;
        let aside_path = aside.path().to_path_buf();
        // `rename` onto an empty folder replaces it.
        std::fs::rename(&destination, &aside_path).map_err(fail)?;
        let _ = aside.keep();
        let from = temporary.path().to_path_buf();
        if let Err(e) = std::fs::rename(&from, &destination) {
            // Put the old folder back.
            let _ = std::fs::rename(&aside_path, &destination);
            return Err(fail(e));
        }
        let _ = temporary.keep();
        sync_folder(parent_of(&destination));
        let _ = std::fs::remove_dir_all(&aside_path);
        Ok(())
    }
}

/// Flushes a folder's entries to disk where the system allows it (best effort).
fn sync_folder(path: &Path) {
    if let Ok(folder) = std::fs::File::open(path) {
        let _ = folder.sync_all();
    }
}

/// True when `inner` is `outer` or lies inside it (both made absolute and symlink-free where
/// they exist; for a path that does not exist yet, its nearest existing ancestor is resolved).
pub fn is_within(inner: &Path, outer: &Path) -> bool {
    match (resolve(inner), resolve(outer)) {
        (Some(inner), Some(outer)) => inner.starts_with(outer),
        _ => false,
    }
}

/// The absolute, symlink-free form of `path`, resolving the nearest existing ancestor for a
/// path that does not exist yet.
fn resolve(path: &Path) -> Option<PathBuf> {
    let absolute = std::path::absolute(path).ok()?;
    let mut existing = absolute.as_path();
    let mut rest = Vec::new();
    loop {
        if let Ok(resolved) = existing.canonicalize() {
            let mut out = resolved;
            for part in rest.iter().rev() {
                out.push(part);
            }
            return Some(out);
        }
        rest.push(existing.file_name()?.to_owned());
        existing = existing.parent()?;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Files and folders of a result get the permissions a plain `File::create` and
    /// `create_dir` give under the same umask, not `tempfile`'s private ones.
    #[cfg(unix)]
    #[test]
    fn outputs_have_the_permissions_of_plain_files() {
        use std::os::unix::fs::PermissionsExt;
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o7777;
        let dir = tempfile::tempdir().unwrap();
        let plain_file = dir.path().join("plain.txt");
        std::fs::File::create(&plain_file).unwrap();
        let plain_folder = dir.path().join("plain");
        std::fs::create_dir(&plain_folder).unwrap();
        let written = dir.path().join("written.txt");
        write_atomic(&written, b"x").unwrap();
        assert_eq!(mode(&written), mode(&plain_file));
        let destination = dir.path().join("result");
        let folder = ResultFolder::new(&destination, &["report.json"]).unwrap();
        write_atomic(&folder.path().join("report.json"), b"{}").unwrap();
        folder.commit().unwrap();
        assert_eq!(mode(&destination), mode(&plain_folder));
        assert_eq!(mode(&destination.join("report.json")), mode(&plain_file));
        // What they replace keeps its permissions, whatever the umask (tempfile's own would
        // be 0600 and 0700).
        let set = |p: &Path, m: u32| {
            std::fs::set_permissions(p, std::fs::Permissions::from_mode(m)).unwrap()
        };
        set(&written, 0o604);
        write_atomic(&written, b"y").unwrap();
        assert_eq!(mode(&written), 0o604);
        set(&destination, 0o705);
        let folder = ResultFolder::new(&destination, &["report.json"]).unwrap();
        write_atomic(&folder.path().join("report.json"), b"{}").unwrap();
        folder.commit().unwrap();
        assert_eq!(mode(&destination), 0o705);
    }

    #[test]
    fn writes_and_replaces() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.txt");
        write_atomic(&path, b"one").unwrap();
        write_atomic(&path, b"two").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"two");
        let leftovers = std::fs::read_dir(dir.path()).unwrap().count();
        assert_eq!(leftovers, 1, "temporary file left behind");
        let missing = dir.path().join("no/such/dir/out.txt");
        assert!(matches!(
            write_atomic(&missing, b"x"),
            Err(Error::Io { .. })
        ));
    }

    #[test]
    fn a_planted_symlink_is_not_followed() {
        let dir = tempfile::tempdir().unwrap();
        let victim = dir.path().join("victim.txt");
        std::fs::write(&victim, b"keep").unwrap();
        #[cfg(unix)]
        std::os::unix::fs::symlink(
            &victim,
            dir.path()
                .join(format!(".out.txt.{}.tmp", std::process::id())),
        )
        .unwrap();
        write_atomic(&dir.path().join("out.txt"), b"new").unwrap();
        assert_eq!(std::fs::read(&victim).unwrap(), b"keep");
    }

    #[test]
    fn a_folder_of_other_files_is_not_replaced() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("precious"), b"1").unwrap();
        let error = ResultFolder::new(dir.path(), &["report.json"]).unwrap_err();
        assert!(matches!(error, Error::OutputFolder { .. }), "{error}");
        assert!(dir.path().join("precious").exists());
    }

    #[test]
    fn result_folder_replaces_whole_or_not_at_all() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let folder = ResultFolder::new(&out, &["a"]).unwrap();
        std::fs::write(folder.path().join("a"), b"1").unwrap();
        std::fs::write(folder.path().join("stale"), b"1").unwrap();
        folder.commit().unwrap();
        let folder = ResultFolder::new(&out, &["a"]).unwrap();
        std::fs::write(folder.path().join("a"), b"2").unwrap();
        folder.commit().unwrap();
        assert_eq!(std::fs::read(out.join("a")).unwrap(), b"2");
        assert!(!out.join("stale").exists(), "old files survive");
        // Dropped without commit: nothing changes, nothing is left behind.
        let folder = ResultFolder::new(&out, &["a"]).unwrap();
        std::fs::write(folder.path().join("a"), b"3").unwrap();
        drop(folder);
        assert_eq!(std::fs::read(out.join("a")).unwrap(), b"2");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn special_files_are_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let error = read_regular_file(dir.path(), 10).unwrap_err();
        assert!(matches!(error, Error::NotRegularFile { .. }), "{error}");
        let file = dir.path().join("big");
        std::fs::write(&file, vec![0u8; 11]).unwrap();
        let error = read_regular_file(&file, 10).unwrap_err();
        assert!(matches!(error, Error::TooLarge { .. }), "{error}");
        assert_eq!(read_regular_file(&file, 11).unwrap().len(), 11);
        #[cfg(unix)]
        {
            let error = read_regular_file(Path::new("/dev/zero"), 10).unwrap_err();
            assert!(error.to_string().contains("character device"), "{error}");
        }
    }

    #[test]
    fn containment_resolves_missing_paths() {
        let dir = tempfile::tempdir().unwrap();
        assert!(is_within(dir.path(), dir.path()));
        assert!(is_within(&dir.path().join("x/y"), dir.path()));
        assert!(!is_within(dir.path(), &dir.path().join("x")));
    }
}
