//! Gap counting on a stream's `seq`: every sample of the pipeline carries its publisher's
//! counter, so a reader knows exactly how many samples it did not get.

/// What one sample's `seq` said about the stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeqEvent {
    /// The first sample seen.
    First,
    /// The next one (`seq` = last + 1).
    Next,
    /// `n` samples between the last one and this one were not received (overwritten in the
    /// reader's buffer while it did not read).
    Gap(u64),
    /// The same `seq` again: a re-publication (the lock-step plant re-sends a waiting state).
    Repeat,
    /// A `seq` below the last one: the publisher restarted (a new run on the same prefix).
    Restart,
}

/// Counts received and lost samples of one stream.
///
/// Lost = the sum of the gaps between consecutive received `seq`s. Samples published before
/// the first one received (before attaching) are not "lost": the monitor was not there.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SeqTracker {
    /// Samples received (re-publications included).
    pub received: u64,
    /// Samples missed between received ones.
    pub lost: u64,
    /// Re-publications of the same `seq`.
    pub repeats: u64,
    /// Times the publisher's counter went back (a restarted publisher).
    pub restarts: u64,
    /// `seq` of the first sample received (of the current publisher run).
    pub first: Option<u64>,
    /// `seq` of the last sample received.
    pub last: Option<u64>,
}

impl SeqTracker {
    /// Accounts for one received sample.
    pub fn push(&mut self, seq: u64) -> SeqEvent {
        self.received += 1;
        let ev = match self.last {
            None => {
                self.first = Some(seq);
                SeqEvent::First
            }
            Some(l) if seq == l + 1 => SeqEvent::Next,
            Some(l) if seq > l + 1 => {
                self.lost += seq - l - 1;
                SeqEvent::Gap(seq - l - 1)
            }
            Some(l) if seq == l => {
                self.repeats += 1;
                SeqEvent::Repeat
            }
            Some(_) => {
                self.restarts += 1;
                self.first = Some(seq);
                SeqEvent::Restart
            }
        };
        self.last = Some(seq);
        ev
    }

    /// The counters as JSON: `{"received", "lost", "first_seq", "last_seq", "restarts"}`.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "received": self.received,
            "lost": self.lost,
            "first_seq": self.first,
            "last_seq": self.last,
            "restarts": self.restarts,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_are_counted_exactly() {
        let mut t = SeqTracker::default();
        assert_eq!(t.push(5), SeqEvent::First);
        assert_eq!(t.push(6), SeqEvent::Next);
        assert_eq!(t.push(10), SeqEvent::Gap(3));
        assert_eq!(t.push(11), SeqEvent::Next);
        assert_eq!(t.push(4107), SeqEvent::Gap(4095));
        assert_eq!(t.received, 5);
        assert_eq!(t.lost, 3 + 4095);
        assert_eq!((t.first, t.last), (Some(5), Some(4107)));
    }

    #[test]
    fn samples_before_attaching_are_not_lost() {
        let mut t = SeqTracker::default();
        t.push(70_000);
        t.push(70_001);
        assert_eq!(t.lost, 0);
    }

    #[test]
    fn repeats_and_restarts_are_not_losses() {
        let mut t = SeqTracker::default();
        t.push(0);
        t.push(1);
        assert_eq!(t.push(1), SeqEvent::Repeat);
        assert_eq!(t.push(2), SeqEvent::Next);
        assert_eq!(t.push(0), SeqEvent::Restart);
        assert_eq!(t.push(1), SeqEvent::Next);
        assert_eq!((t.received, t.lost, t.repeats, t.restarts), (6, 0, 1, 1));
        assert_eq!(t.first, Some(0));
        let j = t.to_json();
        assert_eq!(j["received"], 6);
        assert_eq!(j["lost"], 0);
        assert_eq!(j["last_seq"], 1);
    }
}
