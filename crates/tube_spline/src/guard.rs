//! The energy guard: a cheap per-step check that a tube's energy stays
//! within what its inputs supply.
//!
//! Under constant loads and without prescribed motion the trapezoidal rule
//! conserves `H = T + U - Sᵀ X` exactly (damping only lowers it), so a
//! step that raises `H` beyond round-off has gone wrong whatever the state
//! looks like: a NaN-free blow-up, a corrupted state, a model bug. The
//! guard takes its reference one check after every change of the inputs
//! ([`EnergyGuard::inputs_changed`]: loads, parameters, a reset, `dt`),
//! when the step that blends the old and the new loads is behind it, and
//! then checks `H ≤ H_ref + tol` every `every` steps. It stands down for
//! other Newmark parameters (they conserve a modified energy, not `H`) and
//! while a support is driven (prescribed motion does work). Each check is
//! one allocation-free pass over the state ([`TubeModel::total_energy`],
//! [`TubeModel::load_work`]).

use crate::TubeModel;
use crate::error::TubeError;

/// Relative slack of the check: 10⁶ undamped steps drift by ~1e-9.
pub const ENERGY_TOLERANCE: f64 = 1e-7;

/// Absolute slack \[J\]: a tube at rest far from its rest shape (moved
/// rigidly, or pushed out of a contact) stores `~1e-15 J` of round-off in
/// `½ xᵀ K x` that a relative test on so small an `H` would call growth.
pub const ENERGY_FLOOR: f64 = 1e-12;

/// See the module docs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnergyGuard {
    reference: Option<f64>,
    every: u32,
    count: u32,
}

impl Default for EnergyGuard {
    fn default() -> Self {
        Self::new(16)
    }
}

impl EnergyGuard {
    /// Check every `every` steps (at least 1).
    pub fn new(every: u32) -> Self {
        Self {
            reference: None,
            every: every.max(1),
            count: 0,
        }
    }

    /// Loads, parameters or the state changed: take a new reference.
    pub fn inputs_changed(&mut self) {
        self.reference = None;
        self.count = 0;
    }

    /// The reference `H_ref` \[J\], once taken.
    pub fn reference(&self) -> Option<f64> {
        self.reference
    }

    /// Call after each step. `Err(EnergyGrew)` when `H` rose past the reference.
    pub fn after_step(&mut self, model: &dyn TubeModel) -> Result<(), TubeError> {
        self.count += 1;
        if self.count < self.every {
            return Ok(());
        }
        self.count = 0;
        let n = model.spec().integrator;
        if !(n.beta1 == 0.5 && n.beta2 == 0.5) || model.is_driven() {
            self.reference = None;
            return Ok(());
        }
        let (e, w) = (model.total_energy(), model.load_work());
        let h = e - w;
        match self.reference {
            None => {
                self.reference = Some(h);
                Ok(())
            }
            Some(r) => check(r, e, w, model.steps()),
        }
    }
}

/// `H = e - w` against the reference `r` (the guard's test, exposed for tests).
pub fn check(r: f64, e: f64, w: f64, step: u64) -> Result<(), TubeError> {
    let h = e - w;
    let tol = ENERGY_TOLERANCE * (r.abs() + e.abs() + w.abs()) + ENERGY_FLOOR;
    if h.is_finite() && h <= r + tol {
        Ok(())
    } else {
        Err(TubeError::EnergyGrew {
            step,
            energy: h,
            bound: r + tol,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::beam::BeamTube;
    use crate::geometry::along_x_frame;
    use crate::scenario::{Release, ReleaseBc};
    use crate::{CurvedTube, Field, NodeDofs, RestShape};
    use nalgebra::Vector3;

    fn models() -> Vec<Box<dyn TubeModel>> {
        let beam = |rest| crate::testing::peer_cantilever(8, rest);
        let mut paper = Release::new(16, ReleaseBc::Pinned);
        paper.params.damping = 0.0;
        vec![
            Box::new(paper.build().unwrap()),
            Box::new(BeamTube::new(beam(RestShape::along_x())).unwrap()),
            Box::new(
                CurvedTube::beam(beam(RestShape::arc(Vector3::zeros(), along_x_frame(), 0.5)))
                    .unwrap(),
            ),
        ]
    }

    #[test]
    fn energy_minus_load_work_is_conserved_and_matches_energies() {
        for mut m in models() {
            let l = m.spec().length();
            m.clear_loads();
            m.add_point_force(l, Vector3::new(1e-4, 2e-4, -1e-4))
                .unwrap();
            m.add_point_torque(0.5 * l, Vector3::new(1e-5, 0.0, 2e-5))
                .unwrap();
            m.set_force_density(Vector3::new(0.0, -1e-3, 0.0)).unwrap();
            m.step().unwrap();
            let h0 = m.total_energy() - m.load_work();
            let mut guard = EnergyGuard::new(1);
            for _ in 0..500 {
                m.step().unwrap();
                guard.after_step(m.as_ref()).unwrap();
                let e = m.energies().total();
                assert!((m.total_energy() - e).abs() <= 1e-12 * e.abs());
            }
            let h = m.total_energy() - m.load_work();
            assert!(m.total_energy() > 0.0);
            assert!((h - h0).abs() <= 1e-9 * m.total_energy(), "{h} vs {h0}");
        }
    }

    #[test]
    fn the_check_fails_when_energy_appears_from_nowhere() {
        assert!(check(-1.0, 2.0, 3.0, 7).is_ok());
        assert!(check(-1.0, 2.0 + 1e-6, 3.0, 7).is_err());
        assert!(check(-1.0, f64::NAN, 3.0, 7).is_err());
        assert!(check(0.0, 0.0, 0.0, 7).is_ok());
    }

    #[test]
    fn the_guard_stands_down_while_driven() {
        // A supported node moved by prescription does work: no check.
        let mut m = models().remove(1);
        m.prescribe(
            0,
            Field::Position,
            NodeDofs {
                value: Vector3::new(0.0, 1e-3, 0.0),
                ..Default::default()
            },
        )
        .unwrap();
        assert!(m.is_driven());
        let mut guard = EnergyGuard::new(1);
        for _ in 0..50 {
            m.step().unwrap();
            guard.after_step(m.as_ref()).unwrap();
        }
        assert!(guard.reference().is_none());
    }
}
