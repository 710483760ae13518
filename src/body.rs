//! `TubeBody`: the simulation behind a `Tube`, with world-space read access.

use bevy::prelude::*;
use nalgebra::{Rotation3, Vector3};
use tube_spline::beam::BeamTube;
use tube_spline::guard::EnergyGuard;
use tube_spline::{CurvedTube, Field, FrameSample, NodeDofs, PaperTube, RodTube, TubeModel};

/// The simulation of a [`Tube`](crate::Tube): the factored model and its
/// state. Inserted by [`TubePlugin`](crate::TubePlugin) in the first
/// update after the `Tube` is spawned (in `PreUpdate`, before any fixed
/// step; a `Tube` spawned by a fixed-schedule system gets it in that
/// schedule's next pass); read it for
/// positions and frames at any arc length, or take the model for what the
/// component does not wrap (prescribed motion, energies, node DOFs).
///
/// Everything here is in the entity's local frame unless a method takes the
/// entity's `GlobalTransform`, which makes it world space.
#[derive(Component)]
pub struct TubeBody {
    pub(crate) model: Box<dyn TubeModel>,
    pub(crate) dt: f64,
    pub(crate) substeps: u32,
    pub(crate) loads_dirty: bool,
    pub(crate) diverged: Option<u64>,
    pub(crate) reset_requested: bool,
    /// The per-step energy check (see `tube_spline::guard`).
    pub(crate) guard: EnergyGuard,
    /// Scratch for the samples (sized once per build).
    pub(crate) scratch: Vec<FrameSample>,
    /// Unique per build (a rebuilt tube's model restarts its factorisation
    /// epochs): what caches of its factorisation are keyed by.
    pub(crate) id: u64,
    /// Stepped since it was last sampled (`TubePlugin::sample_per_frame`).
    pub(crate) unsampled: bool,
    /// Solve statics once the loads are in (a [`TubeStart`](crate::TubeStart) with `settle`).
    pub(crate) settle: bool,
    /// The `Tube` this body was built from (a `Tube` changed back to it, or
    /// only borrowed mutably, rebuilds nothing).
    pub(crate) built_from: crate::Tube,
    /// Stepped by the joint solve this step (`crate::joint`), not by
    /// `step_bodies`.
    pub(crate) joined: bool,
    /// The model's `add_node_inertia` calls made for the rapier bodies its
    /// attachments carry, in order: left out of a snapshot (the resumed
    /// tube's attachments lump them again).
    #[cfg_attr(not(feature = "rapier"), allow(dead_code))]
    pub(crate) carried_lumps: Vec<tube_spline::snapshot::LumpedBody>,
}

static NEXT_ID: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);

impl TubeBody {
    pub(crate) fn new(
        model: Box<dyn TubeModel>,
        dt: f64,
        substeps: u32,
        tube: &crate::Tube,
    ) -> Self {
        Self {
            model,
            dt,
            substeps,
            loads_dirty: true,
            diverged: None,
            reset_requested: false,
            guard: EnergyGuard::default(),
            scratch: vec![FrameSample::default(); tube.samples],
            id: NEXT_ID.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            unsampled: false,
            settle: false,
            built_from: tube.clone(),
            joined: false,
            carried_lumps: Vec::new(),
        }
    }

    /// The model, through the stepping interface all models share.
    pub fn model(&self) -> &dyn TubeModel {
        self.model.as_ref()
    }

    /// The model, mutable: prescribe held DOFs, change parameters. Loads set
    /// here are overwritten by [`TubeLoads`](crate::TubeLoads) when those change.
    pub fn model_mut(&mut self) -> &mut dyn TubeModel {
        // Whatever the caller changes, the energy guard takes a new reference.
        self.guard.inputs_changed();
        self.model.as_mut()
    }

    /// Step the model once and run the energy guard after it.
    pub(crate) fn step_checked(&mut self) -> tube_spline::Result<()> {
        let model = self.model.as_mut();
        model.step()?;
        self.guard.after_step(model)
    }

    /// One checked step; `false` if it failed, the tube then marked
    /// diverged (reset in `write_back`). A nonlinear solve that failed (the
    /// rod's Newton, after its own retries) left the state as it was: a
    /// tube that stopped moving, reset like a diverged one.
    pub(crate) fn step_or_diverge(&mut self) -> bool {
        match self.step_checked() {
            Ok(()) => true,
            Err(
                tube_spline::TubeError::Diverged { step }
                | tube_spline::TubeError::EnergyGrew { step, .. },
            ) => {
                self.diverged = Some(step);
                false
            }
            Err(_) => {
                self.diverged = Some(self.model().steps() + 1);
                false
            }
        }
    }

    /// The paper's model, if this tube runs it (for what only it offers:
    /// static solves, the release scenario, its kernel choice).
    pub fn paper_mut(&mut self) -> Option<&mut PaperTube> {
        self.model_as_mut()
    }

    /// The paper's model, read-only.
    pub fn paper(&self) -> Option<&PaperTube> {
        let any: &dyn std::any::Any = self.model.as_ref();
        any.downcast_ref()
    }

    /// The linear beam (Timoshenko or Euler-Bernoulli, straight), if this
    /// tube runs it.
    pub fn beam_mut(&mut self) -> Option<&mut BeamTube> {
        self.model_as_mut()
    }

    /// The curved-rest-shape model, if this tube runs it.
    pub fn curved_mut(&mut self) -> Option<&mut CurvedTube> {
        self.model_as_mut()
    }

    /// The large-deformation rod (also the cable), if this tube runs it
    /// (Newton settings, twist, director, work counters).
    pub fn rod_mut(&mut self) -> Option<&mut RodTube> {
        self.model_as_mut()
    }

    /// The model as its own type `M`, if it is one.
    fn model_as_mut<M: TubeModel>(&mut self) -> Option<&mut M> {
        self.guard.inputs_changed();
        let any: &mut dyn std::any::Any = self.model.as_mut();
        any.downcast_mut()
    }

    /// Everything needed to resume this tube bit for bit later: its spec
    /// and state ([`tube_spline::TubeSnapshot`], serde both ways). Spawn it
    /// again with [`Tube::resume`](crate::Tube::resume). The rapier bodies
    /// its attachments carry are not in it (they are the scene's, saved
    /// with it): the resumed tube's attachments lump them again.
    pub fn snapshot(&self) -> tube_spline::Result<tube_spline::TubeSnapshot> {
        let mut snapshot = self.model().snapshot()?;
        // The carried lumps are a subsequence of the model's calls.
        let mut carried = self.carried_lumps.iter().peekable();
        snapshot.state.bodies.retain(|b| {
            let ours = carried.peek() == Some(&b);
            if ours {
                carried.next();
            }
            !ours
        });
        Ok(snapshot)
    }

    /// The energy guard's reference `T + U - Sᵀ X` \[J\] (model frame), once
    /// taken after the last change of the inputs (`None` while it stands
    /// down: driven supports, non-trapezoidal Newmark, just changed).
    pub fn energy_reference(&self) -> Option<f64> {
        self.guard.reference()
    }

    /// Put the tube back at rest at the next `Writeback` (a
    /// [`TubeReset`](crate::TubeReset) message follows).
    pub fn request_reset(&mut self) {
        self.reset_requested = true;
    }

    /// Time step of one model step \[s\] (the fixed timestep over the substeps).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Axis position at arc length `s` \[m\], local frame; `None` outside `[0, L]`.
    pub fn local_position_at(&self, s: f32) -> Option<Vec3> {
        self.model()
            .position_at(self.arc_length(s))
            .ok()
            .map(to_vec3)
    }

    /// Section orientation at `s`, local frame.
    pub fn local_frame_at(&self, s: f32) -> Option<Quat> {
        self.model().frame_at(self.arc_length(s)).ok().map(to_quat)
    }

    /// `s` in f64: `L` written as an f32 (which may round above `L`) is `L`.
    fn arc_length(&self, s: f32) -> f64 {
        snap_to_length(s as f64, self.model().spec().length())
    }

    /// Axis position at `s` in world space.
    pub fn position_at(&self, s: f32, global: &GlobalTransform) -> Option<Vec3> {
        self.local_position_at(s).map(|p| global.transform_point(p))
    }

    /// Section orientation at `s` in world space.
    pub fn frame_at(&self, s: f32, global: &GlobalTransform) -> Option<Quat> {
        self.local_frame_at(s).map(|q| global.rotation() * q)
    }

    /// Displacement DOFs of `field` at `node` (local frame, see [`NodeDofs`]).
    pub fn node_dofs(&self, field: Field, node: usize) -> Option<NodeDofs> {
        self.model().node_dofs(field, node).ok()
    }
}

pub(crate) fn to_vec3(v: Vector3<f64>) -> Vec3 {
    Vec3::new(v.x as f32, v.y as f32, v.z as f32)
}

/// A Bevy rotation in f64.
pub(crate) fn to_unit_quaternion(q: Quat) -> nalgebra::UnitQuaternion<f64> {
    nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        q.w as f64, q.x as f64, q.y as f64, q.z as f64,
    ))
}

pub(crate) fn to_quat(r: Rotation3<f64>) -> Quat {
    let m = r.matrix();
    let col = |c: usize| Vec3::new(m[(0, c)] as f32, m[(1, c)] as f32, m[(2, c)] as f32);
    Quat::from_mat3(&Mat3::from_cols(col(0), col(1), col(2))).normalize()
}

pub(crate) fn to_vector3(v: Vec3) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

/// `s` \[m\] up to one f32 step (2⁻²³ `l`) above the length `l` is `l`:
/// the ECS's f32 inputs may name the tube's end, and `l as f32` rounds up
/// to half a step above it. Anything else is returned as it is, for the
/// core to check.
pub(crate) fn snap_to_length(s: f64, l: f64) -> f64 {
    if s > l && s - l <= l * f32::EPSILON as f64 {
        l
    } else {
        s
    }
}

/// A tube or target can be placed by this `GlobalTransform`: finite and
/// invertible (its inverse takes world-space loads and poses into the
/// tube's frame).
pub(crate) fn placed(global: &GlobalTransform) -> bool {
    let a = global.affine();
    a.is_finite() && a.matrix3.determinant().abs() > 0.0 && a.inverse().is_finite()
}

/// Why `global` cannot place a tube (see [`placed`]), naming `field`.
pub(crate) fn placement_error(
    global: &GlobalTransform,
    field: &'static str,
) -> tube_spline::TubeError {
    let a = global.affine();
    if a.is_finite() {
        tube_spline::TubeError::InvalidParameter {
            field,
            value: a.matrix3.determinant() as f64,
            reason: "(its determinant) must be invertible: no zero or vanishing scale",
        }
    } else {
        tube_spline::TubeError::NonFinite { field }
    }
}
