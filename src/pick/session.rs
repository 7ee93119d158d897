//! Session recording: every picking cycle's stereo pair, detections, decision and outcome in a
//! folder of its own (`cycle-0001/left.png`, `right.png`, `cycle.json`), so a session can be
//! replayed in the workbench (a folder of scene folders) and judged afterwards.
//!
//! Nothing recorded is lost in a crash: each file is written whole and renamed into place,
//! and each cycle is assembled in a hidden folder renamed to its final name when complete.
//! An existing session is never overwritten: recording into a folder that holds cycles fails.

use super::report::{Decision, Recorded};
use crate::vision::output::Detections;
use image::GrayImage;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Errors of recording or reading a session.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// A file or folder could not be written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The folder already holds a recorded session.
    #[error("{path}: already holds a recorded session ({cycles} cycles); choose a new folder")]
    NotEmpty {
        /// The folder.
        path: PathBuf,
        /// Cycles found in it.
        cycles: usize,
    },
    /// A `cycle.json` could not be parsed.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SessionError + '_ {
    move |source| SessionError::Io {
        path: path.to_owned(),
        source,
    }
}

/// What `cycle.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CycleRecord {
    /// Run (pile) number, from 1.
    pub run: usize,
    /// Cycle number within the session, from 1.
    pub cycle: usize,
    /// The detections of the pair.
    pub detections: Detections,
    /// The decision and the outcome, as in the trial's JSON report: a pick attempt, or a
    /// stir of the pile (with `why` and `plan`).
    pub attempt: Recorded,
}

/// Writes a session, one cycle at a time.
#[derive(Debug)]
pub struct SessionWriter {
    dir: PathBuf,
    cycles: usize,
}

/// Cycle folders (`cycle-NNNN`) in `dir`, sorted.
///
/// # Errors
/// [`SessionError::Io`] when the folder cannot be read.
pub fn cycles_in(dir: &Path) -> Result<Vec<PathBuf>, SessionError> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(io(dir))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_dir()
                && p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with("cycle-"))
        })
        .collect();
    out.sort();
    Ok(out)
}

/// Reads the record of one cycle folder.
///
/// # Errors
/// [`SessionError`] naming `cycle.json` when it is missing or malformed.
pub fn read_cycle(cycle_dir: &Path) -> Result<CycleRecord, SessionError> {
    let path = cycle_dir.join("cycle.json");
    let text = std::fs::read_to_string(&path).map_err(io(&path))?;
    serde_json::from_str(&text).map_err(|e| SessionError::Format {
        path: path.clone(),
        message: e.to_string(),
    })
}

impl SessionWriter {
    /// Starts a session in `dir` (created if missing).
    ///
    /// # Errors
    /// [`SessionError::NotEmpty`] when `dir` already holds cycles; I/O errors.
    pub fn create(dir: &Path) -> Result<Self, SessionError> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let existing = cycles_in(dir)?.len();
        if existing > 0 {
            return Err(SessionError::NotEmpty {
                path: dir.to_owned(),
                cycles: existing,
            });
        }
        // Anything else named like a cycle (a file `cycle-0001`) would stop the recording at
        // that cycle, after the work before it: refused before the first cycle instead.
        if let Some(clash) = std::fs::read_dir(dir)
            .map_err(io(dir))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .find(|p| {
                p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with("cycle-"))
            })
        {
            return Err(SessionError::Io {
                path: clash,
                source: std::io::Error::new(
                    std::io::ErrorKind::AlreadyExists,
                    "is in the way of the cycle folders; choose a new folder",
                ),
            });
        }
        // The folder must take files: a read-only one fails here, not after the first cycle.
        let probe = dir.join(".coilpick-write-check");
        std::fs::write(&probe, b"").map_err(io(dir))?;
        std::fs::remove_file(&probe).map_err(io(&probe))?;
        Ok(Self {
            dir: dir.to_owned(),
            cycles: 0,
        })
    }

    /// The session folder.
    #[must_use]
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Cycles recorded so far.
    #[must_use]
    pub fn cycles(&self) -> usize {
        self.cycles
    }

    /// Records one cycle; returns its folder.
    ///
    /// # Errors
    /// [`SessionError::Io`] naming the file that could not be written; what was recorded
    /// before stays as it was.
    pub fn record(
        &mut self,
        run: usize,
        left: &GrayImage,
        right: &GrayImage,
        detections: &Detections,
        decision: &Decision<'_>,
    ) -> Result<PathBuf, SessionError> {
        let n = self.cycles + 1;
        let name = format!("cycle-{n:04}");
        let tmp = self.dir.join(format!(".{name}.partial"));
        let done = self.dir.join(&name);
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp).map_err(io(&tmp))?;
        }
        std::fs::create_dir_all(&tmp).map_err(io(&tmp))?;
        for (file, img) in [("left.png", left), ("right.png", right)] {
            let path = tmp.join(file);
            let mut png = Vec::new();
            img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
                .map_err(|e| SessionError::Io {
                    path: path.clone(),
                    source: std::io::Error::other(e),
                })?;
            crate::fsutil::write_atomically(&path, &png).map_err(io(&path))?;
        }
        let record = CycleRecord {
            run,
            cycle: n,
            detections: detections.clone(),
            attempt: match decision {
                Decision::Pick(a) => Recorded::Pick((*a).clone()),
                Decision::Stir(s) => Recorded::Stir((*s).clone()),
            },
        };
        let path = tmp.join("cycle.json");
        let json = crate::fsutil::pretty_json(&record).map_err(|e| SessionError::Format {
            path: path.clone(),
            message: e.to_string(),
        })?;
        crate::fsutil::write_atomically(&path, json.as_bytes()).map_err(io(&path))?;
        std::fs::rename(&tmp, &done).map_err(io(&done))?;
        self.cycles = n;
        Ok(done)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_with_cycles_or_a_file_in_their_way_is_refused_before_the_first_cycle() {
        let path = std::env::temp_dir().join(format!("coilpick-session-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&path);
        std::fs::create_dir_all(&path).unwrap();
        let dir = Scratch(path);
        // Empty: accepted, and nothing is left behind by the write check.
        SessionWriter::create(dir.path()).unwrap();
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        // A plain file where the first cycle's folder goes.
        std::fs::write(dir.path().join("cycle-0001"), b"x").unwrap();
        let e = SessionWriter::create(dir.path()).unwrap_err().to_string();
        assert!(e.contains("cycle-0001") && e.contains("in the way"), "{e}");
        // A recorded cycle.
        std::fs::remove_file(dir.path().join("cycle-0001")).unwrap();
        std::fs::create_dir(dir.path().join("cycle-0001")).unwrap();
        let e = SessionWriter::create(dir.path()).unwrap_err();
        assert!(matches!(e, SessionError::NotEmpty { cycles: 1, .. }), "{e}");
    }

    /// A folder removed when the test ends.
    struct Scratch(PathBuf);

    impl Scratch {
        fn path(&self) -> &Path {
            &self.0
        }
    }

    impl Drop for Scratch {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}
