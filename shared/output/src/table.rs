//! CSV through the `csv` crate with serde rows. Every table skyisles writes has its
//! header written explicitly (so an empty table still has one) and `\n` line ends.
//!
//! Numbers keep the formats the files have always had: [`display`] writes a float as
//! Rust's `Display` does (`29`, `28.812345678901234`, `NaN`), not as the `csv` crate's
//! default (`29.0`); [`fixed6`] writes six decimals; [`finite_or_empty`] leaves a
//! non-finite value's field empty.

use std::fmt::Display;
use std::io::{Read, Write};
use std::path::Path;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::{OutputError, write_atomic};

/// A CSV writer without automatic header and with `\n` line ends.
pub(crate) fn writer<W: Write>(w: W, capacity: usize) -> csv::Writer<W> {
    csv::WriterBuilder::new()
        .has_headers(false)
        .terminator(csv::Terminator::Any(b'\n'))
        .buffer_capacity(capacity)
        .from_writer(w)
}

/// A CSV reader of headerless records of any length (malformed ones are skipped by
/// the caller).
pub(crate) fn reader<R: Read>(r: R) -> csv::Reader<R> {
    csv::ReaderBuilder::new().has_headers(false).flexible(true).from_reader(r)
}

/// `header` then one line per row, as bytes.
pub fn to_bytes<R: Serialize>(header: &[&str], rows: impl IntoIterator<Item = R>) -> Result<Vec<u8>, csv::Error> {
    let mut w = writer(Vec::new(), 8 * 1024);
    w.write_record(header)?;
    for row in rows {
        w.serialize(row)?;
    }
    w.into_inner().map_err(|e| csv::Error::from(e.into_error()))
}

/// Writes a table atomically.
pub fn write_csv<R: Serialize>(
    path: &Path,
    header: &[&str],
    rows: impl IntoIterator<Item = R>,
) -> Result<(), OutputError> {
    let bytes =
        to_bytes(header, rows).map_err(|e| OutputError::Encode { path: path.to_path_buf(), reason: e.to_string() })?;
    write_atomic(path, &bytes)
}

/// Serializes a value with its `Display` form (floats: `29`, not `29.0`).
pub fn display<T: Display, S: Serializer>(value: &T, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(value)
}

/// Serializes a float with six decimals.
pub fn fixed6<S: Serializer>(value: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(&format_args!("{value:.6}"))
}

/// Serializes a finite float with its `Display` form, anything else as an empty field.
pub fn finite_or_empty<S: Serializer>(value: &f64, s: S) -> Result<S::Ok, S::Error> {
    if value.is_finite() { s.collect_str(value) } else { s.serialize_str("") }
}

/// A flag written as `1` or `0` (read: `1` is true, anything else false).
pub mod one_zero {
    use super::*;

    /// Writes `1` or `0`.
    pub fn serialize<S: Serializer>(value: &bool, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u8(u8::from(*value))
    }

    /// Reads `1` as true.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<bool, D::Error> {
        Ok(std::borrow::Cow::<'de, str>::deserialize(d)? == "1")
    }
}

/// The header a serde row type produces (its field names), for tests that hold a
/// table's written header to its row type.
pub fn header_of<R: Serialize>(row: &R) -> Result<String, csv::Error> {
    let mut w = csv::WriterBuilder::new().from_writer(Vec::new());
    w.serialize(row)?;
    let bytes = w.into_inner().map_err(|e| csv::Error::from(e.into_error()))?;
    Ok(String::from_utf8_lossy(&bytes).lines().next().unwrap_or_default().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize)]
    struct Row {
        label: &'static str,
        #[serde(serialize_with = "display")]
        x: f64,
        #[serde(serialize_with = "fixed6")]
        t: f64,
        #[serde(serialize_with = "finite_or_empty")]
        ci: f64,
        ok: bool,
    }

    #[test]
    fn numbers_keep_their_display_form_and_fields_are_quoted_when_needed() {
        let rows = [
            Row { label: "36 dBW", x: 29.0, t: 0.125, ci: f64::NAN, ok: true },
            Row { label: "a,b", x: 28.812_345_678_901_23, t: 1.0 / 3.0, ci: 1e-7, ok: false },
        ];
        let text = String::from_utf8(to_bytes(&["label", "x", "t", "ci", "ok"], rows).unwrap()).unwrap();
        assert_eq!(
            text,
            "label,x,t,ci,ok\n36 dBW,29,0.125000,,true\n\"a,b\",28.81234567890123,0.333333,0.0000001,false\n"
        );
        let empty = to_bytes::<Row>(&["label"], []).unwrap();
        assert_eq!(empty, b"label\n");
    }
}
