//! The tube's surface from its sampled frames: outer wall, inner wall and
//! the two annular end caps, with smooth normals from the frames and UVs
//! along and around the tube. Pure geometry (no Bevy `Mesh`), so it is
//! tested without a renderer; the `render` feature copies it into a `Mesh`.
//!
//! Layout: `rings` sections (the samples) of `segments + 1` vertices each
//! (the seam is duplicated so UVs wrap), in this order: outer wall, inner
//! wall (only when `a > 0`), start cap, end cap. Each cap is an outer ring
//! and an inner ring (radius `a`, or the axis when `a = 0`). Triangles are
//! counter-clockwise seen from outside.

use bevy::math::{Quat, Vec3};

use crate::TubeFrame;

/// Vertex and index buffers of one tube surface, sized once for a layout
/// and rewritten in place.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TubeSurface {
    /// Vertex positions \[m\], in the frame the samples were given in.
    pub positions: Vec<[f32; 3]>,
    /// Unit vertex normals.
    pub normals: Vec<[f32; 3]>,
    /// `(u, v)`: `u` around the section, `v` along the tube, both in `[0, 1]`.
    pub uvs: Vec<[f32; 2]>,
    /// Triangle list, counter-clockwise seen from outside.
    pub indices: Vec<u32>,
    rings: usize,
    segments: usize,
    hollow: bool,
}

impl TubeSurface {
    /// Vertices a surface of `rings` × `segments` has (`hollow`: a > 0).
    pub fn vertex_count(rings: usize, segments: usize, hollow: bool) -> usize {
        let ring = segments + 1;
        let walls = if hollow { 2 } else { 1 };
        walls * rings * ring + 2 * 2 * ring
    }

    /// Triangles of that surface.
    pub fn triangle_count(rings: usize, segments: usize, hollow: bool) -> usize {
        let walls = if hollow { 2 } else { 1 };
        walls * 2 * (rings - 1) * segments + 2 * 2 * segments
    }

    /// Whether the buffers fit this layout (else [`TubeSurface::build`] resizes).
    pub fn fits(&self, rings: usize, segments: usize, hollow: bool) -> bool {
        self.rings == rings
            && self.segments == segments
            && self.hollow == hollow
            && !self.positions.is_empty()
    }

    /// Write the surface of the annulus `a … b` \[m\] swept along `frames`
    /// (each frame's local z is the section normal), in the frames' space,
    /// `segments ≥ 3` around. Allocates only when the layout changes.
    pub fn build(
        &mut self,
        frames: &[TubeFrame],
        inner_radius: f32,
        outer_radius: f32,
        segments: usize,
    ) {
        let rings = frames.len();
        if rings < 2 || segments < 3 {
            self.positions.clear();
            self.normals.clear();
            self.uvs.clear();
            self.indices.clear();
            return;
        }
        let hollow = inner_radius > 0.0;
        if !self.fits(rings, segments, hollow) {
            self.layout(frames, segments, hollow);
        }
        let ring = segments + 1;
        let mut v = 0;
        let mut put =
            |p: Vec3, n: Vec3, positions: &mut Vec<[f32; 3]>, normals: &mut Vec<[f32; 3]>| {
                positions[v] = p.to_array();
                normals[v] = n.to_array();
                v += 1;
            };
        for (radius, sign) in [(outer_radius, 1.0), (inner_radius, -1.0)] {
            if sign < 0.0 && !hollow {
                continue;
            }
            for f in frames {
                for j in 0..ring {
                    let radial = radial(f.rotation, j, segments);
                    put(
                        f.position + radial * radius,
                        radial * sign,
                        &mut self.positions,
                        &mut self.normals,
                    );
                }
            }
        }
        for (f, sign) in [(&frames[0], -1.0), (&frames[rings - 1], 1.0)] {
            let n = f.rotation * Vec3::Z * sign;
            for radius in [outer_radius, inner_radius] {
                for j in 0..ring {
                    put(
                        f.position + radial(f.rotation, j, segments) * radius,
                        n,
                        &mut self.positions,
                        &mut self.normals,
                    );
                }
            }
        }
        debug_assert_eq!(v, self.positions.len());
    }

    /// Size the buffers and write the parts that depend on the layout only
    /// (UVs, indices).
    fn layout(&mut self, frames: &[TubeFrame], segments: usize, hollow: bool) {
        let rings = frames.len();
        let n = Self::vertex_count(rings, segments, hollow);
        self.positions = vec![[0.0; 3]; n];
        self.normals = vec![[0.0; 3]; n];
        self.uvs = Vec::with_capacity(n);
        self.indices = Vec::with_capacity(3 * Self::triangle_count(rings, segments, hollow));
        self.rings = rings;
        self.segments = segments;
        self.hollow = hollow;
        let ring = segments + 1;
        let length = (frames[rings - 1].s - frames[0].s).max(f32::MIN_POSITIVE);
        let walls = if hollow { 2 } else { 1 };
        for _ in 0..walls {
            for f in frames {
                for j in 0..ring {
                    self.uvs
                        .push([j as f32 / segments as f32, (f.s - frames[0].s) / length]);
                }
            }
        }
        for _cap in 0..2 {
            for scale in [0.5, 0.5 * 0.5] {
                for j in 0..ring {
                    let phi = std::f32::consts::TAU * j as f32 / segments as f32;
                    self.uvs
                        .push([0.5 + scale * phi.cos(), 0.5 + scale * phi.sin()]);
                }
            }
        }
        // Walls: the outer faces outward, the inner (reversed) toward the axis.
        for w in 0..walls {
            let base = (w * rings * ring) as u32;
            for i in 0..rings - 1 {
                for j in 0..segments {
                    let v00 = base + (i * ring + j) as u32;
                    let (v01, v10, v11) = (v00 + 1, v00 + ring as u32, v00 + ring as u32 + 1);
                    if w == 0 {
                        self.indices
                            .extend_from_slice(&[v00, v01, v10, v01, v11, v10]);
                    } else {
                        self.indices
                            .extend_from_slice(&[v00, v10, v01, v01, v10, v11]);
                    }
                }
            }
        }
        // Caps: outer ring then inner ring of each; the start faces -z, the end +z.
        for cap in 0..2 {
            let outer = (walls * rings * ring + cap * 2 * ring) as u32;
            let inner = outer + ring as u32;
            for j in 0..segments as u32 {
                let (o0, o1, i0, i1) = (outer + j, outer + j + 1, inner + j, inner + j + 1);
                if cap == 1 {
                    self.indices.extend_from_slice(&[o0, o1, i0, o1, i1, i0]);
                } else {
                    self.indices.extend_from_slice(&[o0, i0, o1, o1, i0, i1]);
                }
            }
        }
    }

    /// Smallest and largest corner of the vertices (for culling bounds).
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let mut it = self.positions.iter().map(|p| Vec3::from_array(*p));
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p))))
    }
}

/// Unit radial direction of vertex `j` of a ring: the frame's local
/// `(cos φ, sin φ, 0)`.
fn radial(rotation: Quat, j: usize, segments: usize) -> Vec3 {
    let phi = std::f32::consts::TAU * (j % segments) as f32 / segments as f32;
    rotation * Vec3::new(phi.cos(), phi.sin(), 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A helix-like bent tube: frames along a curve, rotated about it.
    fn frames(n: usize) -> Vec<TubeFrame> {
        (0..n)
            .map(|i| {
                let s = i as f32 / (n - 1) as f32;
                let rotation = Quat::from_rotation_y(0.8 * s) * Quat::from_rotation_z(2.0 * s);
                TubeFrame {
                    s: 2.0 * s,
                    position: Vec3::new(0.3 * s * s, 0.1 * s, 2.0 * s),
                    rotation,
                }
            })
            .collect()
    }

    fn check(surface: &TubeSurface, f: &[TubeFrame], a: f32, b: f32, segments: usize) {
        let hollow = a > 0.0;
        let ring = segments + 1;
        let rings = f.len();
        assert_eq!(
            surface.positions.len(),
            TubeSurface::vertex_count(rings, segments, hollow)
        );
        assert_eq!(
            surface.indices.len(),
            3 * TubeSurface::triangle_count(rings, segments, hollow)
        );
        assert_eq!(surface.uvs.len(), surface.positions.len());
        // Every ring's centre lies on the axis; normals are unit and radial.
        for (i, frame) in f.iter().enumerate() {
            let verts = &surface.positions[i * ring..i * ring + segments];
            let centre = verts.iter().map(|p| Vec3::from_array(*p)).sum::<Vec3>() / segments as f32;
            assert!((centre - frame.position).length() < 1e-5, "ring {i} centre");
            for j in 0..ring {
                let p = Vec3::from_array(surface.positions[i * ring + j]);
                let n = Vec3::from_array(surface.normals[i * ring + j]);
                assert!((n.length() - 1.0).abs() < 1e-5);
                assert!(
                    n.dot(p - frame.position) > 0.99 * b,
                    "outer normal points outward"
                );
                assert!(((p - frame.position).length() - b).abs() < 1e-5);
                if hollow {
                    let k = rings * ring + i * ring + j;
                    let pi = Vec3::from_array(surface.positions[k]);
                    let ni = Vec3::from_array(surface.normals[k]);
                    assert!(
                        ni.dot(pi - frame.position) < -0.99 * a,
                        "inner normal points to the axis"
                    );
                }
            }
        }
        // Every triangle's winding agrees with its vertices' normals.
        for t in surface.indices.chunks(3) {
            let [p0, p1, p2] =
                [t[0], t[1], t[2]].map(|k| Vec3::from_array(surface.positions[k as usize]));
            let face = (p1 - p0).cross(p2 - p0);
            let n = Vec3::from_array(surface.normals[t[0] as usize]);
            if face.length() > 1e-12 {
                assert!(face.dot(n) > 0.0, "triangle {t:?} winds against its normal");
            }
        }
    }

    #[test]
    fn hollow_and_solid_surfaces_match_their_frames() {
        let f = frames(9);
        let mut s = TubeSurface::default();
        s.build(&f, 0.05, 0.08, 12);
        check(&s, &f, 0.05, 0.08, 12);
        let mut solid = TubeSurface::default();
        solid.build(&f, 0.0, 0.08, 7);
        check(&solid, &f, 0.0, 0.08, 7);
    }

    #[test]
    fn rebuilding_the_same_layout_reuses_the_buffers() {
        let mut f = frames(5);
        let mut s = TubeSurface::default();
        s.build(&f, 0.05, 0.08, 8);
        let ptr = s.positions.as_ptr();
        let idx = s.indices.clone();
        for frame in &mut f {
            frame.position += Vec3::new(0.0, 1.0, 0.0);
        }
        s.build(&f, 0.05, 0.08, 8);
        assert_eq!(s.positions.as_ptr(), ptr, "positions were reallocated");
        assert_eq!(s.indices, idx);
        check(&s, &f, 0.05, 0.08, 8);
        let (lo, hi) = s.bounds().unwrap();
        assert!(lo.y > 0.9 && hi.z > 1.9);
    }

    #[test]
    fn degenerate_layouts_give_an_empty_surface() {
        let mut s = TubeSurface::default();
        s.build(&frames(1 + 1)[..1], 0.05, 0.08, 8);
        assert!(s.positions.is_empty());
        s.build(&frames(4), 0.05, 0.08, 2);
        assert!(s.indices.is_empty());
    }
}
