//! The rod's state in and out of a [`TubeSnapshot`].

use super::{RodOptions, RodTube};
use crate::error::{Result, TubeError};
use crate::limits;
use crate::snapshot::{
    ModelState, RodState, RodSupportState, Systems, TubeSnapshot, bodies_of, clock, columns,
    lane_state, names, put, put_rows, restore_lane, rotation,
};
use crate::spec::Model;
use nalgebra::Vector3;

/// A rod's rows are total positions: an origin and a displacement, each
/// within `limits::STATE`.
const POSITION: f64 = 2.0 * limits::STATE;

impl RodTube {
    pub(crate) fn snapshot_model(&self) -> Result<TubeSnapshot> {
        // The spec names the options and rigidities it builds; a rod with
        // others would restore as another rod.
        let options = match self.spec.model {
            Model::Cable(_) => RodOptions::real_time(),
            _ => RodOptions::default(),
        };
        let (_, r) = crate::beam::prepare(&self.beam)?;
        let own = self.rigidities;
        if self.options != options || (own.ea, own.kga, own.ei, own.gj) != (r.ea, r.kga, r.ei, r.gj)
        {
            return Err(TubeError::Unsupported {
                what: "a snapshot of a rod built with options or rigidities its spec does not name",
                use_instead: "a rod built from its TubeSpec",
            });
        }
        let v3 = |v: &Vector3<f64>| [v.x, v.y, v.z];
        let rod = RodState {
            x: self.x.clone(),
            v: self.v.clone(),
            v_mid: self.v_mid.clone(),
            start_load: if self.load_changed {
                self.load_prev.clone()
            } else {
                self.load.clone()
            },
            twist: lane_state(&self.twist),
            base: columns(&self.base),
            supports: self
                .supports
                .iter()
                .map(|s| RodSupportState {
                    target: s.target.each_ref().map(v3),
                    frame: columns(&s.frame),
                    director: s.director.each_ref().map(v3),
                })
                .collect(),
            strain: self.strain.iter().map(|y| y.each_ref().map(v3)).collect(),
            psi: self.psi.clone(),
            stretch: self.stretch.clone(),
            residual: self.last_residual.clone(),
        };
        Ok(TubeSnapshot {
            spec: self.spec.clone(),
            state: ModelState {
                time: self.time,
                steps: self.steps,
                bodies: bodies_of(&self.bodies),
                systems: Systems::Rod(Box::new(rod)),
            },
        })
    }

    pub(crate) fn restore_model(&mut self, state: &ModelState, r: &RodState) -> Result<()> {
        (self.time, self.steps) = clock(state)?;
        put_rows("state.rod.x", &mut self.x, &r.x, POSITION)?;
        put_rows("state.rod.v", &mut self.v, &r.v, limits::STATE)?;
        put_rows("state.rod.v_mid", &mut self.v_mid, &r.v_mid, limits::STATE)?;
        put_rows(
            "state.rod.start_load",
            &mut self.load_prev,
            &r.start_load,
            limits::VECTOR,
        )?;
        self.load_changed = true;
        restore_lane(&mut self.twist, &r.twist, &names!("twist"))?;
        self.base = rotation("state.rod.base", &r.base)?;
        if r.supports.len() != self.supports.len() {
            return Err(TubeError::LengthMismatch {
                name: "state.rod.supports",
                got: r.supports.len(),
                expected: self.supports.len(),
            });
        }
        for (s, st) in self.supports.iter_mut().zip(&r.supports) {
            limits::check_magnitude(
                "state.rod.supports.target",
                st.target.as_flattened(),
                POSITION,
            )?;
            limits::check_magnitude(
                "state.rod.supports.director",
                st.director.as_flattened(),
                limits::STATE,
            )?;
            s.target = st.target.map(Vector3::from);
            s.director = st.director.map(Vector3::from);
            s.frame = rotation("state.rod.supports.frame", &st.frame)?;
        }
        let mut strain: Vec<[f64; 9]> = vec![[0.0; 9]; self.strain.len()];
        let flat: Vec<f64> = r.strain.as_flattened().as_flattened().to_vec();
        put("state.rod.strain", &mut strain, &flat, limits::VECTOR)?;
        for (y, s) in self.strain.iter_mut().zip(&strain) {
            *y = std::array::from_fn(|k| Vector3::new(s[3 * k], s[3 * k + 1], s[3 * k + 2]));
        }
        let (mut psi, mut stretch) = (vec![[0.0]; self.psi.len()], vec![[0.0]; self.stretch.len()]);
        put("state.rod.psi", &mut psi, &r.psi, limits::VECTOR)?;
        put(
            "state.rod.stretch",
            &mut stretch,
            &r.stretch,
            limits::VECTOR,
        )?;
        self.psi = psi.into_iter().map(|[p]| p).collect();
        self.stretch = stretch.into_iter().map(|[p]| p).collect();
        put_rows(
            "state.rod.residual",
            &mut self.last_residual,
            &r.residual,
            limits::VECTOR,
        )?;
        // The first step assembles its own tangent; the frame cache follows the new state.
        self.factor_valid = false;
        self.normals.invalidate();
        Ok(())
    }
}
