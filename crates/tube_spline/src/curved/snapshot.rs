//! The curved model's state in and out of a [`TubeSnapshot`].

use super::CurvedTube;
use crate::error::Result;
use crate::snapshot::{
    ModelState, SystemState, Systems, TubeSnapshot, bodies_of, clock, lane_state, names,
    restore_lane,
};

impl CurvedTube {
    pub(crate) fn snapshot_model(&self) -> Result<TubeSnapshot> {
        Ok(TubeSnapshot {
            spec: self.spec.clone(),
            state: ModelState {
                time: self.time,
                steps: self.steps,
                bodies: bodies_of(&self.bodies),
                systems: Systems::Curved(lane_state(&self.system)),
            },
        })
    }

    pub(crate) fn restore_model(&mut self, state: &ModelState, s: &SystemState) -> Result<()> {
        (self.time, self.steps) = clock(state)?;
        restore_lane(&mut self.system, s, &names!("system"))
    }
}
