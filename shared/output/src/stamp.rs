//! UTC time stamps (jiff): the date and time part of generated run ids,
//! `20261213-123501`, and the Unix-seconds clock of records.

use jiff::Timestamp;

/// `t` in UTC as `YYYYMMDD-HHMMSS`.
pub fn utc_stamp(t: Timestamp) -> String {
    t.strftime("%Y%m%d-%H%M%S").to_string()
}

/// Seconds since the Unix epoch, now (the clock of a run's `started_unix_s` and of
/// `migrations.csv`'s `time_s`); 0 on a clock set before 1970.
pub fn unix_now_s() -> f64 {
    Timestamp::now().as_duration().as_secs_f64().max(0.0)
}

/// A run id for a run started now by this process: the UTC date and time, and the
/// process id (`20261213-123501-4242`).
pub fn generated_run_id() -> String {
    format!("{}-{}", utc_stamp(Timestamp::now()), std::process::id())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_are_utc_calendar_dates() {
        let at = |s: i64| utc_stamp(Timestamp::from_second(s).unwrap());
        assert_eq!(at(0), "19700101-000000");
        assert_eq!(at(951_782_400), "20000229-000000");
        assert_eq!(at(1_765_629_301), "20251213-123501");
        assert_eq!(at(4_102_444_799), "20991231-235959");
        let id = generated_run_id();
        assert!(id.starts_with("20") && id.ends_with(&format!("-{}", std::process::id())), "{id}");
    }
}
