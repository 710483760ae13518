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
    /// The sections' rotation vectors now and a step ago (tube's frame),
    /// for models whose contacts turn them (`TubeModel::corrects_rotation`;
    /// empty otherwise): the contact point's slip includes the turn.
    pub turn: Vec<Vector3<f64>>,
    /// See `turn`.
    pub turn_previous: Vec<Vector3<f64>>,
    /// The box around the sections now and a step ago \[m\].
    pub lo: Vec3,
    /// See `lo`.
    pub hi: Vec3,
    /// The tube's `TubeCollision` settings that pairs of tubes need.
    pub groups: bevy_rapier3d::prelude::CollisionGroups,
    /// See `groups`.
    pub self_collision: bool,
    /// See `groups`.
    pub inside: Option<Entity>,
    /// The tube's length \[m\].
    pub length: f64,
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
        section_s(i, self.now.len(), self.length)
    }

    /// Arc length a fraction `w` along the segment from section `i` \[m\]
    /// (`L` at most: the core refuses a contact past the tube's end).
    fn s_at(&self, i: usize, w: f32) -> f64 {
        let n = self.now.len();
        if w <= 0.0 {
            return self.s(i);
        }
        if w >= 1.0 {
            return self.s(i + 1);
        }
        (self.length * (i as f64 + w as f64) / (n - 1) as f64).min(self.length)
    }

    /// Section `i`'s displacement over the step (world, f64) \[m\].
    pub fn motion(&self, i: usize) -> Vector3<f64> {
        self.rotation * (self.local[i] - self.local_previous[i])
    }

    /// The displacement over the step of section `i`'s material point `arm`
    /// \[m\] (world) from its axis: its motion and, if the model's contacts
    /// turn it, its turn `ΔΘ × arm`.
    pub fn surface_motion(&self, i: usize, arm: Vector3<f64>) -> Vector3<f64> {
        let turn = match (self.turn.get(i), self.turn_previous.get(i)) {
            (Some(now), Some(before)) => (self.rotation * (now - before)).cross(&arm),
            _ => Vector3::zeros(),
        };
        self.motion(i) + turn
    }
}

/// `normal` in f64, of norm 1 to f64 rounding: an f32 normal (parry's,
/// or a difference over its length) is unit only to some 1e-6, which the
/// core's contact check may refuse.
pub(super) fn unit(normal: Vec3) -> Vector3<f64> {
    let n = to_vector3(normal);
    let length = n.norm();
    if length > 0.0 { n / length } else { n }
}

/// Arc length of section `i` of `n` (`n ≥ 2`) on a tube of `length` \[m\]:
/// `L i / (n - 1)`, the last exactly `L` (`i (L / (n - 1))` may round past
/// it, and the core refuses a contact beyond the tube's end).
pub(super) fn section_s(i: usize, n: usize, length: f64) -> f64 {
    if i + 1 >= n {
        length
    } else {
        length * i as f64 / (n - 1) as f64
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

/// The other side of a tube-tube contact.
struct OtherSection {
    tube: usize,
    s: f64,
    position: Vec3,
    /// From its axis along the normal to the contact point \[m\].
    radius: f64,
}

#[allow(clippy::too_many_arguments)] // one contact's fields, named at each call
fn found(
    a: usize,
    s: f64,
    position: Vec3,
    other: OtherSection,
    normal: Vec3,
    depth: f32,
    slip: Vector3<f64>,
    mu: f32,
    e: f32,
) -> Found {
    Found {
        contact: Contact::new(s, unit(normal), depth as f64)
            .on_tube(a)
            .with_friction(mu.max(0.0) as f64, slip)
            .with_restitution(e.clamp(0.0, 1.0) as f64)
            .against(Obstacle::Tube {
                index: other.tube,
                s: other.s,
                radius: other.radius,
            }),
        position,
        normal,
        depth,
        other: other.tube,
        other_position: other.position,
    }
}

/// How near (beyond touching, as a fraction of the touching distance) a
/// pair of sections is handed to the solve: other contacts' corrections in
/// the same solve (a tube lifted off the ground under another) may close
/// the gap, and the solve keeps it from closing past zero.
const NEAR: f32 = 0.5;

/// Outer wall against outer wall, the tubes as chains of capsules between
/// their sections (a chain of balls is bumpy: a tube lying across another
/// would settle between two of its balls): each pair of segments whose
/// closest points are nearer than the sum of the radii, or near that
/// (tubes `a` and `b`, `a != b`; `b` indexed).
pub(super) fn between(a: usize, sa: &Sections, b: usize, sb: &Sections, out: &mut Vec<Found>) {
    segment_pairs(a, sa, b, sb, None, out);
}

/// Self-contact: segments of one tube further apart along it than `π b`
/// (closer ones touch through the tube's own bend, not as a contact: a
/// half turn of radius `b` is the tightest a tube of radius `b` can make;
/// `a` indexed).
pub(super) fn within(a: usize, sa: &Sections, out: &mut Vec<Found>) {
    let apart = std::f64::consts::PI * sa.outer as f64 + sa.spacing;
    segment_pairs(a, sa, a, sa, Some(apart), out);
}

/// The capsule-capsule contacts of [`between`] and [`within`] (`apart`:
/// the same tube, segments at least that far apart along it \[m\]).
fn segment_pairs(
    a: usize,
    sa: &Sections,
    b: usize,
    sb: &Sections,
    apart: Option<f64>,
    out: &mut Vec<Found>,
) {
    let (na, nb) = (sa.now.len(), sb.now.len());
    if na < 2 || nb < 2 {
        return;
    }
    let reach = sa.outer + sb.outer;
    let near = reach * (1.0 + NEAR);
    let pad = near + 0.5 * (sa.spacing + sb.spacing) as f32;
    let mu = 0.5 * (sa.friction + sb.friction);
    let e = 0.5 * (sa.restitution + sb.restitution);
    let mut seen: Vec<usize> = Vec::new();
    for i in 0..na - 1 {
        let (p0, p1) = (sa.now[i], sa.now[i + 1]);
        seen.clear();
        for j in sb.near(0.5 * (p0 + p1), pad) {
            for k in [j.saturating_sub(1), j.min(nb - 2)] {
                if seen.contains(&k) {
                    continue;
                }
                seen.push(k);
                if let Some(apart) = apart
                    && (k <= i || (k - i) as f64 * sa.spacing < apart)
                {
                    continue;
                }
                let (q0, q1) = (sb.now[k], sb.now[k + 1]);
                let (u, v) = closest_on_segments(p0, p1, q0, q1);
                // A closest point at a shared section is the next
                // segment's too: count it there.
                if (u >= 1.0 && i + 2 < na) || (v >= 1.0 && k + 2 < nb) {
                    continue;
                }
                let (p, q) = (p0.lerp(p1, u), q0.lerp(q1, v));
                let d = p - q;
                let dist = d.length();
                if dist >= near || dist <= 0.0 {
                    continue;
                }
                let n = to_vector3(d / dist);
                let along = |t: &Sections, i: usize, w: f32, arm: Vector3<f64>| {
                    t.surface_motion(i, arm)
                        .lerp(&t.surface_motion(i + 1, arm), w as f64)
                };
                let slip =
                    along(sa, i, u, -n * sa.outer as f64) - along(sb, k, v, n * sb.outer as f64);
                let other = OtherSection {
                    tube: b,
                    s: sb.s_at(k, v),
                    position: q,
                    radius: sb.outer as f64,
                };
                out.push(found(
                    a,
                    sa.s_at(i, u),
                    p,
                    other,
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

/// The parameters `(u, v)` in `[0, 1]²` of the closest points of the
/// segments `p0 p1` and `q0 q1` (Ericson, *Real-Time Collision Detection*,
/// 5.1.9).
fn closest_on_segments(p0: Vec3, p1: Vec3, q0: Vec3, q1: Vec3) -> (f32, f32) {
    let (d1, d2, r) = (p1 - p0, q1 - q0, p0 - q0);
    let (a, e, f) = (d1.length_squared(), d2.length_squared(), d2.dot(r));
    let tiny = f32::EPSILON;
    if a <= tiny && e <= tiny {
        return (0.0, 0.0);
    }
    if a <= tiny {
        return (0.0, (f / e).clamp(0.0, 1.0));
    }
    let c = d1.dot(r);
    if e <= tiny {
        return ((-c / a).clamp(0.0, 1.0), 0.0);
    }
    let b = d1.dot(d2);
    let denom = a * e - b * b;
    let mut u = if denom > tiny * a * e {
        ((b * f - c * e) / denom).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut v = (b * u + f) / e;
    if v < 0.0 {
        v = 0.0;
        u = (-c / a).clamp(0.0, 1.0);
    } else if v > 1.0 {
        v = 1.0;
        u = ((b - c) / a).clamp(0.0, 1.0);
    }
    (u, v)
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
            // The lumen's wall point: a_b from b's axis, away from the
            // normal (which points to b's axis).
            let nrm = to_vector3(-d / dist);
            let wall = -nrm * sb.inner as f64;
            let q_motion = sb
                .surface_motion(at, wall)
                .lerp(&sb.surface_motion(at + 1, wall), t_at as f64);
            let s = sb.s_at(at, t_at);
            let slip = sa.surface_motion(i, -nrm * sa.outer as f64) - q_motion;
            let other = OtherSection {
                tube: b,
                s,
                position: q,
                radius: -(sb.inner as f64),
            };
            out.push(found(
                a,
                sa.s(i),
                sa.now[i],
                other,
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
        // (No turns: the slips are the axis' motions.)
        let mut s = Sections {
            entity: None,
            previous: now.clone(),
            now,
            local_previous: local.clone(),
            local,
            length: length as f64,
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
    fn contact_normals_and_the_last_arc_length_are_within_the_cores_bounds() {
        // An f32 normal 1.4e-6 short of unit is handed to the core at unit
        // length; the last of 8 sections on 0.9 m is at exactly L (7 (0.9 / 7)
        // is 0.9 + 1e-16).
        let n = unit(Vec3::new(0.0, 0.999_998_6, 0.0));
        assert!((n.norm() - 1.0).abs() <= f64::EPSILON, "{}", n.norm());
        assert_eq!(section_s(7, 8, 0.9), 0.9);
        assert_eq!(section_s(0, 8, 0.9), 0.0);
        let mut s = straight(Vec3::ZERO, Vec3::X, 8, 0.9, 0.01, 0.0);
        (s.length, s.spacing) = (0.9, 0.9 / 7.0);
        assert_eq!(s.s_at(6, 1.0), 0.9);
        assert!(s.s_at(6, 0.999_999_9) <= 0.9);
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
        assert_eq!(
            f.contact.other,
            Obstacle::Tube {
                index: 1,
                s: 0.5,
                radius: 0.01_f32 as f64
            }
        );
    }

    #[test]
    fn tubes_crossing_between_sections_touch_as_capsules_without_bumps() {
        // b crosses a at x = 0.55, halfway between a's sections 0.1 apart:
        // the capsules meet there, as deep as at a section.
        let a = straight(Vec3::ZERO, Vec3::X, 11, 1.0, 0.01, 0.0);
        let b = straight(Vec3::new(0.55, -0.5, 0.015), Vec3::Y, 11, 1.0, 0.01, 0.0);
        let mut out = Vec::new();
        between(0, &a, 1, &b, &mut out);
        assert_eq!(out.len(), 1);
        assert!((out[0].depth - 0.005).abs() < 1e-6, "{}", out[0].depth);
        assert!(
            (out[0].contact.s - 0.55).abs() < 1e-6,
            "{}",
            out[0].contact.s
        );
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
