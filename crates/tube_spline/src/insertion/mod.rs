//! Insertion and retraction: a tube fed through a fixed entry point (a
//! catheter through an introducer sheath), on any [`TubeModel`].
//!
//! The tube keeps its full length `L` and its mesh; what changes is how much
//! of it is past the entry. The entry is the origin of the tube's frame and
//! its rest tangent `t` the direction of feed; with `ℓ` inside, material
//! point `s` sits at `(s - (L - ℓ)) t` while it is outside (`s ≤ L - ℓ`):
//! feeding is a rigid translation of the outside part along its own axis,
//! which every model represents exactly (no rotation is involved), and a
//! twist `φ` about `t` is the rotation vector `φ t`.
//!
//! Nodes outside the entry are held (`PaperClamp`: value, slope and
//! curvature, so the sheath keeps them straight) and prescribed to that
//! line every step; the nodes inside are free. The supports change only
//! when a node crosses the entry (one refactorisation then, none in
//! between), and a change never moves a node:
//!
//! - feeding in, the node that crosses is released where it is (it was on
//!   the line, exactly at the entry);
//! - pulling back, a node that crosses is held where it is and its offset
//!   from the line is taken off linearly over the next element length of
//!   retraction (or [`FADE_TIME`] if the retraction stops first), so it
//!   moves by at most the feed plus `offset × feed / h` a step.
//!
//! What this leaves out: between the last held node and the entry (less
//! than one element) the tube is free, so the sheath's end is up to one
//! element behind the entry and steps forward by one element at each
//! crossing; with 8 or more elements over the inserted length the effect on
//! the inside is small (the tests compare with tubes built at the final
//! length).
//!
//! ```
//! use tube_spline::insertion::Insertion;
//! use tube_spline::{PaperTube, TubeConfig, TubeModel};
//!
//! let mut tube = PaperTube::new(TubeConfig::paper_benchmark(16)).unwrap();
//! // 3 m of the 12 m tube past the entry, untwisted.
//! let mut feed = Insertion::new(&mut tube, 3.0, 0.0).unwrap();
//! for _ in 0..100 {
//!     let next = feed.inserted() + 0.01; // 1 cm a step
//!     feed.set(&mut tube, next, 0.0).unwrap();
//!     tube.step().unwrap();
//! }
//! assert!((feed.inserted() - 4.0).abs() < 1e-9);
//! ```

use crate::Field;
use crate::error::{Result, TubeError};
use crate::model::{DofVector, NodeDofs, TubeModel};
use crate::params::{Holds, Support, SupportKind};
use nalgebra::Vector3;

/// How long \[s\] a node caught off the line pulling back takes to reach it
/// if the retraction stops: its offset (the bend of the free stub between
/// the last held node and the entry, 1e-4 of `L` or so) then moves it by
/// `offset dt / FADE_TIME` a step, well under 1e-6 of `L` at 1 ms.
pub const FADE_TIME: f64 = 0.5;

/// The feed state of one tube (see the module docs).
#[derive(Clone, Debug)]
pub struct Insertion {
    /// Length past the entry \[m\].
    inserted: f64,
    /// Rotation about the entry axis \[rad\].
    twist: f64,
    /// Nodes `0..outside` are held on the line.
    outside: usize,
    /// The rest tangent `t` (direction of feed).
    tangent: Vector3<f64>,
    length: f64,
    h: f64,
    /// Per node: the offset from the line when it was caught pulling back
    /// (position, rotation), and the model's time then \[s\].
    caught: Vec<Option<([NodeDofs; 2], f64)>>,
}

impl Insertion {
    /// Put `model` at `inserted` \[m\] past the entry (`0 < inserted ≤ L`),
    /// twisted by `twist` \[rad\]: its state becomes that rigid placement at
    /// rest (any previous state is dropped) and its supports the nodes
    /// outside. The rest shape must be straight (the sheath).
    pub fn new(model: &mut dyn TubeModel, inserted: f64, twist: f64) -> Result<Self> {
        let cfg = model.spec();
        let tangent = cfg.rest.straight_frame().map(|f| f * Vector3::z()).ok_or(
            TubeError::UnsupportedRestShape {
                model: "Insertion",
                use_instead: "a straight rest shape (the sheath is straight)",
            },
        )?;
        let (length, h, elements) = (cfg.length(), cfg.element_length(), cfg.elements);
        let mut feed = Self {
            inserted: 0.0,
            twist: 0.0,
            outside: 0,
            tangent,
            length,
            h,
            caught: vec![None; elements + 1],
        };
        feed.check(inserted, twist)?;
        let inserted = inserted.min(length);
        let (shift, turn) = (-(length - inserted) * tangent, twist * tangent);
        let mut x = DofVector::zeros(elements);
        for j in 0..=elements {
            x.position[3 * j] = shift.into();
            x.rotation[3 * j] = turn.into();
        }
        model.set_supports(Vec::new())?;
        model.set_state(&x, &DofVector::zeros(elements))?;
        feed.inserted = inserted;
        feed.twist = twist;
        feed.outside = feed.outside_for(inserted);
        model.set_supports(feed.supports())?;
        feed.prescribe(model)?;
        Ok(feed)
    }

    /// Length past the entry \[m\].
    pub fn inserted(&self) -> f64 {
        self.inserted
    }

    /// Rotation about the entry axis \[rad\].
    pub fn twist(&self) -> f64 {
        self.twist
    }

    /// How many nodes are outside (held on the line): nodes `0..n`.
    pub fn outside_nodes(&self) -> usize {
        self.outside
    }

    /// Feed to `inserted` \[m\] past the entry and twist to `twist` \[rad\] by
    /// the end of the coming step. Refactors only when a node crosses the
    /// entry. Call before each step; the change should be small against an
    /// element length per step (the model takes it as prescribed motion).
    pub fn set(&mut self, model: &mut dyn TubeModel, inserted: f64, twist: f64) -> Result<()> {
        self.check(inserted, twist)?;
        // Within rounding of L means all of it.
        let inserted = inserted.min(self.length);
        let outside = self.outside_for(inserted);
        if outside != self.outside {
            // Pulling back: catch the nodes that go out where they are.
            for j in self.outside..outside {
                // Against the line where the node is now (before this feed).
                let line = self.line(self.inserted);
                let offset = |field: Field, k: usize| -> Result<NodeDofs> {
                    let d = model.node_dofs(field, j)?;
                    let l = line[k];
                    Ok(NodeDofs {
                        value: d.value - l.value,
                        d1: d.d1 - l.d1,
                        d2: d.d2 - l.d2,
                    })
                };
                self.caught[j] = Some((
                    [offset(Field::Position, 0)?, offset(Field::Rotation, 1)?],
                    model.time(),
                ));
            }
            for j in outside..self.outside {
                self.caught[j] = None; // fed in: released
            }
            self.outside = outside;
            model.set_supports(self.supports())?;
        }
        self.inserted = inserted;
        self.twist = twist;
        self.prescribe(model)
    }

    fn check(&self, inserted: f64, twist: f64) -> Result<()> {
        crate::error::check_finite("twist", &[twist])?;
        let slack = crate::model::ARC_LENGTH_ROUNDING * self.length;
        if !(inserted > 0.0 && inserted <= self.length + slack) {
            return Err(TubeError::InvalidParameter {
                field: "inserted",
                value: inserted,
                reason: "must be in (0, L]: some of the tube past the entry, no more than all of it",
            });
        }
        Ok(())
    }

    /// Nodes `j` with `s_j ≤ L - ℓ` (within round-off) are outside.
    fn outside_for(&self, inserted: f64) -> usize {
        let back = self.length - inserted;
        let n = self.caught.len();
        (0..n)
            .take_while(|&j| j as f64 * self.h <= back + 1e-12 * self.length)
            .count()
    }

    fn supports(&self) -> Vec<Support> {
        (0..self.outside)
            .map(|node| Support {
                node,
                kind: SupportKind::PaperClamp,
                holds: Holds::Both,
            })
            .collect()
    }

    /// The line's DOFs at `inserted`: `[position, rotation]` (uniform).
    fn line(&self, inserted: f64) -> [NodeDofs; 2] {
        let t = self.tangent;
        [
            NodeDofs {
                value: -(self.length - inserted) * t,
                ..NodeDofs::default()
            },
            NodeDofs {
                value: self.twist * t,
                ..NodeDofs::default()
            },
        ]
    }

    fn prescribe(&self, model: &mut dyn TubeModel) -> Result<()> {
        let line = self.line(self.inserted);
        let back = self.length - self.inserted;
        // (The step about to run ends at `now`.)
        let now = model.time() + model.spec().integrator.dt;
        for j in 0..self.outside {
            // A caught node's offset fades over one element of retraction or
            // `FADE_TIME`, whichever comes first.
            let fade = self.caught[j].map(|(c, t0)| {
                let done = ((back - j as f64 * self.h) / self.h).max((now - t0) / FADE_TIME);
                (c, 1.0 - done.min(1.0))
            });
            for (k, field) in [Field::Position, Field::Rotation].into_iter().enumerate() {
                let mut d = line[k];
                if let Some((c, w)) = fade {
                    let o = c[k];
                    d.value += o.value * w;
                    d.d1 += o.d1 * w;
                    d.d2 += o.d2 * w;
                }
                model.prescribe(j, field, d)?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
