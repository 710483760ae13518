//! Contacts between tubes: two tubes' outer walls, a tube's own turns
//! (self-contact) and a tube inside another's lumen (coaxial instruments).
//! Pure geometry on the sampled sections (world space); the solve is the
//! core's ([`tube_spline::contact`]).

use bevy::prelude::*;
use tube_spline::contact::{Contact, Obstacle};

use nalgebra::{UnitQuaternion, Vector3};

use crate::body::to_vector3;

/// One tube's sections this step, as the detection sees them.
#[derive(Debug, Default)]
pub(super) struct Sections {
    /// The tube's entity.
    pub entity: Option<Entity>,
    /// Section centres at the end of the step (before the correction) \[m\].
    pub now: Vec<Vec3>,
    /// The same sections one step ago \[m\].
    pub previous: Vec<Vec3>,
    /// The sections now and a step ago in the tube's own frame, in f64
    /// \[m\]: slips of 1e-8 m a step are below f32's resolution a metre
    /// out, and a sticking contact must cancel them.
    pub local: Vec<Vector3<f64>>,
    /// See `local`.
    pub local_previous: Vec<Vector3<f64>>,
    /// World from the tube's frame.
    pub rotation: UnitQuaternion<f64>,
    /// Arc length between sections \[m\].
    pub spacing: f64,
    /// Outer and inner radius \[m\].
    pub outer: f32,
    /// Inner radius \[m\] (the lumen).
    pub inner: f32,
    /// Coulomb friction coefficient and restitution of the tube.
    pub friction: f32,
    /// Restitution of the tube.
    pub restitution: f32,
    /// Sections sorted along `axis` (see [`Sections::index`]) and their
    /// coordinates along it.
    order: Vec<usize>,
    keys: Vec<f32>,
    axis: usize,
}

impl Sections {
    /// Sort the sections along the longest side of their box, so
    /// [`Sections::near`] finds the ones near a point in `O(log n + k)`.
    pub fn index(&mut self) {
        let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
        for p in &self.now {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        let size = hi - lo;
        self.axis = if size.x >= size.y && size.x >= size.z {
            0
        } else if size.y >= size.z {
            1
        } else {
            2
        };
        let axis = self.axis;
        self.order.clear();
        self.order.extend(0..self.now.len());
        let now = &self.now;
        self.order
            .sort_by(|&a, &b| now[a][axis].total_cmp(&now[b][axis]).then(a.cmp(&b)));
        self.keys.clear();
        self.keys.extend(self.order.iter().map(|&i| now[i][axis]));
    }

    /// The sections whose coordinate along the indexed axis is within `r`
    /// of `p`'s (a superset of those within `r` of `p`).
    fn near(&self, p: Vec3, r: f32) -> impl Iterator<Item = usize> + '_ {
        let k = p[self.axis];
        let lo = self.keys.partition_point(|&x| x < k - r);
        let hi = self.keys.partition_point(|&x| x <= k + r);
        self.order[lo..hi].iter().copied()
    }

    fn s(&self, i: usize) -> f64 {
        i as f64 * self.spacing
    }

    /// Section `i`'s displacement over the step (world, f64) \[m\].
    pub fn motion(&self, i: usize) -> Vector3<f64> {
        self.rotation * (self.local[i] - self.local_previous[i])
    }
}

/// A contact found between tubes: the core's contact and, for
/// `TubeContactPoint`, the other tube's index.
pub(super) struct Found {
    pub contact: Contact,
    pub position: Vec3,
    pub normal: Vec3,
    pub depth: f32,
    pub other: usize,
    /// The other section's centre \[m\].
    pub other_position: Vec3,
}

#[allow(clippy::too_many_arguments)] // one contact's fields, named at each call
fn found(
    a: usize,
    sa: &Sections,
    i: usize,
    other: usize,
    s: f64,
    q: Vec3,
    normal: Vec3,
    depth: f32,
    slip: Vector3<f64>,
    mu: f32,
    e: f32,
) -> Found {
    Found {
        contact: Contact::new(sa.s(i), to_vector3(normal), depth as f64)
            .on_tube(a)
            .with_friction(mu.max(0.0) as f64, slip)
            .with_restitution(e.clamp(0.0, 1.0) as f64)
            .against(Obstacle::Tube { index: other, s }),
        position: sa.now[i],
        normal,
        depth,
        other,
        other_position: q,
    }
}

/// How near (beyond touching, as a fraction of the touching distance) a
/// pair of sections is handed to the solve: other contacts' corrections in
/// the same solve (a tube lifted off the ground under another) may close
/// the gap, and the solve keeps it from closing past zero.
const NEAR: f32 = 0.5;

/// Outer wall against outer wall: each pair of sections closer than the
/// sum of their radii, and near pairs (tubes `a` and `b`, `a != b`; `b`
/// indexed).
pub(super) fn between(a: usize, sa: &Sections, b: usize, sb: &Sections, out: &mut Vec<Found>) {
    let reach = sa.outer + sb.outer;
    let mu = 0.5 * (sa.friction + sb.friction);
    let e = 0.5 * (sa.restitution + sb.restitution);
    for (i, p) in sa.now.iter().enumerate() {
        for j in sb.near(*p, reach * (1.0 + NEAR)) {
            let q = &sb.now[j];
            let d = *p - *q;
            let dist = d.length();
            if dist < reach * (1.0 + NEAR) && dist > 0.0 {
                let slip = sa.motion(i) - sb.motion(j);
                out.push(found(
                    a,
                    sa,
                    i,
                    b,
                    sb.s(j),
                    *q,
                    d / dist,
                    reach - dist,
                    slip,
                    mu,
                    e,
                ));
            }
        }
    }
}

/// Self-contact: sections of one tube further apart along it than `π b`
/// (closer ones touch through the tube's own bend, not as a contact: a
/// half turn of radius `b` is the tightest a tube of radius `b` can make;
/// `a` indexed).
pub(super) fn within(a: usize, sa: &Sections, out: &mut Vec<Found>) {
    let reach = 2.0 * sa.outer;
    let apart = (std::f64::consts::PI * sa.outer as f64 / sa.spacing).ceil() as usize + 1;
    let e = sa.restitution;
    for i in 0..sa.now.len() {
        for j in sa.near(sa.now[i], reach * (1.0 + NEAR)) {
            if j < i + apart {
                continue;
            }
            let d = sa.now[i] - sa.now[j];
            let dist = d.length();
            if dist < reach * (1.0 + NEAR) && dist > 0.0 {
                let slip = sa.motion(i) - sa.motion(j);
                out.push(found(
                    a,
                    sa,
                    i,
                    a,
                    sa.s(j),
                    sa.now[j],
                    d / dist,
                    reach - dist,
                    slip,
                    sa.friction,
                    e,
                ));
            }
        }
    }
}

/// Coaxial: the sections of tube `a` that lie along tube `b` (their
/// nearest point on `b`'s sampled axis is not one of its ends) stay within
/// `b`'s lumen, `|p − q| ≤ a_b − b_a` (handed to the solve from
/// `NEAR b_a` inside that). Needs `b_a < a_b` and `b` indexed; sections
/// further than `a_b` plus the spacing from every section of `b` are not
/// in its lumen.
pub(super) fn inside(a: usize, sa: &Sections, b: usize, sb: &Sections, out: &mut Vec<Found>) {
    let room = sb.inner - sa.outer;
    let mu = 0.5 * (sa.friction + sb.friction);
    let e = 0.5 * (sa.restitution + sb.restitution);
    let n = sb.now.len();
    if room <= 0.0 || n < 2 {
        return;
    }
    // A section in b's lumen is within `a + spacing` of one of b's sections.
    let reach = sb.inner + sb.spacing as f32;
    for (i, p) in sa.now.iter().enumerate() {
        // Nearest point on the polyline of b's sections.
        let (mut best, mut at, mut t_at) = (f32::MAX, usize::MAX, 0.0_f32);
        for j in sb.near(*p, reach) {
            if (*p - sb.now[j]).length() > reach {
                continue;
            }
            for k in [j.saturating_sub(1), j.min(n - 2)] {
                let (q0, q1) = (sb.now[k], sb.now[k + 1]);
                let seg = q1 - q0;
                let t = ((*p - q0).dot(seg) / seg.length_squared().max(f32::MIN_POSITIVE))
                    .clamp(0.0, 1.0);
                let d = (*p - (q0 + t * seg)).length_squared();
                if d < best {
                    (best, at, t_at) = (d, k, t);
                }
            }
        }
        if at == usize::MAX {
            continue; // nowhere near b's axis: not in its lumen
        }
        let beyond = (at == 0 && t_at <= 0.0) || (at == n - 2 && t_at >= 1.0);
        if beyond {
            continue; // past an end of b: not in its lumen
        }
        let q = sb.now[at].lerp(sb.now[at + 1], t_at);
        let d = *p - q;
        let dist = d.length();
        if dist > room - NEAR * sa.outer && dist > 0.0 {
            let q_motion = sb.motion(at).lerp(&sb.motion(at + 1), t_at as f64);
            let s = ((at as f64 + t_at as f64) * sb.spacing).min(sb.spacing * (n - 1) as f64);
            let slip = sa.motion(i) - q_motion;
            out.push(found(
                a,
                sa,
                i,
                b,
                s,
                q,
                -d / dist,
                dist - room,
                slip,
                mu,
                e,
            ));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn straight(from: Vec3, dir: Vec3, n: usize, length: f32, outer: f32, inner: f32) -> Sections {
        let now: Vec<Vec3> = (0..n)
            .map(|i| from + dir * (i as f32 * length / (n - 1) as f32))
            .collect();
        let local: Vec<Vector3<f64>> = now.iter().map(|p| to_vector3(*p)).collect();
        let mut s = Sections {
            entity: None,
            previous: now.clone(),
            now,
            local_previous: local.clone(),
            local,
            spacing: length as f64 / (n - 1) as f64,
            outer,
            inner,
            friction: 0.4,
            restitution: 0.0,
            ..Sections::default()
        };
        s.index();
        s
    }

    #[test]
    fn crossing_tubes_touch_where_they_cross_with_the_normal_between_axes() {
        let a = straight(Vec3::ZERO, Vec3::X, 11, 1.0, 0.01, 0.0);
        let b = straight(Vec3::new(0.5, -0.5, 0.015), Vec3::Y, 11, 1.0, 0.01, 0.0);
        let mut out = Vec::new();
        between(0, &a, 1, &b, &mut out);
        assert_eq!(out.len(), 1, "one pair of sections within 2 cm");
        let f = &out[0];
        assert!((f.depth - 0.005).abs() < 1e-6, "{}", f.depth);
        assert!((f.normal - Vec3::NEG_Z).length() < 1e-6, "a is pushed down");
        assert_eq!(f.contact.s, 0.5);
        assert_eq!(f.contact.other, Obstacle::Tube { index: 1, s: 0.5 });
    }

    #[test]
    fn a_straight_tube_does_not_touch_itself_but_a_folded_one_does() {
        let a = straight(Vec3::ZERO, Vec3::X, 101, 1.0, 0.01, 0.0);
        let mut out = Vec::new();
        within(0, &a, &mut out);
        assert!(out.is_empty(), "neighbours along the tube are not contacts");
        // Folded back on itself 1.5 cm apart: the two legs touch.
        let mut folded = a;
        for (i, p) in folded.now.iter_mut().enumerate() {
            if i > 50 {
                *p = Vec3::new((100 - i) as f32 * 0.01, 0.015, 0.0);
            }
        }
        folded.index();
        within(0, &folded, &mut out);
        assert!(!out.is_empty());
        assert!(
            out.iter()
                .all(|f| (f.depth - 0.005).abs() < 1e-5 || f.depth < 0.005)
        );
    }

    #[test]
    fn a_guidewire_off_the_catheter_axis_is_pushed_back_into_the_lumen() {
        // Catheter a = 0.7 mm along x; guidewire b = 0.3 mm, 0.5 mm off the
        // axis over its first half and past the catheter's end after.
        let catheter = straight(Vec3::ZERO, Vec3::X, 21, 1.0, 0.001, 0.0007);
        let mut wire = straight(Vec3::new(0.2, 0.0005, 0.0), Vec3::X, 21, 1.6, 0.0003, 0.0);
        wire.now.iter_mut().for_each(|p| p.y = 0.0005);
        let mut out = Vec::new();
        inside(0, &wire, 1, &catheter, &mut out);
        // Sections at x ≤ 1 are in the lumen (room 0.4 mm, 0.1 mm too far
        // out); those past x = 1 are free.
        let in_lumen = wire.now.iter().filter(|p| p.x < 1.0).count();
        assert_eq!(out.len(), in_lumen);
        for f in &out {
            assert!((f.depth - 0.0001).abs() < 1e-7, "{}", f.depth);
            // f32 positions 1 m out resolve a 0.5 mm offset to ~1e-4.
            assert!((f.normal - Vec3::NEG_Y).length() < 1e-3);
        }
    }
}
