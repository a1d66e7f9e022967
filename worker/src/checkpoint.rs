//! Checkpoint files: an island's whole state and its migration counters, bound to the
//! run, the island and the algorithm they belong to, with a SHA-256 checksum.
//!
//! Layout (integers little-endian): the magic `SKYCKPT1`; the island id (u32); the
//! run id (u16 length, UTF-8 bytes); the algorithm name (u8 length, bytes); the body
//! (u64 length, bincode bytes); the SHA-256 of everything before it. The header is
//! parsed by hand against the file's real length, so a damaged length never asks for a
//! large allocation, and the body is decoded only once the checksum holds.

use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use skyisles_evolve::IslandSnapshot;
use thiserror::Error;

const MAGIC: &[u8; 8] = b"SKYCKPT1";
const BINCODE: bincode::config::Configuration = bincode::config::standard();

/// What a checkpoint holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The island's whole state.
    pub island: IslandSnapshot,
    /// Migration epochs completed.
    pub epoch: u64,
    /// Immigrants accepted.
    pub migrants_in: u64,
    /// Emigrants sent.
    pub migrants_out: u64,
    /// Immigrants rejected.
    pub migrants_rejected: u64,
}

/// Whose checkpoint a file must be.
#[derive(Debug, Clone, Copy)]
pub struct Owner<'a> {
    /// The run id.
    pub run_id: &'a str,
    /// The island.
    pub island: u32,
    /// The island's algorithm name.
    pub algorithm: &'a str,
}

/// Why a checkpoint file was refused.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum CheckpointError {
    /// Not a checkpoint file, or cut short.
    #[error("not a skyisles checkpoint ({0})")]
    Malformed(&'static str),
    /// The bytes do not match their checksum.
    #[error("its checksum does not match: the file is damaged")]
    Checksum,
    /// A checkpoint of something else.
    #[error("it belongs to {found}, not to {wanted}")]
    Owner {
        /// The owner it names.
        found: String,
        /// The owner it should name.
        wanted: String,
    },
}

fn describe(run_id: &str, island: u32, algorithm: &str) -> String {
    format!("island {island} ({algorithm}) of run {run_id}")
}

/// The file's bytes (the body is encoded in place: no second copy of a large state).
pub fn encode(owner: Owner<'_>, checkpoint: &Checkpoint) -> anyhow::Result<Vec<u8>> {
    let run_len = u16::try_from(owner.run_id.len()).context("run id too long for a checkpoint")?;
    let algorithm_len = u8::try_from(owner.algorithm.len()).context("algorithm name too long for a checkpoint")?;
    let mut out = Vec::with_capacity(checkpoint.island.population.len() + owner.run_id.len() + 256);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&owner.island.to_le_bytes());
    out.extend_from_slice(&run_len.to_le_bytes());
    out.extend_from_slice(owner.run_id.as_bytes());
    out.push(algorithm_len);
    out.extend_from_slice(owner.algorithm.as_bytes());
    let length_at = out.len();
    out.extend_from_slice(&[0; 8]);
    let body_len =
        bincode::serde::encode_into_std_write(checkpoint, &mut out, BINCODE).context("encoding the checkpoint")?;
    out[length_at..length_at + 8].copy_from_slice(&(body_len as u64).to_le_bytes());
    let sum = Sha256::digest(&out);
    out.extend_from_slice(&sum);
    Ok(out)
}

/// Reads a file's bytes back, refusing anything but an intact checkpoint of `owner`.
pub fn decode(bytes: &[u8], owner: Owner<'_>) -> Result<Checkpoint, CheckpointError> {
    let mut r = Reader { bytes, at: 0 };
    if r.take(8)? != MAGIC {
        return Err(CheckpointError::Malformed("wrong magic"));
    }
    let island = u32::from_le_bytes(r.array()?);
    let run_len = u16::from_le_bytes(r.array()?) as usize;
    let run_id = String::from_utf8_lossy(r.take(run_len)?).into_owned();
    let algorithm_len = r.take(1)?[0] as usize;
    let algorithm = String::from_utf8_lossy(r.take(algorithm_len)?).into_owned();
    let body_len = usize::try_from(u64::from_le_bytes(r.array()?)).map_err(|_| CheckpointError::Malformed("size"))?;
    let body = r.take(body_len)?;
    let summed = r.at;
    let sum = r.take(32)?;
    if r.at != bytes.len() {
        return Err(CheckpointError::Malformed("trailing bytes"));
    }
    if Sha256::digest(&bytes[..summed]).as_slice() != sum {
        return Err(CheckpointError::Checksum);
    }
    if (run_id.as_str(), island, algorithm.as_str()) != (owner.run_id, owner.island, owner.algorithm) {
        return Err(CheckpointError::Owner {
            found: describe(&run_id, island, &algorithm),
            wanted: describe(owner.run_id, owner.island, owner.algorithm),
        });
    }
    let (checkpoint, used): (Checkpoint, usize) =
        bincode::serde::decode_from_slice(body, BINCODE).map_err(|_| CheckpointError::Malformed("body"))?;
    if used != body.len() || checkpoint.island.algorithm != owner.algorithm {
        return Err(CheckpointError::Malformed("body"));
    }
    Ok(checkpoint)
}

struct Reader<'b> {
    bytes: &'b [u8],
    at: usize,
}

impl<'b> Reader<'b> {
    fn take(&mut self, n: usize) -> Result<&'b [u8], CheckpointError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let end = end.ok_or(CheckpointError::Malformed("cut short"))?;
        let out = &self.bytes[self.at..end];
        self.at = end;
        Ok(out)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], CheckpointError> {
        Ok(self.take(N)?.try_into().expect("took N bytes"))
    }
}

/// The temporary sibling a checkpoint is written to before it is renamed into place
/// (the coordinator sees a checkpoint under way by it).
pub fn temporary(path: &Path) -> std::path::PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    path.with_file_name(name)
}

/// Writes a checkpoint atomically, through [`temporary`] (skyisles-output's write; the
/// temporary is removed on failure). It is left in the page cache: a checkpoint serves
/// to respawn a killed worker, is rewritten every half second and checksummed, and an
/// fsync each time would stall the island.
pub fn write(path: &Path, owner: Owner<'_>, checkpoint: &Checkpoint) -> anyhow::Result<()> {
    use skyisles_output::atomic::{Durability, write_atomic_through};
    Ok(write_atomic_through(path, &temporary(path), &encode(owner, checkpoint)?, Durability::PageCache)?)
}

/// The checkpoint at `path`: `Ok(None)` when there is none; an error when it cannot be
/// read; `Ok(Some(Err(..)))` when the file is there but refused.
pub fn read(path: &Path, owner: Owner<'_>) -> anyhow::Result<Option<Result<Checkpoint, CheckpointError>>> {
    match std::fs::read(path) {
        Ok(bytes) => Ok(Some(decode(&bytes, owner))),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e).with_context(|| format!("cannot read {}", path.display())),
    }
}

#[cfg(test)]
mod tests {
    use skyisles_evolve::{AlgorithmConfig, Benchmark, Island, IslandConfig, TestFunction};

    use super::*;

    fn checkpoint(name: &str) -> Checkpoint {
        let problem = Benchmark::new(TestFunction::Sphere, 4);
        let config = IslandConfig::with_algorithm(AlgorithmConfig::by_name(name).unwrap());
        let island = Island::new(&problem, config, 1, 0).unwrap().snapshot();
        Checkpoint { island, epoch: 3, migrants_in: 4, migrants_out: 5, migrants_rejected: 6 }
    }

    const OWNER: Owner<'static> = Owner { run_id: "r1", island: 0, algorithm: "ga" };

    #[test]
    fn a_checkpoint_reads_back_only_as_its_own_island() {
        let c = checkpoint("ga");
        let bytes = encode(OWNER, &c).unwrap();
        assert_eq!(decode(&bytes, OWNER).unwrap(), c);
        for other in
            [Owner { island: 1, ..OWNER }, Owner { run_id: "r2", ..OWNER }, Owner { algorithm: "ipso", ..OWNER }]
        {
            let e = decode(&bytes, other).unwrap_err();
            assert!(matches!(e, CheckpointError::Owner { .. }), "{e}");
            assert!(e.to_string().contains("island 0 (ga) of run r1"), "{e}");
        }
    }

    #[test]
    fn damaged_files_are_refused_without_large_allocations() {
        let bytes = encode(OWNER, &checkpoint("ga")).unwrap();
        // Any 8 bytes overwritten anywhere: refused (checksum, or the header itself).
        for at in (0..bytes.len() - 8).step_by(97) {
            let mut damaged = bytes.clone();
            damaged[at..at + 8].copy_from_slice(&[0xA5; 8]);
            if damaged != bytes {
                assert!(decode(&damaged, OWNER).is_err(), "damage at {at} accepted");
            }
        }
        for cut in [0, 7, 20, bytes.len() - 1] {
            assert_eq!(decode(&bytes[..cut], OWNER).unwrap_err(), CheckpointError::Malformed("cut short"));
        }
        // A length field claiming 2^64 − 1 bytes fails on the file's real length.
        let mut huge = bytes.clone();
        let body_len_at = 8 + 4 + 2 + 2 + 1 + 2;
        huge[body_len_at..body_len_at + 8].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(decode(&huge, OWNER).is_err());
        let mut longer = bytes.clone();
        longer.push(0);
        assert_eq!(decode(&longer, OWNER).unwrap_err(), CheckpointError::Malformed("trailing bytes"));
    }

    #[test]
    fn write_then_read_and_a_missing_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("checkpoint.bin");
        assert!(read(&path, OWNER).unwrap().is_none());
        write(&path, OWNER, &checkpoint("ga")).unwrap();
        assert_eq!(read(&path, OWNER).unwrap().unwrap().unwrap(), checkpoint("ga"));
        assert_eq!(temporary(&path), dir.path().join("checkpoint.bin.tmp"));
        assert!(!temporary(&path).exists());
    }
}
