//! Helpers for tests: a seeded RNG so every random test is reproducible.

pub mod fuzz;

/// SplitMix64: tiny, seeded, good enough to draw test matrices.
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator with the given seed.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let u = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }
}

/// Power-basis coefficients (ξ⁰ … ξ⁵) of the six quintic Hermite functions
/// (Eq. 31-32), written out independently of `basis`'s Horner forms.
pub const HERMITE_POWER_COEFFS: [[f64; 6]; 6] = [
    [1.0, 0.0, 0.0, -10.0, 15.0, -6.0],
    [0.0, 1.0, 0.0, -6.0, 8.0, -3.0],
    [0.0, 0.0, 0.5, -1.5, 1.5, -0.5],
    [0.0, 0.0, 0.0, 10.0, -15.0, 6.0],
    [0.0, 0.0, 0.0, -4.0, 7.0, -3.0],
    [0.0, 0.0, 0.0, 0.5, -1.0, 0.5],
];

/// The peer benchmark's cantilever as a Timoshenko beam (L = 1 m, solid
/// r = 1 cm, E = 1e6 Pa, ν = 0.5, ρ = 1000 kg/m³, `Fixed` at node 0,
/// dt = 1e-3) on `rest`.
pub fn peer_cantilever(elements: usize, rest: crate::RestShape) -> crate::beam::BeamConfig {
    crate::beam::BeamConfig {
        length: 1.0,
        inner_radius: 0.0,
        outer_radius: 0.01,
        material: crate::beam::BeamMaterial::from_poisson(1e6, 0.5, 1000.0)
            .expect("valid material"),
        elements,
        rest,
        supports: vec![crate::Support::fixed(0)],
        newmark: crate::Newmark::average_acceleration(1e-3),
        theory: crate::beam::BeamTheory::Timoshenko,
    }
}

/// The first root of `β tan β = r` in `(0, π/2)`: the first axial mode of a
/// Fixed-free string with an end mass, `r = m_string / m_body` (Newton from
/// a start on the right side of the root).
pub fn end_mass_beta(r: f64) -> f64 {
    let half_pi = std::f64::consts::FRAC_PI_2;
    let mut b = if r < 1.0 {
        r.sqrt()
    } else {
        half_pi * r / (1.0 + r)
    };
    for _ in 0..100 {
        let f = b * b.tan() - r;
        let df = b.tan() + b / b.cos().powi(2);
        let next = (b - f / df).clamp(1e-12, half_pi - 1e-12);
        if (next - b).abs() < 1e-15 {
            break;
        }
        b = next;
    }
    b
}
