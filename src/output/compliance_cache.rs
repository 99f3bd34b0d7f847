//! The compliance cache of a run's output directory (issue 12 part 3): the surface compliance
//! built on a glenoid, kept in `<out>/compliance/<key>.bin` so that a rerun into the same
//! directory (other muscles, sharing, kinematics, another predictor: anything but the glenoid)
//! builds none of it again. The key is the store's (`contact::ComplianceStore::cache_key`: the
//! factor's fingerprint, so mesh and material, with the surface, the layout and glenosim's version),
//! so one directory holds one file per glenoid and a file is never read for another. Read before
//! the first pose, written whole (temporary name, then rename) after the sweep when it built tiles
//! the file did not hold. Results are identical with and without it (the tiles are the bits the
//! first run computed); `glenosim run --compliance-cache` turns it on.

use std::path::{Path, PathBuf};

use crate::file_write::write_atomically;
use crate::study::PreparedImplant;

/// What reading the cache did.
#[derive(Debug)]
pub enum CacheRead {
    /// Tiles of G set from the file (none built by this run).
    Read { path: PathBuf, tiles: usize },
    /// No file for this glenoid yet.
    Missing { path: PathBuf },
    /// A file was there but not used (another glenoid under the same name, damaged, unreadable): its
    /// tiles are built again and the file is replaced after the sweep.
    Refused { path: PathBuf, reason: String },
}

impl CacheRead {
    /// One line for the command line.
    pub fn describe(&self) -> String {
        match self {
            CacheRead::Read { path, tiles } => format!("compliance: {tiles} tiles read from {}", path.display()),
            CacheRead::Missing { path } => format!("compliance: no cache yet ({} will be written)", path.display()),
            CacheRead::Refused { path, reason } => format!("compliance: cache {} not used: {reason}", path.display()),
        }
    }

    /// Tiles the store holds from the file.
    pub fn tiles(&self) -> usize {
        match self {
            CacheRead::Read { tiles, .. } => *tiles,
            _ => 0,
        }
    }
}

/// The cache file of `prepared` under output directory `out_dir`.
pub fn cache_path(out_dir: &Path, prepared: &PreparedImplant) -> PathBuf {
    let key = prepared.compliance.cache_key(&prepared.body, &prepared.surface);
    out_dir.join("compliance").join(format!("{key:016x}.bin"))
}

/// Sets the tiles of `prepared`'s compliance store from its cache file under `out_dir`, if there is a
/// sound one.
pub fn read(out_dir: &Path, prepared: &PreparedImplant) -> CacheRead {
    let path = cache_path(out_dir, prepared);
    let key = prepared.compliance.cache_key(&prepared.body, &prepared.surface);
    let mut file = match std::fs::File::open(&path) {
        Ok(f) => std::io::BufReader::new(f),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return CacheRead::Missing { path },
        Err(e) => return CacheRead::Refused { path, reason: e.to_string() },
    };
    match prepared.compliance.read_cache(key, &mut file) {
        Ok(tiles) => CacheRead::Read { path, tiles },
        Err(e) => CacheRead::Refused { path, reason: e.to_string() },
    }
}

/// Writes every built tile of `prepared`'s store to its cache file under `out_dir`, unless the store
/// holds no more tiles than were read (`read`): nothing new to keep. Returns the file and the tiles
/// in it when written.
pub fn write(out_dir: &Path, prepared: &PreparedImplant, read: &CacheRead) -> std::io::Result<Option<(PathBuf, usize)>> {
    let built = prepared.compliance.tiles_built();
    if built == 0 || built <= read.tiles() {
        return Ok(None);
    }
    let path = cache_path(out_dir, prepared);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let key = prepared.compliance.cache_key(&prepared.body, &prepared.surface);
    let mut tiles = 0;
    write_atomically(&path, |out| {
        tiles = prepared.compliance.write_cache(key, out)?;
        Ok(())
    })?;
    Ok(Some((path, tiles)))
}
