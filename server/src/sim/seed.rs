//! Seed derivation: how the seed of a trial, a maneuver or an attempt is
//! made from a batch's seed and an index. Pure integer arithmetic, so the
//! same batch seed gives the same trials on every machine and thread count.

/// SplitMix64 finaliser of `a ^ b·φ`: decorrelates seeds derived from
/// small integers (trial 0, 1, 2… of one batch seed).
pub fn mix_seed(a: u64, b: u64) -> u64 {
    let mut z = a ^ b.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_are_decorrelated() {
        let a = mix_seed(1, 0);
        let b = mix_seed(1, 1);
        assert_ne!(a, b);
        assert!((a ^ b).count_ones() > 16);
    }

    /// SplitMix64's published output for state 0x9E3779B97F4A7C15 (the
    /// first output from seed 0) is 0xE220A8397B1DCDAF.
    #[test]
    fn matches_splitmix64() {
        assert_eq!(mix_seed(0, 1), 0xE220_A839_7B1D_CDAF);
    }
}
