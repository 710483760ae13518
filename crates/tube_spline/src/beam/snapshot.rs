//! The beam's state in and out of a [`TubeSnapshot`].

use super::BeamTube;
use crate::error::Result;
use crate::snapshot::{
    BeamState, ModelState, Systems, TubeSnapshot, bodies_of, clock, lane_state, names, restore_lane,
};

impl BeamTube {
    pub(crate) fn snapshot_model(&self) -> Result<TubeSnapshot> {
        Ok(TubeSnapshot {
            spec: self.spec.clone(),
            state: ModelState {
                time: self.time,
                steps: self.steps,
                bodies: bodies_of(&self.bodies),
                systems: Systems::Beam(Box::new(BeamState {
                    bending: lane_state(&self.pairs),
                    axial: lane_state(&self.axial),
                    torsion: lane_state(&self.torsion),
                })),
            },
        })
    }

    pub(crate) fn restore_model(&mut self, state: &ModelState, b: &BeamState) -> Result<()> {
        (self.time, self.steps) = clock(state)?;
        restore_lane(&mut self.pairs, &b.bending, &names!("bending"))?;
        restore_lane(&mut self.axial, &b.axial, &names!("axial"))?;
        restore_lane(&mut self.torsion, &b.torsion, &names!("torsion"))
    }
}
