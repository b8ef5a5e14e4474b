//! What Foxglove's 3D panel draws: Foxglove's own messages (the SDK's types, written with their
//! official protobuf schemas) built from a system's [`crate::system::Visual`].
//!
//! Axes are Foxglove's: x forward (towards the leading edge), y to the left (along the span of
//! a wing, from the root), z up. Deflection is positive down and twist positive nose-up, as in
//! the model (docs/theory.md), so a point ξ ahead of the elastic axis at a station with
//! deflection w and twist θ is drawn at `(ξ cos θ, y, −w + ξ sin θ)`.
//!
//! Wing deformations are drawn exaggerated by a view scale (a 1-2-5 number chosen so that the
//! largest deformation of the run is about a tenth of the span); the scale is written beside the
//! wing and in the log's metadata. The section's plate moves with the physical `/tf`: at the
//! default amplitudes (centimetres, degrees on a 0.25 m plate) its motion is visible unscaled.

use foxglove::schemas::{
    line_primitive, Color, CubePrimitive, Duration, FrameTransform, LinePrimitive, Point3, Pose,
    Quaternion, SceneEntity, SceneUpdate, TextPrimitive, Timestamp, TriangleListPrimitive, Vector3,
};
use nalgebra::DVector;
use num_complex::Complex64;

use crate::system::WingVisual;

/// The frame the wing is drawn in.
pub const WORLD: &str = "world";
/// The frame of the section's plate (moved by `/tf`).
pub const SECTION_FRAME: &str = "section";
/// The frame of a section's flap (child of [`SECTION_FRAME`] at the hinge, moved by `/tf`).
pub const FLAP_FRAME: &str = "flap";
/// Largest drawn deformation as a fraction of the span.
pub const VIEW_FRACTION: f64 = 0.1;
/// Largest drawn rotation of a wing's flap relative to its wing (rad, about 29°): the view
/// scale that draws the wing's deformation at [`VIEW_FRACTION`] of the span would turn a flap
/// that moves more than the wing past its own chord, so the flap's rotation bounds the scale
/// too ([`wing_extent`]).
pub const FLAP_VIEW_ANGLE: f64 = 0.5;

/// A log time as Foxglove's timestamp (saturating: logs start at 0 and last far less than
/// 136 years).
pub fn timestamp(t_s: f64) -> Timestamp {
    let ns = (t_s.max(0.0) * 1e9).round();
    let sec = (ns / 1e9).floor();
    let nsec = (ns - sec * 1e9).clamp(0.0, 999_999_999.0);
    Timestamp::new_checked(sec.min(u32::MAX as f64) as u32, nsec as u32).unwrap_or(Timestamp::MAX)
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

/// The point indices `(a, b, c, d)` of strip `j`'s quad in a list of points stored two per
/// station (leading and trailing edge, or hinge and flap edge): `a, b` at station j, `c, d`
/// at j + 1.
fn strip_quad(j: usize) -> (u32, u32, u32, u32) {
    let a = 2 * j as u32;
    (a, a + 1, a + 2, a + 3)
}

fn identity_pose() -> Pose {
    Pose {
        position: Some(Vector3 {
            x: 0.0,
            y: 0.0,
            z: 0.0,
        }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }),
    }
}

fn entity(id: &str, frame: &str, t_s: f64) -> SceneEntity {
    SceneEntity {
        timestamp: Some(timestamp(t_s)),
        frame_id: frame.to_string(),
        id: id.to_string(),
        lifetime: Some(Duration::new(0, 0)),
        ..SceneEntity::default()
    }
}

/// The world → section transform of a typical section: plunge h (down) as −z, pitch θ
/// (nose-up) as a rotation of −θ about +y.
pub fn section_transform(t_s: f64, plunge: f64, pitch: f64) -> FrameTransform {
    FrameTransform {
        timestamp: Some(timestamp(t_s)),
        parent_frame_id: WORLD.to_string(),
        child_frame_id: SECTION_FRAME.to_string(),
        translation: Some(Vector3 {
            x: 0.0,
            y: 0.0,
            z: -plunge,
        }),
        rotation: Some(nose_up(pitch)),
    }
}

/// A rotation nose-up by `angle` (rad) about the span axis y (x forward, z up): the aft
/// chord moves down, as a nose-up pitch or a trailing-edge-down flap moves it.
fn nose_up(angle: f64) -> Quaternion {
    let half = -0.5 * angle;
    Quaternion {
        x: 0.0,
        y: half.sin(),
        z: 0.0,
        w: half.cos(),
    }
}

/// The flap's frame at t: at the hinge, `(a − c) b` along the section frame's x (forward),
/// rotated by β (trailing edge down, as a nose-up pitch moves the aft chord down).
pub fn flap_transform(t_s: f64, semichord: f64, a: f64, hinge: f64, beta: f64) -> FrameTransform {
    FrameTransform {
        timestamp: Some(timestamp(t_s)),
        parent_frame_id: SECTION_FRAME.to_string(),
        child_frame_id: FLAP_FRAME.to_string(),
        translation: Some(Vector3 {
            x: (a - hinge) * semichord,
            y: 0.0,
            z: 0.0,
        }),
        rotation: Some(nose_up(beta)),
    }
}

/// A plate with a flap: the chord ahead of the hinge locked to the `section` frame, the flap
/// (hinge to trailing edge, orange) locked to the `flap` frame.
pub fn flapped_plate(semichord: f64, a: f64, hinge: f64) -> SceneUpdate {
    let b = semichord;
    let slab = |frame: &str, id: &str, x: f64, length: f64, rgba: (f64, f64, f64)| {
        let mut e = entity(id, frame, 0.0);
        e.frame_locked = true;
        e.cubes.push(CubePrimitive {
            pose: Some(Pose {
                position: Some(Vector3 { x, y: 0.0, z: 0.0 }),
                ..identity_pose()
            }),
            size: Some(Vector3 {
                x: length,
                y: 4.0 * b,
                z: 0.04 * b,
            }),
            color: Some(color(rgba.0, rgba.1, rgba.2, 0.9)),
        });
        e
    };
    // Forward of the elastic axis is +x: the leading edge at (a + 1) b, the hinge at (a − c) b.
    let main = slab(
        SECTION_FRAME,
        "chord",
        (a + 0.5 * (1.0 - hinge)) * b,
        (1.0 + hinge) * b,
        (0.2, 0.5, 0.9),
    );
    let flap = slab(
        FLAP_FRAME,
        "flap",
        -0.5 * (1.0 - hinge) * b,
        (1.0 - hinge) * b,
        (0.95, 0.55, 0.1),
    );
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![main, flap],
    }
}

/// The section's plate, locked to the `section` frame: chord 2b, span 4b (for the eye), its
/// elastic axis `a` semichords aft of mid-chord at the frame's origin.
pub fn section_plate(semichord: f64, a: f64) -> SceneUpdate {
    let b = semichord;
    let mut e = entity("chord", SECTION_FRAME, 0.0);
    e.frame_locked = true;
    e.cubes.push(CubePrimitive {
        pose: Some(Pose {
            position: Some(Vector3 {
                x: a * b,
                y: 0.0,
                z: 0.0,
            }),
            ..identity_pose()
        }),
        size: Some(Vector3 {
            x: 2.0 * b,
            y: 4.0 * b,
            z: 0.04 * b,
        }),
        color: Some(color(0.2, 0.5, 0.9, 0.9)),
    });
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![e],
    }
}

/// Deflection (down) and twist (nose-up) at every station for coordinates `q`.
pub fn wing_deformation(v: &WingVisual, q: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let q = DVector::from_column_slice(&q[..v.deflection.ncols().min(q.len())]);
    if q.len() != v.deflection.ncols() {
        return (vec![0.0; v.stations.len()], vec![0.0; v.stations.len()]);
    }
    let w = &v.deflection * &q;
    let th = &v.twist * &q;
    (w.iter().copied().collect(), th.iter().copied().collect())
}

/// The largest drawn displacement of a deformation: deflection, or twist times the larger
/// distance of leading or trailing edge from the elastic axis; with a flap, its rotation β
/// counted as `|β| VIEW_FRACTION span / FLAP_VIEW_ANGLE`, so that a view scale drawing this
/// extent at [`VIEW_FRACTION`] of the span rotates the flap by at most [`FLAP_VIEW_ANGLE`].
pub fn wing_extent(v: &WingVisual, q: &[f64]) -> f64 {
    let (w, th) = wing_deformation(v, q);
    let arm = v.elastic_axis.max(v.chord - v.elastic_axis);
    let wing = w
        .iter()
        .zip(&th)
        .map(|(w, t)| w.abs().max((t * arm).abs()))
        .fold(0.0, f64::max);
    let span = v.stations.last().copied().unwrap_or(1.0);
    let flap = flap_rotation(v, q).abs() * VIEW_FRACTION * span / FLAP_VIEW_ANGLE;
    wing.max(flap)
}

/// The flap's rotation β in `q` (0 without a flap).
fn flap_rotation(v: &WingVisual, q: &[f64]) -> f64 {
    v.flap
        .and_then(|f| q.get(f.coordinate).copied())
        .filter(|b| b.is_finite())
        .unwrap_or(0.0)
}

/// A 1-2-5 view scale that draws a deformation of `extent` at about [`VIEW_FRACTION`] of the
/// span (1 for a wing that does not move).
pub fn view_scale(v: &WingVisual, extent: f64) -> f64 {
    let span = v.stations.last().copied().unwrap_or(1.0);
    if !(extent.is_finite() && extent > 0.0) {
        return 1.0;
    }
    let raw = VIEW_FRACTION * span / extent;
    let decade = 10f64.powf(raw.log10().floor());
    let m = raw / decade;
    let nice = if m >= 5.0 {
        5.0
    } else if m >= 2.0 {
        2.0
    } else {
        1.0
    };
    nice * decade
}

/// The view scale of a run from its coordinates (rows of generalized coordinates, or output rows
/// that begin with them).
pub fn wing_view_scale<'a>(v: &WingVisual, rows: impl IntoIterator<Item = &'a [f64]>) -> f64 {
    let n = v.deflection.ncols();
    let extent = rows
        .into_iter()
        .filter_map(|r| r.get(..n))
        .map(|q| wing_extent(v, q))
        .fold(0.0, f64::max);
    view_scale(v, extent)
}

/// Blue (up) through white to red (down) for a drawn deflection relative to `reference`.
fn deflection_color(w: f64, reference: f64) -> Color {
    let t = if reference > 0.0 {
        (w / reference).clamp(-1.0, 1.0)
    } else {
        0.0
    };
    if t >= 0.0 {
        color(1.0, 1.0 - t, 1.0 - t, 1.0)
    } else {
        color(1.0 + t, 1.0 + t, 1.0, 1.0)
    }
}

/// The deformed wing at time `t_s`: the planform as triangles coloured by deflection, the
/// elastic axis as a line, the undeformed planform as a grey outline, and a label with the view
/// scale. `q` are the generalized coordinates. A flap is a second triangle list (orange), the
/// planform aft of the hinge over its span rotated by β (trailing edge down) about the hinge
/// line of the deformed wing, exaggerated by the same scale; ahead of it the wing's planform
/// ends at the hinge.
///
/// The wing's triangles have two points per station (leading, trailing edge), then with a flap
/// the hinge point of every station; the flap's have the hinge and the flap's trailing edge of
/// each station from `y0` to `y1`.
pub fn wing_scene(v: &WingVisual, q: &[f64], scale: f64, t_s: f64, id: &str) -> SceneUpdate {
    let (w, th) = wing_deformation(v, q);
    let beta = flap_rotation(v, q);
    let d = Deformed {
        v,
        w: &w,
        th: &th,
        scale,
    };
    let (mut tri, axis) = d.surface();
    let flap_tri = d.flap(&mut tri, beta);
    d.surface_indices(&mut tri);
    let (outline, label) = d.outline_and_label();
    let mut e = entity(id, WORLD, t_s);
    e.triangles.push(tri);
    if !flap_tri.points.is_empty() {
        e.triangles.push(flap_tri);
    }
    e.lines.push(axis);
    e.lines.push(outline);
    e.texts.push(label);
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![e],
    }
}

/// A wing drawn deformed by the deflection `w` and twist `th` at its stations, exaggerated by
/// `scale`: the parts of [`wing_scene`].
struct Deformed<'a> {
    v: &'a WingVisual,
    w: &'a [f64],
    th: &'a [f64],
    scale: f64,
}

impl Deformed<'_> {
    fn span(&self) -> f64 {
        self.v.stations.last().copied().unwrap_or(1.0)
    }
    /// The leading edge, this far ahead of the elastic axis.
    fn le(&self) -> f64 {
        self.v.elastic_axis
    }
    fn te(&self) -> f64 {
        self.le() - self.v.chord
    }

    /// The point `xi` ahead of the elastic axis at span `y`, deflected by `w` and twisted by
    /// `th` (both exaggerated by the scale).
    fn point(&self, xi: f64, y: f64, w: f64, th: f64) -> Point3 {
        let (s, c) = (self.scale * th).sin_cos();
        Point3 {
            x: xi * c,
            y,
            z: -self.scale * w + xi * s,
        }
    }

    /// Whether station `j` lies on the flap (the view has stations at its ends).
    fn in_flap(&self, j: usize) -> bool {
        let v = self.v;
        v.flap.is_some_and(|f| {
            let tol = 1e-9 * self.span();
            v.stations[j] >= f.y0 - tol && v.stations[j] <= f.y1 + tol
        })
    }

    /// The planform's points (leading and trailing edge of each station) coloured by
    /// deflection, and the elastic axis.
    fn surface(&self) -> (TriangleListPrimitive, LinePrimitive) {
        let (w, th) = (self.w, self.th);
        let (le, te) = (self.le(), self.te());
        let mut tri = TriangleListPrimitive {
            pose: Some(identity_pose()),
            ..TriangleListPrimitive::default()
        };
        let mut axis = LinePrimitive {
            r#type: line_primitive::Type::LineStrip as i32,
            pose: Some(identity_pose()),
            thickness: 3.0,
            scale_invariant: true,
            color: Some(color(0.1, 0.1, 0.1, 1.0)),
            ..LinePrimitive::default()
        };
        for (j, &y) in self.v.stations.iter().enumerate() {
            let c = deflection_color(self.scale * w[j], VIEW_FRACTION * self.span());
            tri.points.push(self.point(le, y, w[j], th[j]));
            tri.points.push(self.point(te, y, w[j], th[j]));
            tri.colors.push(c);
            tri.colors.push(c);
            axis.points.push(self.point(0.0, y, w[j], th[j]));
        }
        (tri, axis)
    }

    /// With a flap, the hinge point of every station added to the planform `tri`, and the
    /// flap's own triangles (orange) rotated by `beta` about the hinge; else an empty list.
    fn flap(&self, tri: &mut TriangleListPrimitive, beta: f64) -> TriangleListPrimitive {
        let (w, th) = (self.w, self.th);
        let mut flap_tri = TriangleListPrimitive {
            pose: Some(identity_pose()),
            ..TriangleListPrimitive::default()
        };
        let Some(f) = self.v.flap else {
            return flap_tri;
        };
        let xh = self.le() - f.hinge; // the hinge, ahead of the elastic axis
        let orange = color(0.95, 0.55, 0.1, 1.0);
        for (j, &y) in self.v.stations.iter().enumerate() {
            let h = self.point(xh, y, w[j], th[j]);
            tri.points.push(h);
            tri.colors.push(tri.colors[2 * j]);
            if self.in_flap(j) {
                let (s, c) = (self.scale * (th[j] + beta)).sin_cos();
                let arm = self.te() - xh; // negative: the trailing edge is aft of the hinge
                flap_tri.points.push(h);
                flap_tri.points.push(Point3 {
                    x: h.x + arm * c,
                    y,
                    z: h.z + arm * s,
                });
                flap_tri.colors.push(orange);
                flap_tri.colors.push(orange);
            }
        }
        let strips = flap_tri.points.len() / 2;
        for k in 0..strips.saturating_sub(1) {
            let (a, b, c, d) = strip_quad(k);
            flap_tri.indices.extend_from_slice(&[a, b, c, b, d, c]);
        }
        flap_tri
    }

    /// The planform's triangles: two per strip between stations, ahead of the hinge only on
    /// the flap's strips.
    fn surface_indices(&self, tri: &mut TriangleListPrimitive) {
        let ns = self.v.stations.len();
        let on_flap = |j: usize| self.in_flap(j) && self.in_flap(j + 1);
        let hinge = |j: usize| (2 * ns + j) as u32;
        for j in 0..ns.saturating_sub(1) {
            let (a, b, c, d) = strip_quad(j);
            if on_flap(j) {
                // Ahead of the hinge only: the flap is drawn aft of it.
                tri.indices
                    .extend_from_slice(&[a, hinge(j), c, hinge(j), hinge(j + 1), c]);
            } else {
                tri.indices.extend_from_slice(&[a, b, c, b, d, c]);
            }
        }
    }

    /// The undeformed planform (grey) and the label with the view scale.
    fn outline_and_label(&self) -> (LinePrimitive, TextPrimitive) {
        let (le, te, span) = (self.le(), self.te(), self.span());
        let outline = LinePrimitive {
            r#type: line_primitive::Type::LineLoop as i32,
            pose: Some(identity_pose()),
            thickness: 1.0,
            scale_invariant: true,
            points: vec![
                self.point(le, 0.0, 0.0, 0.0),
                self.point(le, span, 0.0, 0.0),
                self.point(te, span, 0.0, 0.0),
                self.point(te, 0.0, 0.0, 0.0),
            ],
            color: Some(color(0.6, 0.6, 0.6, 1.0)),
            ..LinePrimitive::default()
        };
        let label = TextPrimitive {
            pose: Some(Pose {
                position: Some(Vector3 {
                    x: le,
                    y: 1.05 * span,
                    z: 0.0,
                }),
                ..identity_pose()
            }),
            billboard: true,
            font_size: 14.0,
            scale_invariant: true,
            color: Some(color(1.0, 1.0, 1.0, 1.0)),
            text: format!("deformation x{}", self.scale),
        };
        (outline, label)
    }
}

/// The real part of a complex mode shape at phase φ: `Re(ψ e^{iφ})`.
pub fn mode_at_phase(shape: &[Complex64], phase: f64) -> Vec<f64> {
    let rot = Complex64::from_polar(1.0, phase);
    shape.iter().map(|z| (z * rot).re).collect()
}

/// A complex mode shape scaled so that its largest drawn displacement over a period is 1,
/// with the largest coordinate real (a phase reference).
pub fn normalised_mode(v: &WingVisual, shape: &[Complex64]) -> Vec<Complex64> {
    let Some(big) = shape
        .iter()
        .copied()
        .max_by(|a, b| a.norm().total_cmp(&b.norm()))
    else {
        return Vec::new();
    };
    if big.norm() == 0.0 {
        return shape.to_vec();
    }
    let unit: Vec<Complex64> = shape.iter().map(|z| z / big).collect();
    let extent = (0..36)
        .map(|i| {
            wing_extent(
                v,
                &mode_at_phase(&unit, i as f64 * std::f64::consts::TAU / 36.0),
            )
        })
        .fold(0.0, f64::max);
    if extent > 0.0 {
        unit.iter().map(|z| z / extent).collect()
    } else {
        unit
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::system::WingFlapVisual;
    use nalgebra::DMatrix;

    fn strip() -> WingVisual {
        WingVisual {
            stations: vec![0.0, 1.0, 2.0],
            chord: 1.0,
            elastic_axis: 0.25,
            deflection: DMatrix::from_row_slice(3, 2, &[0.0, 0.0, 0.5, 0.0, 1.0, 0.0]),
            twist: DMatrix::from_row_slice(3, 2, &[0.0, 0.0, 0.0, 0.5, 0.0, 1.0]),
            flap: None,
        }
    }

    #[test]
    fn deflection_down_and_twist_nose_up_are_drawn_as_such() {
        let v = strip();
        let down = wing_scene(&v, &[0.1, 0.0], 1.0, 0.0, "w");
        let tip_le = &down.entities[0].triangles[0].points[4];
        assert!(
            (tip_le.z + 0.1).abs() < 1e-15,
            "deflection down is −z: {tip_le:?}"
        );
        let nose_up = wing_scene(&v, &[0.0, 0.1], 1.0, 0.0, "w");
        let p = &nose_up.entities[0].triangles[0].points;
        assert!(
            p[4].z > 0.0 && p[5].z < 0.0,
            "leading edge up, trailing edge down"
        );
        assert!((p[4].z - 0.25 * 0.1f64.sin()).abs() < 1e-15);
    }

    #[test]
    fn the_triangles_cover_the_planform_between_stations() {
        let s = wing_scene(&strip(), &[0.0, 0.0], 1.0, 0.0, "w");
        let t = &s.entities[0].triangles[0];
        assert_eq!(t.points.len(), 6);
        assert_eq!(t.colors.len(), t.points.len());
        assert_eq!(t.indices.len(), 2 * 2 * 3);
        assert!(t.indices.iter().all(|&i| (i as usize) < t.points.len()));
    }

    /// The strip with a flap over the outer half (1 ≤ y ≤ 2), hinged 0.75 aft of the leading
    /// edge, its rotation the third coordinate (deflection and twist columns zero).
    fn flapped_strip() -> WingVisual {
        let mut v = strip();
        v.deflection = v.deflection.insert_column(2, 0.0);
        v.twist = v.twist.insert_column(2, 0.0);
        v.flap = Some(WingFlapVisual {
            y0: 1.0,
            y1: 2.0,
            hinge: 0.75,
            coordinate: 2,
        });
        v
    }

    /// A trailing-edge-down β rotates the flap's trailing edge down about the hinge line of the
    /// deformed wing by the scaled angle; the wing's planform ends at the hinge on the flap's
    /// span and reaches the trailing edge elsewhere.
    #[test]
    fn a_wing_flap_is_drawn_rotated_about_its_hinge() {
        let v = flapped_strip();
        let (w, th, beta, scale) = (0.01, 0.02, 0.05, 3.0);
        let s = wing_scene(&v, &[w, th, beta], scale, 0.0, "w");
        let e = &s.entities[0];
        assert_eq!(e.triangles.len(), 2, "the wing and its flap");
        let (wing, flap) = (&e.triangles[0], &e.triangles[1]);
        // 3 stations × (LE, TE), then 3 hinge points; the flap: 2 stations × (hinge, TE).
        assert_eq!((wing.points.len(), flap.points.len()), (9, 4));
        assert_eq!(flap.indices.len(), 6);
        let (xh, arm) = (0.25 - 0.75, -0.25);
        // At the tip (y = 2): deflection 1 w, twist 1 θ (both scaled).
        let (st, ct) = (scale * th).sin_cos();
        let hinge = &flap.points[2];
        assert!((hinge.x - xh * ct).abs() < 1e-15 && (hinge.y - 2.0).abs() < 1e-15);
        assert!(
            (hinge.z - (-scale * w + xh * st)).abs() < 1e-15,
            "{hinge:?}"
        );
        let (sf, cf) = (scale * (th + beta)).sin_cos();
        let te = &flap.points[3];
        assert!((te.x - (xh * ct + arm * cf)).abs() < 1e-15, "{te:?}");
        assert!((te.z - (hinge.z + arm * sf)).abs() < 1e-15, "{te:?}");
        assert!(
            te.z < wing.points[5].z,
            "the flap's trailing edge below the wing's"
        );
        // The wing's outer strip (on the flap) uses its hinge points (6..9), not its trailing
        // edges; the inner strip reaches the trailing edge.
        let (inner, outer) = wing.indices.split_at(6);
        assert!(outer.iter().all(|&i| i != 3 && i != 5), "{outer:?}");
        assert!(outer.contains(&7) && outer.contains(&8));
        assert!(inner.contains(&1) && inner.contains(&3));
        assert!(wing
            .indices
            .iter()
            .all(|&i| (i as usize) < wing.points.len()));
        // Without a rotation the flap continues the wing's chord to its trailing edge.
        let flat = wing_scene(&v, &[0.0, 0.0, 0.0], scale, 0.0, "w");
        let te = &flat.entities[0].triangles[1].points[3];
        assert!((te.x + 0.75).abs() < 1e-15 && te.z.abs() < 1e-15, "{te:?}");
    }

    /// The flap's rotation bounds the view scale: drawn, it turns by at most
    /// [`FLAP_VIEW_ANGLE`], however little the wing itself moves.
    #[test]
    fn a_flap_rotation_bounds_the_view_scale() {
        let v = flapped_strip();
        let q = [1e-6, 0.0, 0.02];
        let extent = wing_extent(&v, &q);
        assert!((extent - 0.02 * VIEW_FRACTION * 2.0 / FLAP_VIEW_ANGLE).abs() < 1e-16);
        let scale = view_scale(&v, extent);
        assert!(scale * 0.02 <= FLAP_VIEW_ANGLE, "{scale}");
        // The wing's own deformation still counts where it is the larger.
        assert!((wing_extent(&v, &[0.5, 0.0, 0.0]) - 0.5).abs() < 1e-16);
    }

    #[test]
    fn view_scale_is_a_round_number_drawing_a_tenth_of_the_span() {
        let v = strip();
        // span 2, extent 1e-3: 0.2/1e-3 = 200.
        for (extent, scale) in [(1e-3, 200.0), (3e-3, 50.0), (0.0, 1.0), (f64::NAN, 1.0)] {
            let got = view_scale(&v, extent);
            // 1-2-5 numbers times a power of ten: exact up to the rounding of 10^n.
            assert!((got - scale).abs() <= 1e-12 * scale, "{extent}: {got}");
        }
    }

    #[test]
    fn a_normalised_mode_has_unit_extent() {
        let v = strip();
        let shape = [Complex64::new(0.3, 0.1), Complex64::new(0.0, 2.0)];
        let m = normalised_mode(&v, &shape);
        let extent = (0..360)
            .map(|i| {
                wing_extent(
                    &v,
                    &mode_at_phase(&m, i as f64 * std::f64::consts::TAU / 360.0),
                )
            })
            .fold(0.0, f64::max);
        // sampled every 10° for the normalisation, every 1° here: cos(5°) below 1 at worst.
        assert!((extent - 1.0).abs() < 4e-3, "{extent}");
    }

    #[test]
    fn timestamps_split_seconds_and_nanoseconds() {
        let t = timestamp(1.5);
        assert_eq!((t.sec(), t.nsec()), (1, 500_000_000));
        let t = timestamp(-1.0);
        assert_eq!((t.sec(), t.nsec()), (0, 0));
    }
}
