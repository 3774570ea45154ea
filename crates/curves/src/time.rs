//! The time column of a take: a Live Link Face timecode, seconds, or a frame number.

/// What a take's time column holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeKind {
    /// `Timecode`: `HH:MM:SS:FF` with an optional fraction of a frame (`07:44:57:02.944`), as
    /// Live Link Face writes it; `;` before the frames (drop-frame) is read the same.
    Timecode,
    /// `time`: seconds, any decimal number.
    Seconds,
    /// `frame`: an integer frame number.
    Frame,
}

impl TimeKind {
    /// The kind of a header cell, if it names a time column (`Timecode`, `time`, `frame`, any
    /// case).
    pub(crate) fn of_header(name: &str) -> Option<Self> {
        match name.to_ascii_lowercase().as_str() {
            "timecode" => Some(TimeKind::Timecode),
            "time" => Some(TimeKind::Seconds),
            "frame" => Some(TimeKind::Frame),
            _ => None,
        }
    }
}

/// One time cell, read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Stamp {
    /// A timecode's whole seconds since midnight (the frames field is not converted: its rate is
    /// not in the file).
    Timecode {
        /// `HH·3600 + MM·60 + SS`.
        second: u32,
    },
    /// Seconds.
    Seconds(f64),
    /// A frame number.
    Frame(i64),
}

/// Reads a time cell of `kind`, or says what is wrong with it.
pub(crate) fn parse(kind: TimeKind, cell: &str) -> Result<Stamp, String> {
    match kind {
        TimeKind::Timecode => parse_timecode(cell),
        TimeKind::Seconds => match cell.parse::<f64>() {
            Ok(s) if s.is_finite() => Ok(Stamp::Seconds(s)),
            _ => Err(format!("\"{cell}\" is not a time in seconds")),
        },
        TimeKind::Frame => cell
            .parse::<i64>()
            .map(Stamp::Frame)
            .map_err(|_| format!("\"{cell}\" is not a whole frame number")),
    }
}

fn parse_timecode(cell: &str) -> Result<Stamp, String> {
    let bad = || format!("\"{cell}\" is not a timecode (HH:MM:SS:FF, e.g. 07:44:57:02.944)");
    let fields: Vec<&str> = cell.split([':', ';']).collect();
    let [h, m, s, f] = fields.as_slice() else {
        return Err(bad());
    };
    let whole = |t: &str, max: u32| t.parse::<u32>().ok().filter(|&v| v < max);
    let (Some(h), Some(m), Some(s)) = (whole(h, 24), whole(m, 60), whole(s, 60)) else {
        return Err(bad());
    };
    match f.parse::<f64>() {
        Ok(frames) if frames.is_finite() && frames >= 0.0 => Ok(Stamp::Timecode {
            second: h * 3600 + m * 60 + s,
        }),
        _ => Err(bad()),
    }
}

/// Estimates the rows per second of a take from its time stamps, fed in row order: from the
/// first and last time for seconds; for timecodes, the median number of rows in the whole
/// seconds between the first and the last (which are usually partial). Frame numbers carry no
/// rate. Memory is bounded by the number of distinct counts, not the rows.
#[derive(Debug, Default)]
pub(crate) struct RateEstimate {
    first: Option<Stamp>,
    last: Option<Stamp>,
    rows: usize,
    /// Rows seen in the current whole second of a timecode.
    in_second: usize,
    /// How many interior whole seconds had each row count.
    histogram: std::collections::BTreeMap<usize, usize>,
    /// True once the first (partial) second of a timecode is over.
    past_first_second: bool,
}

impl RateEstimate {
    pub(crate) fn add(&mut self, stamp: Stamp) {
        if let (Some(Stamp::Timecode { second: before }), Stamp::Timecode { second }) =
            (self.last, stamp)
            && second != before
        {
            if self.past_first_second {
                *self.histogram.entry(self.in_second).or_default() += 1;
            }
            self.past_first_second = true;
            self.in_second = 0;
        }
        self.in_second += 1;
        self.first.get_or_insert(stamp);
        self.last = Some(stamp);
        self.rows += 1;
    }

    /// Rows per second, when the stamps tell.
    pub(crate) fn rate(&self) -> Option<f64> {
        match (self.first?, self.last?) {
            (Stamp::Seconds(a), Stamp::Seconds(b)) if b > a && self.rows > 1 => {
                Some((self.rows - 1) as f64 / (b - a))
            }
            (Stamp::Timecode { .. }, Stamp::Timecode { .. }) => {
                let seconds: usize = self.histogram.values().sum();
                let mut seen = 0;
                for (&count, &n) in &self.histogram {
                    seen += n;
                    if 2 * seen > seconds {
                        return Some(count as f64);
                    }
                }
                None
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timecodes_are_read() {
        assert_eq!(
            parse(TimeKind::Timecode, "07:44:57:02.944"),
            Ok(Stamp::Timecode {
                second: 7 * 3600 + 44 * 60 + 57
            })
        );
        assert!(parse(TimeKind::Timecode, "01:02:03;04").is_ok());
        for bad in ["07:44:57", "07:61:00:00", "a:b:c:d", "07:44:57:-1", ""] {
            assert!(parse(TimeKind::Timecode, bad).is_err(), "{bad}");
        }
        assert!(parse(TimeKind::Seconds, "NaN").is_err());
        assert!(parse(TimeKind::Frame, "1.5").is_err());
    }

    #[test]
    fn rates_come_from_the_stamps() {
        let mut seconds = RateEstimate::default();
        (0..121).for_each(|i| seconds.add(Stamp::Seconds(f64::from(i) / 60.0)));
        assert!((seconds.rate().unwrap() - 60.0).abs() < 1e-9);

        // 60 rows a second for four seconds, starting and ending mid-second.
        let mut timecode = RateEstimate::default();
        (25..25 + 240).for_each(|i| timecode.add(Stamp::Timecode { second: i / 60 }));
        assert_eq!(timecode.rate(), Some(60.0));

        let mut frames = RateEstimate::default();
        (0..10).for_each(|i| frames.add(Stamp::Frame(i)));
        assert_eq!(frames.rate(), None);
    }
}
