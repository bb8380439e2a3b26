//! Percentiles as the benchmark reports them, and the CDF points of its plot.
//!
//! Every latency is an hdrhistogram ([`exo_shared::timing::Latency`], 3 significant
//! digits, 1 ns … 10 s). The stage binaries report `{"count", "p50", "p90", "p99",
//! "p999", "p9999", "max"}` in their summaries ([`Latency::to_json`]); the benchmark's
//! own runners add denser CDF points ([`cdf`]).

use exo_shared::timing::Latency;
use serde::{Deserialize, Serialize};

/// Percentile levels of the CDF points the benchmark's own runners write (100 = max).
pub const CDF_LEVELS: [f64; 17] =
    [0.0, 10.0, 25.0, 50.0, 75.0, 90.0, 95.0, 99.0, 99.5, 99.9, 99.95, 99.99, 99.995, 99.999, 99.9995, 99.9999, 100.0];

/// The percentiles of one latency, ns (all 0 when `count` is 0).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Percentiles {
    /// Values recorded.
    pub count: u64,
    /// Median, ns.
    pub p50: u64,
    /// 90th percentile, ns.
    pub p90: u64,
    /// 99th percentile, ns.
    pub p99: u64,
    /// 99.9th percentile, ns.
    pub p999: u64,
    /// 99.99th percentile, ns.
    pub p9999: u64,
    /// Largest value, ns.
    pub max: u64,
}

impl Percentiles {
    /// The percentiles of a histogram.
    pub fn of(l: &Latency) -> Self {
        Self::from_json(&l.to_json()).unwrap_or_default()
    }

    /// From a summary's latency object (`Latency::to_json`'s keys).
    pub fn from_json(v: &serde_json::Value) -> Option<Self> {
        serde_json::from_value(v.clone()).ok()
    }

    /// The values in order p50, p90, p99, p99.9, p99.99, max.
    pub fn values(&self) -> [u64; 6] {
        [self.p50, self.p90, self.p99, self.p999, self.p9999, self.max]
    }

    /// True when p50 ≤ p90 ≤ … ≤ max.
    pub fn is_monotonic(&self) -> bool {
        self.values().windows(2).all(|w| w[0] <= w[1])
    }

    /// (level %, ns) points of the CDF these percentiles give (level 100 = max).
    pub fn points(&self) -> Vec<(f64, u64)> {
        if self.count == 0 {
            return Vec::new();
        }
        [50.0, 90.0, 99.0, 99.9, 99.99, 100.0].into_iter().zip(self.values()).collect()
    }

    /// A percentile by its JSON key (`p50` … `max`).
    pub fn get(&self, key: &str) -> Option<u64> {
        Some(match key {
            "p50" => self.p50,
            "p90" => self.p90,
            "p99" => self.p99,
            "p999" => self.p999,
            "p9999" => self.p9999,
            "max" => self.max,
            _ => return None,
        })
    }
}

/// The JSON keys of [`Percentiles`]' values, in order.
pub const KEYS: [&str; 6] = ["p50", "p90", "p99", "p999", "p9999", "max"];

/// (level %, ns) at every [`CDF_LEVELS`] level that the histogram resolves (levels finer
/// than 1 / count are left out; 100 is the max). Empty when nothing was recorded.
pub fn cdf(l: &Latency) -> Vec<(f64, u64)> {
    let n = l.count();
    if n == 0 {
        return Vec::new();
    }
    let max = Percentiles::of(l).max;
    CDF_LEVELS
        .iter()
        .filter(|&&p| p >= 100.0 || (100.0 - p) / 100.0 >= 1.0 / n as f64)
        .map(|&p| (p, if p >= 100.0 { max } else { l.percentile(p) }))
        .collect()
}

/// [`cdf`] as a JSON array of `[level, ns]` pairs.
pub fn cdf_json(l: &Latency) -> serde_json::Value {
    serde_json::Value::Array(cdf(l).into_iter().map(|(p, v)| serde_json::json!([p, v])).collect())
}

/// Cycles per million: `events / cycles · 10⁶` (0 when there were no cycles).
pub fn per_million(events: u64, cycles: u64) -> f64 {
    if cycles == 0 { 0.0 } else { events as f64 * 1e6 / cycles as f64 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_histogram_are_monotonic_and_the_cdf_ends_at_the_max() {
        let mut l = Latency::new();
        for v in 1..=10_000u64 {
            l.record(v * 100);
        }
        let p = Percentiles::of(&l);
        assert_eq!(p.count, 10_000);
        assert!(p.is_monotonic(), "{p:?}");
        let c = cdf(&l);
        assert_eq!(c.last().unwrap().1, p.max);
        assert!(c.windows(2).all(|w| w[0].0 < w[1].0 && w[0].1 <= w[1].1), "{c:?}");
        // 10 000 values resolve 99.99 but not 99.999.
        assert!(c.iter().any(|&(l, _)| l == 99.99));
        assert!(!c.iter().any(|&(l, _)| l == 99.999));
    }

    #[test]
    fn an_empty_histogram_has_no_points() {
        let l = Latency::new();
        assert!(cdf(&l).is_empty());
        assert_eq!(Percentiles::of(&l), Percentiles::default());
        assert!(Percentiles::default().is_monotonic());
        assert_eq!(per_million(3, 0), 0.0);
        assert_eq!(per_million(3, 1_000_000), 3.0);
    }
}
