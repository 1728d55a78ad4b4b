//! Writing the fleet to disk: every file mode 0600 in a folder mode 0700, since each holds a
//! secret, and nothing overwritten unless asked, since every machine then needs its new file.

use super::{CredentialsError, FleetFile};
use std::path::{Path, PathBuf};

/// Writes `files` into `dir` (made mode 0700 if missing), each mode 0600. An existing file
/// is an error unless `overwrite` names it (or every file, with `force`).
pub fn write_files(
    dir: &Path,
    files: &[FleetFile],
    force: bool,
    overwrite: &[&str],
) -> Result<Vec<PathBuf>, CredentialsError> {
    use std::io::Write as _;
    use std::os::unix::fs::{DirBuilderExt as _, OpenOptionsExt as _, PermissionsExt as _};
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| CredentialsError::Io { path, source }
    };
    if !dir.exists() {
        std::fs::DirBuilder::new()
            .recursive(true)
            .mode(0o700)
            .create(dir)
            .map_err(io(dir))?;
    }
    // Refuse before writing anything: a half-replaced fleet is worse than none.
    for f in files {
        let path = dir.join(&f.name);
        if path.exists() && !force && !overwrite.contains(&f.name.as_str()) {
            return Err(CredentialsError::Exists(path));
        }
    }
    let mut written = Vec::new();
    for f in files {
        let path = dir.join(&f.name);
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .mode(0o600)
            .open(&path)
            .map_err(io(&path))?;
        // An existing file keeps its mode through open(): set it.
        file.set_permissions(std::fs::Permissions::from_mode(0o600))
            .map_err(io(&path))?;
        file.write_all(f.text.as_bytes()).map_err(io(&path))?;
        written.push(path);
    }
    Ok(written)
}
