//! The date written into outputs: today's UTC date, or the date of `SOURCE_DATE_EPOCH`
//! (reproducible-builds.org: a whole number of seconds since 1970-01-01 UTC; a value
//! that is not one is an error, not silently today), so that outputs can be made
//! byte-reproducible.

use crate::error::CliError;

/// The last second of 9999-12-31 UTC: the latest date with a four-digit year.
const LAST_SECOND: i64 = 253_402_300_799;

/// The ISO 8601 date of `SOURCE_DATE_EPOCH` when set, else of the system clock.
pub fn today() -> Result<String, CliError> {
    let seconds = match std::env::var("SOURCE_DATE_EPOCH") {
        Ok(text) => text
            .parse::<i64>()
            .ok()
            .filter(|s| (0..=LAST_SECOND).contains(s))
            .ok_or_else(|| {
                CliError::Usage(format!(
                    "SOURCE_DATE_EPOCH: '{}' is not a whole number of seconds in [0, {LAST_SECOND}]",
                    super::escape_controls(&text)
                ))
            })?,
        Err(std::env::VarError::NotPresent) => std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs() as i64)
            .unwrap_or(0),
        Err(std::env::VarError::NotUnicode(_)) => {
            return Err(CliError::Usage("SOURCE_DATE_EPOCH: not valid UTF-8".into()))
        }
    };
    Ok(civil_date(seconds))
}

/// `seconds` since 1970-01-01 as YYYY-MM-DD (Howard Hinnant's `civil_from_days`).
fn civil_date(seconds: i64) -> String {
    let z = seconds.div_euclid(86_400) + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02}")
}

#[cfg(test)]
mod tests {
    use super::civil_date;

    #[test]
    fn dates_of_known_epochs() {
        assert_eq!(civil_date(0), "1970-01-01");
        assert_eq!(civil_date(1_797_120_000), "2026-12-13");
        // 2000-02-29 (a leap day of a century divisible by 400) and the last second.
        assert_eq!(civil_date(951_782_400), "2000-02-29");
        assert_eq!(civil_date(super::LAST_SECOND), "9999-12-31");
    }
}
