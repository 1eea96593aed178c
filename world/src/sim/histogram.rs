//! A log-binned histogram of non-negative samples, for percentiles over runs too long to keep
//! every sample: a thousand UAVs over 60 000 ticks would be 480 MB of `f64`s, where one
//! histogram per UAV is a few kilobytes. Each octave is split into 128 bins by the top seven
//! bits of the sample's mantissa, so a percentile read from it (the upper edge of the sample's
//! bin) is at most 1/128 (0.8 %) above that sample. Samples below 2⁻²⁰ share one bin, read as
//! the largest of them; the largest sample is kept exactly, and no percentile lies above it.

/// Samples below this [the samples' unit] share the first bin: 2⁻²⁰, about a micrometre when
/// the samples are metres.
const FLOOR: f64 = 1.0 / (1u64 << 20) as f64;

/// Bins per octave, as a power of two.
const SUB_BITS: u32 = 7;

/// Mantissa bits below a bin's.
const SHIFT: u32 = 52 - SUB_BITS;

/// Octaves above [`FLOOR`] with bins of their own (up to 2²⁰); larger samples share the last.
const OCTAVES: u64 = 40;

const LAST_BIN: usize = (OCTAVES << SUB_BITS) as usize;

#[derive(Debug, Clone, Default, PartialEq)]
pub struct LogHistogram {
    /// Samples per bin; grown to the highest bin used.
    counts: Vec<u32>,
    total: u64,
    /// The largest sample in the first bin (below [`FLOOR`]).
    max_below_floor: f64,
    max: f64,
}

impl LogHistogram {
    /// Adds one sample; NaN is not a sample and is ignored.
    pub fn record(&mut self, v: f64) {
        if v.is_nan() {
            return;
        }
        let v = v.max(0.0);
        let bin = bin_of(v);
        if bin >= self.counts.len() {
            self.counts.resize(bin + 1, 0);
        }
        self.counts[bin] += 1;
        if bin == 0 {
            self.max_below_floor = self.max_below_floor.max(v);
        }
        self.max = self.max.max(v);
        self.total += 1;
    }

    /// The largest sample, exactly; `None` without samples.
    pub fn max(&self) -> Option<f64> {
        (self.total > 0).then_some(self.max)
    }

    /// The nearest-rank `p`-quantile (`p` in (0, 1]): the upper edge of the bin holding the
    /// ⌈p·n⌉-th smallest sample (in the first bin, its largest sample), at most the largest
    /// sample; `None` without samples.
    pub fn quantile(&self, p: f64) -> Option<f64> {
        if self.total == 0 {
            return None;
        }
        let rank = ((p * self.total as f64).ceil() as u64).clamp(1, self.total);
        let mut below = 0;
        let bin = self.counts.iter().position(|&c| {
            below += u64::from(c);
            below >= rank
        })?;
        Some(if bin == 0 { self.max_below_floor } else { upper_edge(bin).min(self.max) })
    }
}

/// The bin of sample `v` ≥ 0: 0 below [`FLOOR`], then [`SUB_BITS`] bits of mantissa per
/// octave (the bit patterns of positive `f64`s are in the order of their values).
fn bin_of(v: f64) -> usize {
    if v < FLOOR {
        return 0;
    }
    let above = (v.to_bits() - FLOOR.to_bits()) >> SHIFT;
    (above as usize + 1).min(LAST_BIN)
}

/// The smallest value above every sample of `bin` ≥ 1 (infinite for the last, open-ended bin).
fn upper_edge(bin: usize) -> f64 {
    if bin == LAST_BIN {
        return f64::INFINITY;
    }
    f64::from_bits(FLOOR.to_bits() + ((bin as u64) << SHIFT))
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_common::summary::Percentiles;

    #[test]
    fn quantiles_are_the_nearest_rank_sample_to_within_a_bin() {
        // A spread over five decades, in a scrambled order.
        let samples: Vec<f64> = (1..=1000u64).map(|i| 1e-5 * 1.012f64.powi(((i * 7919) % 1000) as i32)).collect();
        let mut h = LogHistogram::default();
        samples.iter().for_each(|&v| h.record(v));
        let exact = Percentiles::of(&mut samples.clone());
        for (p, want) in [(0.5, exact.p50), (0.99, exact.p99)] {
            let got = h.quantile(p).unwrap();
            assert!(got >= want && got <= want * (1.0 + 1.0 / 128.0), "p{p}: {got} for {want}");
        }
        let top = samples.iter().copied().fold(0.0, f64::max);
        assert_eq!((h.max(), h.quantile(1.0), h.total), (Some(top), Some(top), 1000));
    }

    #[test]
    fn a_known_sequence_reads_back() {
        let mut h = LogHistogram::default();
        // 1, 2, …, 100 cm: p50 is 50 cm and p99 99 cm, up to a bin's width.
        (1..=100).rev().for_each(|i| h.record(f64::from(i) / 100.0));
        let (p50, p99) = (h.quantile(0.5).unwrap(), h.quantile(0.99).unwrap());
        assert!((0.5..=0.5 * (1.0 + 1.0 / 128.0)).contains(&p50), "{p50}");
        assert!((0.99..=0.99 * (1.0 + 1.0 / 128.0)).contains(&p99), "{p99}");
        assert_eq!(h.max(), Some(1.0));
        // One value: every quantile is that value, exactly (the bin's edge is kept below it).
        let mut one = LogHistogram::default();
        one.record(0.0123);
        assert_eq!((one.quantile(0.5), one.quantile(0.99), one.max()), (Some(0.0123), Some(0.0123), Some(0.0123)));
    }

    #[test]
    fn tiny_huge_and_missing_samples() {
        let mut h = LogHistogram::default();
        assert_eq!((h.quantile(0.5), h.max()), (None, None));
        h.record(f64::NAN);
        assert_eq!(h.total, 0, "NaN is no sample");
        h.record(0.0);
        h.record(1e-9);
        h.record(1e-12);
        h.record(0.5);
        assert_eq!(h.quantile(0.5), Some(1e-9), "below the floor: the largest sample there");
        assert_eq!(h.quantile(0.25), Some(1e-9));
        h.record(f64::INFINITY);
        h.record(1e300);
        assert!(h.counts.len() <= LAST_BIN + 1, "huge samples share the last bin");
        assert_eq!((h.quantile(1.0), h.max()), (Some(f64::INFINITY), Some(f64::INFINITY)));
        assert_eq!(bin_of(FLOOR), 1);
        assert_eq!(bin_of(2.0 * FLOOR), 1 + 128, "one octave up, 128 bins on");
        assert_eq!(upper_edge(1), FLOOR * (1.0 + 1.0 / 128.0));
    }
}
