//! Planar and flat poses, angle helpers and the convex support polygon used by the ZMP check.

use serde::{Deserialize, Serialize};

/// Wrap an angle into (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut w = a % two_pi;
    if w <= -std::f64::consts::PI {
        w += two_pi;
    } else if w > std::f64::consts::PI {
        w -= two_pi;
    }
    w
}

/// A pose in the floor plane: position and heading (yaw about +z).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose2 {
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
}

impl Pose2 {
    pub const fn new(x_m: f64, y_m: f64, yaw_rad: f64) -> Self {
        Self { x_m, y_m, yaw_rad }
    }

    /// `self * other`: `other` expressed in `self`'s frame, brought to the parent frame.
    pub fn compose(&self, other: &Pose2) -> Pose2 {
        let (s, c) = self.yaw_rad.sin_cos();
        Pose2 {
            x_m: self.x_m + c * other.x_m - s * other.y_m,
            y_m: self.y_m + s * other.x_m + c * other.y_m,
            yaw_rad: wrap_angle(self.yaw_rad + other.yaw_rad),
        }
    }

    /// `self^-1 * other`: `other` expressed in `self`'s frame.
    pub fn relative(&self, other: &Pose2) -> Pose2 {
        let (s, c) = self.yaw_rad.sin_cos();
        let dx = other.x_m - self.x_m;
        let dy = other.y_m - self.y_m;
        Pose2 { x_m: c * dx + s * dy, y_m: -s * dx + c * dy, yaw_rad: wrap_angle(other.yaw_rad - self.yaw_rad) }
    }

    /// A point given in this frame, in the parent frame.
    pub fn transform_point(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw_rad.sin_cos();
        [self.x_m + c * p[0] - s * p[1], self.y_m + s * p[0] + c * p[1]]
    }

    /// A parent-frame point expressed in this frame.
    pub fn inverse_transform_point(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw_rad.sin_cos();
        let dx = p[0] - self.x_m;
        let dy = p[1] - self.y_m;
        [c * dx + s * dy, -s * dx + c * dy]
    }

    pub fn distance_to(&self, other: &Pose2) -> f64 {
        (other.x_m - self.x_m).hypot(other.y_m - self.y_m)
    }
}

/// A pose with no roll or pitch: the soles and the pelvis while walking on flat ground.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlatPose {
    pub x_m: f64,
    pub y_m: f64,
    pub z_m: f64,
    pub yaw_rad: f64,
}

impl FlatPose {
    pub const fn new(x_m: f64, y_m: f64, z_m: f64, yaw_rad: f64) -> Self {
        Self { x_m, y_m, z_m, yaw_rad }
    }

    pub fn from_pose2(p: &Pose2, z_m: f64) -> Self {
        Self { x_m: p.x_m, y_m: p.y_m, z_m, yaw_rad: p.yaw_rad }
    }

    pub fn to_pose2(&self) -> Pose2 {
        Pose2 { x_m: self.x_m, y_m: self.y_m, yaw_rad: self.yaw_rad }
    }
}

/// Mean of two headings along the shorter arc.
pub fn mean_angle(a: f64, b: f64) -> f64 {
    wrap_angle(a + 0.5 * wrap_angle(b - a))
}

/// Corners of a sole rectangle centred on `sole`, counter-clockwise.
pub fn sole_corners(sole: &Pose2, half_length_m: f64, half_width_m: f64) -> [[f64; 2]; 4] {
    [
        sole.transform_point([half_length_m, half_width_m]),
        sole.transform_point([-half_length_m, half_width_m]),
        sole.transform_point([-half_length_m, -half_width_m]),
        sole.transform_point([half_length_m, -half_width_m]),
    ]
}

/// Convex hull (counter-clockwise, no repeated end point) by the monotone chain.
pub fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut pts: Vec<[f64; 2]> = points.to_vec();
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * pts.len());
    for &p in &pts {
        while hull.len() >= 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(p);
    }
    let lower_len = hull.len() + 1;
    for &p in pts.iter().rev().skip(1) {
        while hull.len() >= lower_len && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(p);
    }
    hull.pop();
    hull
}

/// Signed distance from `p` to the boundary of a counter-clockwise convex polygon:
/// positive inside (the distance to the nearest edge line), negative outside.
pub fn signed_distance_inside(polygon: &[[f64; 2]], p: [f64; 2]) -> f64 {
    let n = polygon.len();
    if n < 3 {
        return f64::NEG_INFINITY;
    }
    let mut min = f64::INFINITY;
    for i in 0..n {
        let a = polygon[i];
        let b = polygon[(i + 1) % n];
        let ex = b[0] - a[0];
        let ey = b[1] - a[1];
        let len = ex.hypot(ey);
        if len <= f64::EPSILON {
            continue;
        }
        // Left-hand normal points inwards for a counter-clockwise polygon.
        let d = (ex * (p[1] - a[1]) - ey * (p[0] - a[0])) / len;
        min = min.min(d);
    }
    min
}

/// Distance from point `p` to the segment `a`-`b`.
pub fn point_segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let ex = b[0] - a[0];
    let ey = b[1] - a[1];
    let len2 = ex * ex + ey * ey;
    let t = if len2 <= f64::EPSILON { 0.0 } else { (((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / len2).clamp(0.0, 1.0) };
    (p[0] - (a[0] + t * ex)).hypot(p[1] - (a[1] + t * ey))
}

/// Shortest distance between segments `a`-`b` and `c`-`d` (zero when they intersect).
pub fn segment_segment_distance(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> f64 {
    let orient = |p: [f64; 2], q: [f64; 2], r: [f64; 2]| (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]);
    let o1 = orient(a, b, c);
    let o2 = orient(a, b, d);
    let o3 = orient(c, d, a);
    let o4 = orient(c, d, b);
    if o1 * o2 < 0.0 && o3 * o4 < 0.0 {
        return 0.0;
    }
    point_segment_distance(a, c, d)
        .min(point_segment_distance(b, c, d))
        .min(point_segment_distance(c, a, b))
        .min(point_segment_distance(d, a, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compose_and_relative_are_inverse() {
        let a = Pose2::new(0.3, -0.2, 1.1);
        let b = Pose2::new(-0.1, 0.4, -2.5);
        let r = a.relative(&a.compose(&b));
        assert!((r.x_m - b.x_m).abs() < 1e-12 && (r.y_m - b.y_m).abs() < 1e-12);
        assert!(wrap_angle(r.yaw_rad - b.yaw_rad).abs() < 1e-12);
    }

    #[test]
    fn hull_of_two_soles_contains_the_gap_between_them() {
        let l = Pose2::new(0.0, 0.055, 0.0);
        let r = Pose2::new(0.0, -0.055, 0.0);
        let mut pts = sole_corners(&l, 0.05, 0.03).to_vec();
        pts.extend_from_slice(&sole_corners(&r, 0.05, 0.03));
        let hull = convex_hull(&pts);
        assert_eq!(hull.len(), 4);
        assert!((signed_distance_inside(&hull, [0.0, 0.0]) - 0.05).abs() < 1e-12);
        assert!((signed_distance_inside(&hull, [0.0, 0.1]) + 0.015).abs() < 1e-12);
    }

    #[test]
    fn segments_crossing_have_zero_distance() {
        assert_eq!(segment_segment_distance([0.0, 0.0], [1.0, 1.0], [0.0, 1.0], [1.0, 0.0]), 0.0);
        assert!((segment_segment_distance([0.0, 0.0], [1.0, 0.0], [0.0, 0.5], [1.0, 0.5]) - 0.5).abs() < 1e-12);
    }
}
