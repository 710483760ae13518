//! FNV-1a over the bits of a state, for bit-for-bit determinism checks
//! (`release --hash`, `run`, `soak`).

use tube_spline::NodeDofs;

/// FNV-1a (64-bit) over the little-endian bytes of `words`.
pub fn fnv1a(words: impl IntoIterator<Item = u64>) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for w in words {
        for b in w.to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

/// FNV-1a over the bits of value, d1, d2 (x, y, z each) of every `NodeDofs`.
pub fn hash_dofs(dofs: impl IntoIterator<Item = NodeDofs>) -> u64 {
    fnv1a(dofs.into_iter().flat_map(|d| {
        [d.value, d.d1, d.d2]
            .into_iter()
            .flat_map(|v| [v.x, v.y, v.z])
            .map(f64::to_bits)
    }))
}

#[cfg(test)]
mod tests {
    #[test]
    fn fnv1a_follows_its_definition() {
        // Empty input: the offset basis. Zero bytes leave the XOR a no-op, so
        // eight of them multiply by the prime eight times.
        const BASIS: u64 = 0xcbf2_9ce4_8422_2325;
        const PRIME: u64 = 0x0000_0100_0000_01b3;
        assert_eq!(super::fnv1a([]), BASIS);
        assert_eq!(super::fnv1a([0]), BASIS.wrapping_mul(PRIME.wrapping_pow(8)));
        // Order and every bit count.
        assert_ne!(super::fnv1a([1, 2]), super::fnv1a([2, 1]));
        assert_ne!(super::fnv1a([1 << 63]), super::fnv1a([0]));
    }
}
