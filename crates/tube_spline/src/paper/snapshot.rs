//! The paper model's state in and out of a [`TubeSnapshot`].

use super::PaperTube;
use super::block::Block;
use crate::error::Result;
use crate::limits;
use crate::snapshot::{
    LumpedBody, ModelState, Names, PaperBlock, PaperState, SystemState, Systems, TubeSnapshot,
    clock, flat, names, put,
};
use crate::spec::TubeSpec;

impl PaperTube {
    pub(crate) fn snapshot_model(&self) -> Result<TubeSnapshot> {
        // The lumped masses are kept as totals and factored from scratch:
        // one call a node gives the same matrices.
        let mut bodies: Vec<LumpedBody> = Vec::new();
        for &(row, m) in &self.pos.lumped {
            bodies.push(LumpedBody {
                node: row / 3,
                mass: m[0],
                transverse: 0.0,
                axial: 0.0,
            });
        }
        for &(row, m) in &self.rot.lumped {
            let node = row / 3;
            match bodies.iter_mut().find(|b| b.node == node) {
                Some(b) => (b.transverse, b.axial) = (m[0], m[1]),
                None => bodies.push(LumpedBody {
                    node,
                    mass: 0.0,
                    transverse: m[0],
                    axial: m[1],
                }),
            }
        }
        Ok(TubeSnapshot {
            spec: TubeSpec::clone(&self.spec),
            state: ModelState {
                time: self.time,
                steps: self.steps,
                bodies,
                systems: Systems::Paper(Box::new(PaperState {
                    position: block_state(&self.pos),
                    rotation: block_state(&self.rot),
                    kernel: self.kernel.into(),
                })),
            },
        })
    }

    pub(crate) fn restore_model(&mut self, state: &ModelState, p: &PaperState) -> Result<()> {
        (self.time, self.steps) = clock(state)?;
        restore_block(&mut self.pos, &p.position, &names!("position"))?;
        restore_block(&mut self.rot, &p.rotation, &names!("rotation"))?;
        self.set_kernel(p.kernel.into())
    }
}

fn block_state(b: &Block<4>) -> PaperBlock {
    // Until the loads change after a step, `load` is the start load.
    let (start_load, start_density) = if b.load_changed {
        (&b.load_prev, b.density_prev)
    } else {
        (&b.load, b.density)
    };
    PaperBlock {
        system: SystemState {
            x: flat(&b.x),
            v: flat(&b.v),
            a: flat(&b.a),
            start_load: flat(start_load),
            targets: b.held.iter().flat_map(|h| h.target).collect(),
        },
        start_density,
        accel_valid: b.accel_valid,
        active: b.active,
    }
}

/// Write a block's state into a freshly built, unloaded block.
fn restore_block(b: &mut Block<4>, st: &PaperBlock, names: &Names) -> Result<()> {
    let s = &st.system;
    put(names.x, &mut b.x, &s.x, limits::STATE)?;
    put(names.v, &mut b.v, &s.v, limits::STATE)?;
    put(names.a, &mut b.a, &s.a, limits::VECTOR)?;
    put(
        names.start_load,
        &mut b.load_prev,
        &s.start_load,
        limits::VECTOR,
    )?;
    let mut targets: Vec<[f64; 4]> = b.held.iter().map(|h| h.target).collect();
    put(names.targets, &mut targets, &s.targets, limits::STATE)?;
    for (h, t) in b.held.iter_mut().zip(targets) {
        h.target = t;
    }
    limits::check_magnitude(names.start_load, &st.start_density, limits::LOAD)?;
    b.density_prev = st.start_density;
    b.load_changed = true;
    b.accel_valid = st.accel_valid;
    b.active = st.active;
    Ok(())
}
