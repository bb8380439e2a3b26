//! Sliding-window latency percentiles: one hdrhistogram per second of publish time, the
//! last few merged on demand.

use exo_shared::timing::Latency;
use exo_shared::wire::LatencySummary;
use std::collections::VecDeque;

const NS_PER_S: u64 = 1_000_000_000;

/// Percentiles over the last `span_s` seconds, keyed by each sample's own publish stamp
/// (so a monitor that reads late still files a sample under the second it happened in).
#[derive(Debug, Clone)]
pub struct SlidingLatency {
    span_s: u64,
    /// (second of CLOCK_MONOTONIC, histogram of the samples stamped in it), oldest first.
    buckets: VecDeque<(u64, Latency)>,
    /// Emptied histograms kept for reuse (a histogram is ≈ 200 kB).
    spare: Vec<Latency>,
}

impl SlidingLatency {
    /// A window of `span_s` seconds (at least 1).
    pub fn new(span_s: u64) -> Self {
        Self { span_s: span_s.max(1), buckets: VecDeque::new(), spare: Vec::new() }
    }

    /// The window length, s.
    pub fn span_s(&self) -> u64 {
        self.span_s
    }

    /// Records `value_ns` of a sample published at `stamp_ns`.
    pub fn record(&mut self, stamp_ns: u64, value_ns: u64) {
        let sec = stamp_ns / NS_PER_S;
        if let Some((_, h)) = self.buckets.iter_mut().rev().find(|(s, _)| *s == sec) {
            h.record(value_ns);
            return;
        }
        let newest = self.buckets.back().map(|(s, _)| *s);
        if newest.is_some_and(|n| sec < n) {
            // Older than the newest second and not in the window any more: too old to count.
            if newest.is_some_and(|n| sec + self.span_s <= n) {
                return;
            }
            // A late sample of a second without a bucket: file it in the oldest bucket
            // after it (percentiles only care about the set of values).
            if let Some((_, h)) = self.buckets.iter_mut().find(|(s, _)| *s > sec) {
                h.record(value_ns);
            }
            return;
        }
        while self.buckets.front().is_some_and(|(s, _)| s + self.span_s <= sec) {
            let (_, mut h) = self.buckets.pop_front().expect("checked non-empty");
            h.reset();
            self.spare.push(h);
        }
        let mut h = self.spare.pop().unwrap_or_default();
        h.record(value_ns);
        self.buckets.push_back((sec, h));
    }

    /// The histogram of the samples of the last `span_s` seconds before `now_ns`.
    pub fn merged(&self, now_ns: u64) -> Latency {
        let now_s = now_ns / NS_PER_S;
        let mut out = Latency::new();
        for (s, h) in &self.buckets {
            if s + self.span_s > now_s {
                out.add(h);
            }
        }
        out
    }

    /// p50, p99, p99.9 and max of the window ending at `now_ns`.
    pub fn summary(&self, now_ns: u64) -> LatencySummary {
        self.merged(now_ns).summary()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn old_seconds_leave_the_window() {
        let mut w = SlidingLatency::new(5);
        for s in 0..10u64 {
            for i in 0..100 {
                // Second s holds values around (s + 1) µs.
                w.record(s * NS_PER_S + i * 1000, (s + 1) * 1000);
            }
        }
        let now = 9 * NS_PER_S + 500_000_000;
        let m = w.summary(now);
        assert_eq!(m.count, 500, "seconds 5..=9");
        assert!(m.p50_ns >= 7000 && m.p50_ns <= 8010, "{m:?}");
        assert!(m.max_ns >= 9990 && m.max_ns <= 10_010, "{m:?}");
        // Far in the future, nothing is left.
        assert_eq!(w.summary(100 * NS_PER_S).count, 0);
    }

    #[test]
    fn late_samples_count_while_in_the_window() {
        let mut w = SlidingLatency::new(3);
        w.record(10 * NS_PER_S, 1000);
        w.record(12 * NS_PER_S, 1000);
        w.record(11 * NS_PER_S, 5000); // late, no bucket for second 11
        w.record(2 * NS_PER_S, 9000); // far too old
        let m = w.summary(12 * NS_PER_S);
        assert_eq!(m.count, 3);
        assert!(m.max_ns < 6000);
    }
}
