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

    /// The body of `sealed` if it was sealed for `key` with this token.
    pub fn open<'a>(&self, key: &str, sealed: &'a [u8]) -> Option<&'a [u8]> {
        if sealed.len() < TAG {
            return None;
        }
        let (tag, body) = sealed.split_at(TAG);
        self.tag(key, body).verify_slice(tag).ok().map(|()| body)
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
}
