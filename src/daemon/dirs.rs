//! The daemon's directories must be its own: a run directory another local user created
//! first would let them put their socket where operators send commands, and a database
//! directory others may read or write gives away (or lets them change) every take. So a
//! directory that belongs to another user, or that others may write in, stops the start
//! with an error that says what to do; the database directory is kept 0750 and its files
//! 0640, and the process's umask (0027) keeps new files that way.

use std::io;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

/// Database directory mode: owner all, group read.
pub const DB_DIR_MODE: u32 = 0o750;
/// Database file mode.
pub const DB_FILE_MODE: u32 = 0o640;
/// The process's file creation mask: no access for others, no writing for the group.
pub const UMASK: u32 = 0o027;

#[derive(Debug, thiserror::Error)]
pub enum DirError {
    #[error(
        "{what} {path} belongs to uid {owner}, not to the daemon's uid {me}: another user could replace what is in it. \
         Remove it (or give it to uid {me}) and start again"
    )]
    NotOwned { what: &'static str, path: PathBuf, owner: u32, me: u32 },
    #[error(
        "{what} {path} is writable by others (mode {mode:04o}): give the daemon a directory of its own, \
         e.g. {suggest}"
    )]
    WorldWritable { what: &'static str, path: PathBuf, mode: u32, suggest: PathBuf },
    #[error("{what} {path} exists and is not a directory")]
    NotDir { what: &'static str, path: PathBuf },
    #[error("{what} {path}: {source}")]
    Io { what: &'static str, path: PathBuf, source: io::Error },
}

/// The effective uid of the daemon.
pub fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() }
}

/// Sets the process's umask to [`UMASK`]. Call before any thread starts (it is per process).
pub fn set_umask() {
    // SAFETY: umask only changes this process's file creation mask.
    unsafe { libc::umask(UMASK as libc::mode_t) };
}

/// Checks that an existing directory is the daemon's and others cannot write in it
/// (no symbolic link is followed: the link itself would be checked).
pub fn check_own(what: &'static str, dir: &Path, md: &std::fs::Metadata) -> Result<(), DirError> {
    if !md.is_dir() {
        return Err(DirError::NotDir { what, path: dir.into() });
    }
    let mode = md.mode() & 0o7777;
    if mode & 0o002 != 0 {
        return Err(DirError::WorldWritable { what, path: dir.into(), mode, suggest: dir.join("buyofu") });
    }
    if md.uid() != euid() {
        return Err(DirError::NotOwned { what, path: dir.into(), owner: md.uid(), me: euid() });
    }
    Ok(())
}

/// Creates the database directory (mode 0750) or checks an existing one, and brings it
/// and what is in it to 0750 and 0640 (a database of an earlier release had 0755 and 0644).
pub fn prepare_db_dir(dir: &Path) -> Result<(), DirError> {
    const WHAT: &str = "database directory";
    let io_err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| DirError::Io { what: WHAT, path, source }
    };
    match std::fs::symlink_metadata(dir) {
        Ok(md) => check_own(WHAT, dir, &md)?,
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            std::fs::DirBuilder::new().recursive(true).mode(DB_DIR_MODE).create(dir).map_err(io_err(dir))?;
        }
        Err(e) => return Err(io_err(dir)(e)),
    }
    tighten(dir).map_err(io_err(dir))
}

/// Directories to at most 0750, files to at most 0640, the daemon's own only.
fn tighten(dir: &Path) -> io::Result<()> {
    let md = std::fs::symlink_metadata(dir)?;
    restrict(dir, &md, DB_DIR_MODE)?;
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let md = entry.metadata()?;
        if md.is_dir() {
            tighten(&entry.path())?;
        } else if md.is_file() {
            restrict(&entry.path(), &md, DB_FILE_MODE)?;
        }
    }
    Ok(())
}

fn restrict(path: &Path, md: &std::fs::Metadata, most: u32) -> io::Result<()> {
    let mode = md.mode() & 0o7777;
    if md.uid() == euid() && mode & !most != 0 {
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode & most))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_database_directory_is_made_private_and_a_shared_one_refused() {
        let dir = tempfile::tempdir().unwrap();
        let db = dir.path().join("a/db");
        prepare_db_dir(&db).unwrap();
        assert_eq!(std::fs::metadata(&db).unwrap().mode() & 0o7777, DB_DIR_MODE);
        // An earlier release's modes are tightened.
        std::fs::create_dir(db.join("blobs")).unwrap();
        std::fs::set_permissions(db.join("blobs"), std::fs::Permissions::from_mode(0o755)).unwrap();
        std::fs::write(db.join("blobs/conf"), b"x").unwrap();
        std::fs::set_permissions(db.join("blobs/conf"), std::fs::Permissions::from_mode(0o644)).unwrap();
        std::fs::set_permissions(&db, std::fs::Permissions::from_mode(0o755)).unwrap();
        prepare_db_dir(&db).unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().mode() & 0o7777;
        assert_eq!((mode(&db), mode(&db.join("blobs")), mode(&db.join("blobs/conf"))), (0o750, 0o750, 0o640));
        std::fs::set_permissions(&db, std::fs::Permissions::from_mode(0o777)).unwrap();
        let e = prepare_db_dir(&db).unwrap_err().to_string();
        assert!(e.contains("writable by others") && e.contains("database directory"), "{e}");
        std::fs::write(dir.path().join("file"), b"x").unwrap();
        assert!(matches!(prepare_db_dir(&dir.path().join("file")), Err(DirError::NotDir { .. })));
    }
}
