//! The run token and the seal every bridged payload carries.

use hmac::{Hmac, Mac};
use sha2::Sha256;

use crate::BridgeError;

/// A run's token: 32 hexadecimal digits (128 bits), printed by the coordinator and
/// given to `skyisles join`.
#[derive(Clone, PartialEq, Eq)]
pub struct Token(String);

impl std::fmt::Debug for Token {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Token(…)")
    }
}

impl Token {
    /// A fresh random token.
    pub fn generate() -> Result<Self, BridgeError> {
        let secret = skyisles_transport::RunSecret::generate()?;
        Ok(Self(String::from(secret)))
    }

    /// Checks a token given by the user (`--token`).
    pub fn parse(text: &str) -> Result<Self, BridgeError> {
        let text = text.trim();
        if text.len() != 32 || !text.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(BridgeError::Input {
                field: "--token",
                reason: "must be the 32 hexadecimal digits the coordinator printed".into(),
            });
        }
        Ok(Self(text.to_ascii_lowercase()))
    }

    /// The token's text.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

/// Seals and opens payloads with a run's token: `tag (32 bytes) ‖ body`, the tag an
/// HMAC-SHA-256 over the key, a zero byte and the body.
#[derive(Clone)]
pub struct Seal {
    mac: Hmac<Sha256>,
}

impl std::fmt::Debug for Seal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Seal(…)")
    }
}

const TAG: usize = 32;

impl Seal {
    /// The seal of `token`.
    pub fn new(token: &Token) -> Self {
        let mac = Hmac::<Sha256>::new_from_slice(token.0.as_bytes()).unwrap_or_else(|_| unreachable!());
        Self { mac }
    }

    fn tag(&self, key: &str, body: &[u8]) -> Hmac<Sha256> {
        let mut mac = self.mac.clone();
        mac.update(key.as_bytes());
        mac.update(&[0]);
        mac.update(body);
        mac
    }

    /// `body` sealed for `key`.
    pub fn seal(&self, key: &str, body: &[u8]) -> Vec<u8> {
        let tag = self.tag(key, body).finalize().into_bytes();
        let mut out = Vec::with_capacity(TAG + body.len());
        out.extend_from_slice(&tag);
        out.extend_from_slice(body);
        out
    }

    /// `key` with a proof of the token appended (`<key>/<32 hex digits>`): a liveliness
    /// token carries no payload to seal, so its key is what proves it is the run's. A
    /// peer without the token cannot make one (it can only repeat one it has seen while
    /// its owner holds it).
    pub fn prove(&self, key: &str) -> String {
        let tag = self.tag("skyisles liveliness", key.as_bytes()).finalize().into_bytes();
        let proof: String = tag[..16].iter().map(|b| format!("{b:02x}")).collect();
        format!("{key}/{proof}")
    }

    /// The key a proven key stands for, if its proof is this token's.
    pub fn proven<'a>(&self, proven: &'a str) -> Option<&'a str> {
        let (key, _) = proven.rsplit_once('/')?;
        (self.prove(key) == proven).then_some(key)
    }

    /// The body of `sealed` if it was sealed for `key` with this token.
    pub fn open<'a>(&self, key: &str, sealed: &'a [u8]) -> Option<&'a [u8]> {
        if sealed.len() < TAG {
            return None;
        }
        let (tag, body) = sealed.split_at(TAG);
        self.tag(key, body).verify_slice(tag).ok().map(|()| body)
    }
}

/// The sending side of one publisher's frames: each body goes out as
/// `stream (16 random bytes) ‖ sequence (u64, little-endian, from 1) ‖ body`, all of it
/// under the seal, so that a receiver can refuse a frame it has had (a replay) or one
/// older than the newest it has had (reordered), whoever sends it again.
#[derive(Debug)]
pub struct Stream {
    id: [u8; STREAM_ID],
    next: u64,
}

const STREAM_ID: usize = 16;
const SEQUENCE: usize = 8;

impl Stream {
    /// A new stream with a random id.
    pub fn new() -> Result<Self, BridgeError> {
        Ok(Self { id: skyisles_transport::RunSecret::generate()?.bytes(), next: 1 })
    }

    /// `body` as the stream's next frame, sealed for `key`.
    pub fn seal(&mut self, seal: &Seal, key: &str, body: &[u8]) -> Vec<u8> {
        let mut framed = Vec::with_capacity(STREAM_ID + SEQUENCE + body.len());
        framed.extend_from_slice(&self.id);
        framed.extend_from_slice(&self.next.to_le_bytes());
        framed.extend_from_slice(body);
        self.next += 1;
        seal.seal(key, &framed)
    }
}

/// Why a received frame was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dropped {
    /// Not sealed with the run's token for its key (or not a stream's frame).
    NotSealed,
    /// A frame of its stream at or below the newest one taken: replayed or reordered.
    Replayed,
}

/// The receiving side: the newest sequence number taken from each (key, stream).
#[derive(Debug, Default)]
pub struct Replays {
    newest: std::collections::HashMap<(String, [u8; STREAM_ID]), u64>,
}

impl Replays {
    /// The body of a stream's frame sealed for `key`, if it is sealed with the run's
    /// token and newer than every frame of its stream taken so far.
    pub fn open<'a>(&mut self, seal: &Seal, key: &str, sealed: &'a [u8]) -> Result<&'a [u8], Dropped> {
        let framed = seal.open(key, sealed).ok_or(Dropped::NotSealed)?;
        if framed.len() < STREAM_ID + SEQUENCE {
            return Err(Dropped::NotSealed);
        }
        let (id, rest) = framed.split_at(STREAM_ID);
        let (sequence, body) = rest.split_at(SEQUENCE);
        let id: [u8; STREAM_ID] = id.try_into().map_err(|_| Dropped::NotSealed)?;
        let sequence = u64::from_le_bytes(sequence.try_into().map_err(|_| Dropped::NotSealed)?);
        let newest = self.newest.entry((key.to_owned(), id)).or_insert(0);
        if sequence <= *newest {
            return Err(Dropped::Replayed);
        }
        *newest = sequence;
        Ok(body)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_seal_opens_only_with_its_token_and_key() {
        let a = Seal::new(&Token::generate().unwrap());
        let b = Seal::new(&Token::generate().unwrap());
        let sealed = a.seal("k/1", b"body");
        assert_eq!(a.open("k/1", &sealed), Some(&b"body"[..]));
        assert_eq!(b.open("k/1", &sealed), None, "another token");
        assert_eq!(a.open("k/2", &sealed), None, "another key");
        let mut flipped = sealed.clone();
        *flipped.last_mut().unwrap() ^= 1;
        assert_eq!(a.open("k/1", &flipped), None, "a changed body");
        assert_eq!(a.open("k/1", &sealed[..10]), None, "too short");
    }

    #[test]
    fn tokens_are_checked() {
        let t = Token::generate().unwrap();
        assert_eq!(Token::parse(t.as_str()).unwrap(), t);
        assert_eq!(Token::parse(&t.as_str().to_uppercase()).unwrap(), t);
        for bad in ["", "abc", &"g".repeat(32), &"a".repeat(33)] {
            let e = Token::parse(bad).unwrap_err().to_string();
            assert!(e.starts_with("--token:"), "{e}");
        }
    }

    #[test]
    fn replayed_and_reordered_frames_are_dropped() {
        let seal = Seal::new(&Token::generate().unwrap());
        let (mut a, mut b) = (Stream::new().unwrap(), Stream::new().unwrap());
        let first = a.seal(&seal, "k/1", b"one");
        let second = a.seal(&seal, "k/1", b"two");
        let mut replays = Replays::default();
        assert_eq!(replays.open(&seal, "k/1", &first), Ok(&b"one"[..]));
        assert_eq!(replays.open(&seal, "k/1", &first), Err(Dropped::Replayed), "the same frame again");
        assert_eq!(replays.open(&seal, "k/1", &second), Ok(&b"two"[..]));
        assert_eq!(replays.open(&seal, "k/1", &first), Err(Dropped::Replayed), "an older frame");
        // Another stream (another publisher, or a restarted one) has its own numbers.
        assert_eq!(replays.open(&seal, "k/1", &b.seal(&seal, "k/1", b"b")), Ok(&b"b"[..]));
        // The numbers are under the seal: a changed one is no frame at all.
        let mut forged = a.seal(&seal, "k/1", b"three");
        forged[32 + 16] ^= 0x7f;
        assert_eq!(replays.open(&seal, "k/1", &forged), Err(Dropped::NotSealed));
        assert_eq!(replays.open(&seal, "k/1", &seal.seal("k/1", b"short")), Err(Dropped::NotSealed));
    }

    #[test]
    fn liveliness_keys_carry_a_proof_of_the_token() {
        let (a, b) = (Seal::new(&Token::generate().unwrap()), Seal::new(&Token::generate().unwrap()));
        let key = "skyisles/run/r/alive/island/3";
        let proven = a.prove(key);
        assert!(proven.starts_with(key) && proven.len() == key.len() + 33, "{proven}");
        assert_eq!(a.proven(&proven), Some(key));
        assert_eq!(b.proven(&proven), None, "another token");
        assert_eq!(a.proven(&proven.replace("/3/", "/4/")), None, "another island");
        assert_eq!(a.proven(key), None, "no proof");
    }
}
