//! The zenoh keys of a run (see the crate docs' table).

use skyisles_transport::FrameKind;

/// The queryable on which coordinators take join requests.
pub const JOIN: &str = "skyisles/join";

/// The keys of one run.
#[derive(Debug, Clone)]
pub struct Keys {
    base: String,
}

impl Keys {
    /// The keys of run `run_id` (a checked run id: `[A-Za-z0-9-]`, so no key syntax).
    pub fn new(run_id: &str) -> Self {
        Self { base: format!("skyisles/run/{run_id}") }
    }

    /// The key a frame of `kind` travels on.
    pub fn data(&self, kind: FrameKind) -> String {
        match kind {
            FrameKind::Migrant(i) => format!("{}/d/m/{i}", self.base),
            FrameKind::Progress => format!("{}/d/p", self.base),
            FrameKind::Control => format!("{}/d/c", self.base),
        }
    }

    /// Every data key.
    pub fn all_data(&self) -> String {
        format!("{}/d/**", self.base)
    }

    /// The frame kind of a data key of this run, if it is one.
    pub fn kind_of(&self, key: &str) -> Option<FrameKind> {
        let rest = key.strip_prefix(&self.base)?.strip_prefix("/d/")?;
        match rest {
            "p" => Some(FrameKind::Progress),
            "c" => Some(FrameKind::Control),
            _ => rest.strip_prefix("m/")?.parse().ok().map(FrameKind::Migrant),
        }
    }

    /// The files queryable.
    pub fn files(&self) -> String {
        format!("{}/files", self.base)
    }

    /// The coordinator's liveliness token.
    pub fn coordinator_alive(&self) -> String {
        format!("{}/alive/coordinator", self.base)
    }

    /// Island `i`'s liveliness token.
    pub fn island_alive(&self, island: u32) -> String {
        format!("{}/alive/island/{island}", self.base)
    }

    /// Every island's liveliness token (with its proof, [`crate::Seal::prove`]).
    pub fn islands_alive(&self) -> String {
        format!("{}/alive/island/*/*", self.base)
    }

    /// The coordinator's liveliness token with any proof.
    pub fn coordinator_alive_any(&self) -> String {
        format!("{}/alive/coordinator/*", self.base)
    }

    /// The island a liveliness key names.
    pub fn island_of(&self, key: &str) -> Option<u32> {
        key.strip_prefix(&self.base)?.strip_prefix("/alive/island/")?.parse().ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_round_trip_and_refuse_others() {
        let k = Keys::new("r1");
        for kind in [FrameKind::Migrant(0), FrameKind::Migrant(255), FrameKind::Progress, FrameKind::Control] {
            assert_eq!(k.kind_of(&k.data(kind)), Some(kind));
        }
        assert_eq!(k.kind_of("skyisles/run/r2/d/p"), None);
        assert_eq!(k.kind_of("skyisles/run/r1/d/m/x"), None);
        assert_eq!(k.kind_of("skyisles/run/r1/d/q"), None);
        assert_eq!(k.island_of(&k.island_alive(7)), Some(7));
        assert_eq!(k.island_of("skyisles/run/r1/alive/coordinator"), None);
    }
}
