//! The head camera's picture, sans-IO: a software ray caster of the simulated scene (corridor floor, walls,
//! the cliffs beyond them, the scenario's objects) and its JPEG encoding for `sensor_msgs/CompressedImage`.
//!
//! The projection is the same pinhole as [`SimWorld::detections`](crate::world::SimWorld::detections): camera
//! x forward, y left, z up; image u right, v down; `u = W/2 - fx * y / x` with `fx = (W/2) / tan(hfov/2)`.
//! So a detection's bounding box frames the object in the picture. Each pixel casts one ray through its centre
//! against a handful of planes and the objects' boxes or cylinders: at 320x240 that is a few milliseconds, which
//! a 10 Hz camera can spend without any GPU.

use hoap3_kinematics::nalgebra::{Isometry3, Matrix3, Point3, Vector3};
use rcp_common::scenario::{Corridor, ObjectKind};

use crate::world::{CameraModel, SimObject, SimWorld};

/// Depth of the cliffs beyond the corridor walls, metres below the floor.
pub const CLIFF_DEPTH_M: f64 = 3.0;
/// Spacing of the survey grid painted on the floor, so that motion shows in the picture.
pub const FLOOR_GRID_M: f64 = 0.5;
/// JPEG quality the simulator publishes at (1..=100).
pub const DEFAULT_JPEG_QUALITY: u8 = 80;

/// Nothing was hit in this pixel's mask.
pub const MASK_NONE: u8 = 0;
/// The mask value of the object at index `i` of the object list is `MASK_OBJECT0 + i`.
pub const MASK_OBJECT0: u8 = 1;

/// Sunlight direction (towards the sun), world frame: from behind the start and to the left, so the faces the
/// robot walks towards are lit and the others differ.
const SUN: [f64; 3] = [-0.45, 0.5, 0.75];
const AMBIENT: f64 = 0.35;
const SKY_RGB: [u8; 3] = [6, 6, 12];
const FLOOR_RGB: [f64; 3] = [150.0, 148.0, 142.0];
const WALL_RGB: [f64; 3] = [105.0, 100.0, 95.0];
const CLIFF_FACE_RGB: [f64; 3] = [55.0, 52.0, 50.0];
const CLIFF_FLOOR_RGB: [f64; 3] = [40.0, 40.0, 42.0];

/// Errors of the camera.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    #[error("image {width_px}x{height_px} is too large for JPEG (at most 65535 a side)")]
    TooLarge { width_px: u32, height_px: u32 },
    #[error("JPEG encoding failed: {source}")]
    Jpeg {
        #[source]
        source: jpeg_encoder::EncodingError,
    },
    #[error("the robot model has no frame {frame:?}")]
    NoFrame { frame: &'static str },
}

/// One rendered picture: RGB bytes row by row from the top left, and beside them which object each pixel shows.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    pub width_px: u32,
    pub height_px: u32,
    /// `width_px * height_px * 3` bytes.
    pub rgb: Vec<u8>,
    /// One byte a pixel: [`MASK_NONE`] or [`MASK_OBJECT0`] + the object's index. Tests and tools read it; the
    /// published picture does not carry it.
    pub mask: Vec<u8>,
}

impl Frame {
    pub fn new(width_px: u32, height_px: u32) -> Self {
        let n = width_px as usize * height_px as usize;
        Self { width_px, height_px, rgb: vec![0; n * 3], mask: vec![MASK_NONE; n] }
    }

    /// The RGB of pixel (u, v), if inside.
    pub fn pixel(&self, u: u32, v: u32) -> Option<[u8; 3]> {
        if u >= self.width_px || v >= self.height_px {
            return None;
        }
        let i = (v as usize * self.width_px as usize + u as usize) * 3;
        Some([self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]])
    }

    /// The smallest box `[x, y, width, height]` holding every pixel of object `index`, if any is visible.
    pub fn object_bbox(&self, index: usize) -> Option<[u32; 4]> {
        let want = u8::try_from(index + MASK_OBJECT0 as usize).ok()?;
        let w = self.width_px as usize;
        let (mut u0, mut v0, mut u1, mut v1) = (usize::MAX, usize::MAX, 0, 0);
        for (i, _) in self.mask.iter().enumerate().filter(|(_, &m)| m == want) {
            let (u, v) = (i % w, i / w);
            u0 = u0.min(u);
            v0 = v0.min(v);
            u1 = u1.max(u);
            v1 = v1.max(v);
        }
        (u0 != usize::MAX).then(|| [u0 as u32, v0 as u32, (u1 - u0 + 1) as u32, (v1 - v0 + 1) as u32])
    }

    /// How many pixels show object `index`.
    pub fn object_pixels(&self, index: usize) -> usize {
        match u8::try_from(index + MASK_OBJECT0 as usize) {
            Ok(want) => self.mask.iter().filter(|&&m| m == want).count(),
            Err(_) => 0,
        }
    }
}

/// What a ray hit, nearest first.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Surface {
    Sky,
    Floor { x: f64, y: f64 },
    Wall { normal: Vector3<f64>, z: f64 },
    CliffFloor,
    Object { index: usize, normal: Vector3<f64> },
}

/// An object with its frame prepared for one picture.
struct ObjectFrame<'a> {
    object: &'a SimObject,
    to_local: Matrix3<f64>,
    origin_local: Vector3<f64>,
    to_world: Matrix3<f64>,
}

/// Renders the head camera's view of a corridor and its objects.
#[derive(Debug, Clone)]
pub struct CameraRenderer {
    camera: CameraModel,
    corridor: Corridor,
    sun: Vector3<f64>,
}

impl CameraRenderer {
    pub fn new(camera: CameraModel, corridor: Corridor) -> Self {
        Self { camera, corridor, sun: Vector3::from(SUN).normalize() }
    }

    pub fn camera(&self) -> &CameraModel {
        &self.camera
    }

    /// A new field of view or resolution applies from the next frame.
    pub fn set_camera(&mut self, camera: CameraModel) {
        self.camera = camera;
    }

    /// A frame of the camera's current size, to render into.
    pub fn new_frame(&self) -> Frame {
        Frame::new(self.camera.width_px, self.camera.height_px)
    }

    /// Renders the view from `camera_pose` (the `head_camera` frame in the world) into `frame`, resizing it to
    /// the camera's resolution if needed.
    pub fn render(&self, camera_pose: &Isometry3<f64>, objects: &[SimObject], frame: &mut Frame) {
        let c = self.camera;
        if frame.width_px != c.width_px || frame.height_px != c.height_px {
            *frame = Frame::new(c.width_px, c.height_px);
        }
        let (w, h) = (c.width_px as f64, c.height_px as f64);
        let fx = (w / 2.0) / (c.hfov_rad / 2.0).tan();
        let fy = (h / 2.0) / (c.vfov_rad / 2.0).tan();
        let origin = camera_pose.translation.vector;
        let rot = camera_pose.rotation.to_rotation_matrix().into_inner();
        // Each object's frame is inverted once per frame, as matrices (cheaper per pixel than quaternions), and
        // the camera position is put in it once too: only the ray direction changes from pixel to pixel.
        let locals: Vec<ObjectFrame<'_>> = objects
            .iter()
            .map(|o| {
                let inv = o.pose.inverse();
                let to_local = inv.rotation.to_rotation_matrix().into_inner();
                let origin_local = (inv * Point3::from(origin)).coords;
                ObjectFrame { object: o, to_local, origin_local, to_world: o.pose.rotation.to_rotation_matrix().into_inner() }
            })
            .collect();
        for v in 0..c.height_px {
            let dz = -(v as f64 + 0.5 - h / 2.0) / fy;
            for u in 0..c.width_px {
                let dy = -(u as f64 + 0.5 - w / 2.0) / fx;
                let dir = rot * Vector3::new(1.0, dy, dz);
                let (surface, _) = self.trace(&origin, &dir, &locals);
                let i = v as usize * c.width_px as usize + u as usize;
                let (rgb, mask) = self.shade(surface, objects);
                frame.rgb[i * 3..i * 3 + 3].copy_from_slice(&rgb);
                frame.mask[i] = mask;
            }
        }
    }

    /// The nearest surface along `origin + t * dir`, t > 0.
    fn trace(&self, origin: &Vector3<f64>, dir: &Vector3<f64>, objects: &[ObjectFrame<'_>]) -> (Surface, f64) {
        let k = &self.corridor;
        let mut best = (Surface::Sky, f64::INFINITY);
        let consider = |s: Surface, t: f64, best: &mut (Surface, f64)| {
            if t > 1e-9 && t < best.1 {
                *best = (s, t);
            }
        };
        if dir.z < 0.0 {
            let t = -origin.z / dir.z;
            let (x, y) = (origin.x + t * dir.x, origin.y + t * dir.y);
            if k.contains(x, y, 0.0) {
                consider(Surface::Floor { x, y }, t, &mut best);
            } else {
                // Beyond the walls the ground falls away: the ray goes on to the foot of the cliffs.
                consider(Surface::CliffFloor, (-CLIFF_DEPTH_M - origin.z) / dir.z, &mut best);
            }
        }
        // Walls stand on the corridor's edges, from the cliff foot to their top; from inside only the part
        // above the floor can be seen, from above the cliff face below it too.
        let z_range = (-CLIFF_DEPTH_M, k.wall_height_m);
        for (axis, at, normal_sign) in [(0usize, k.x_min_m, 1.0), (0, k.x_max_m, -1.0), (1, k.y_min_m, 1.0), (1, k.y_max_m, -1.0)] {
            if dir[axis].abs() < 1e-12 {
                continue;
            }
            let t = (at - origin[axis]) / dir[axis];
            let p = origin + dir * t;
            let (other, lo, hi) = if axis == 0 { (p.y, k.y_min_m, k.y_max_m) } else { (p.x, k.x_min_m, k.x_max_m) };
            if other < lo || other > hi || p.z < z_range.0 || p.z > z_range.1 {
                continue;
            }
            let mut normal = Vector3::zeros();
            // The face the ray sees points back at it.
            normal[axis] = if dir[axis] * normal_sign < 0.0 { normal_sign } else { -normal_sign };
            consider(Surface::Wall { normal, z: p.z }, t, &mut best);
        }
        for (index, f) in objects.iter().enumerate() {
            let ld = f.to_local * dir;
            let size = f.object.spec.size_m;
            let hit = match f.object.spec.kind {
                ObjectKind::Graspable => hit_cylinder(&f.origin_local, &ld, size),
                ObjectKind::Site | ObjectKind::Obstacle => hit_box(&f.origin_local, &ld, size),
            };
            if let Some((t, local_normal)) = hit {
                consider(Surface::Object { index, normal: f.to_world * local_normal }, t, &mut best);
            }
        }
        best
    }

    fn lambert(&self, normal: &Vector3<f64>) -> f64 {
        AMBIENT + (1.0 - AMBIENT) * normal.dot(&self.sun).max(0.0)
    }

    fn shade(&self, surface: Surface, objects: &[SimObject]) -> ([u8; 3], u8) {
        let scale = |rgb: [f64; 3], k: f64| rgb.map(|c| (c * k).clamp(0.0, 255.0) as u8);
        match surface {
            Surface::Sky => (SKY_RGB, MASK_NONE),
            Surface::Floor { x, y } => {
                let on_grid = |a: f64| {
                    let r = a.rem_euclid(FLOOR_GRID_M);
                    !(0.01..=FLOOR_GRID_M - 0.01).contains(&r)
                };
                // Regolith: a fixed speckle per 4 cm cell, so the floor has texture without any randomness.
                let cell = ((x / 0.04).floor() as i64, (y / 0.04).floor() as i64);
                let speckle = (hash(cell) % 25) as f64 - 12.0;
                let base = if on_grid(x) || on_grid(y) { 0.78 } else { 1.0 };
                let lit = self.lambert(&Vector3::z());
                (scale(FLOOR_RGB.map(|c| c + speckle), base * lit), MASK_NONE)
            }
            Surface::Wall { normal, z } => {
                let rgb = if z >= 0.0 { WALL_RGB } else { CLIFF_FACE_RGB };
                (scale(rgb, self.lambert(&normal)), MASK_NONE)
            }
            Surface::CliffFloor => (scale(CLIFF_FLOOR_RGB, 1.0), MASK_NONE),
            Surface::Object { index, normal } => {
                let rgb = objects.get(index).map(|o| o.spec.colour_rgb.map(f64::from)).unwrap_or([255.0, 0.0, 255.0]);
                let mask = u8::try_from(index + MASK_OBJECT0 as usize).unwrap_or(u8::MAX);
                (scale(rgb, self.lambert(&normal)), mask)
            }
        }
    }
}

/// A small integer hash (SplitMix64's finaliser) for the floor speckle.
fn hash((a, b): (i64, i64)) -> u64 {
    let mut z = (a as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (b as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Ray against the object's box `[-x/2, x/2] x [-y/2, y/2] x [0, z]` (object frame, base on the floor).
fn hit_box(o: &Vector3<f64>, d: &Vector3<f64>, size: [f64; 3]) -> Option<(f64, Vector3<f64>)> {
    let lo = [-size[0] / 2.0, -size[1] / 2.0, 0.0];
    let hi = [size[0] / 2.0, size[1] / 2.0, size[2]];
    let (mut t_in, mut t_out) = (f64::NEG_INFINITY, f64::INFINITY);
    let mut normal = Vector3::zeros();
    for a in 0..3 {
        if d[a].abs() < 1e-12 {
            if o[a] < lo[a] || o[a] > hi[a] {
                return None;
            }
            continue;
        }
        let (t0, t1) = ((lo[a] - o[a]) / d[a], (hi[a] - o[a]) / d[a]);
        let (near, far, sign) = if t0 < t1 { (t0, t1, -1.0) } else { (t1, t0, 1.0) };
        if near > t_in {
            t_in = near;
            normal = Vector3::zeros();
            normal[a] = sign;
        }
        t_out = t_out.min(far);
    }
    (t_in <= t_out && t_in > 0.0).then_some((t_in, normal))
}

/// Ray against the upright cylinder inscribed in the object's box (radius half the smaller side).
fn hit_cylinder(o: &Vector3<f64>, d: &Vector3<f64>, size: [f64; 3]) -> Option<(f64, Vector3<f64>)> {
    let r = size[0].min(size[1]) / 2.0;
    let top = size[2];
    let mut best: Option<(f64, Vector3<f64>)> = None;
    let mut keep = |t: f64, n: Vector3<f64>| {
        if t > 0.0 && best.is_none_or(|(b, _)| t < b) {
            best = Some((t, n));
        }
    };
    let a = d.x * d.x + d.y * d.y;
    if a > 1e-12 {
        let b = 2.0 * (o.x * d.x + o.y * d.y);
        let c = o.x * o.x + o.y * o.y - r * r;
        let disc = b * b - 4.0 * a * c;
        if disc >= 0.0 {
            let t = (-b - disc.sqrt()) / (2.0 * a);
            let p = o + d * t;
            if p.z >= 0.0 && p.z <= top {
                keep(t, Vector3::new(p.x, p.y, 0.0) / r);
            }
        }
    }
    if d.z.abs() > 1e-12 {
        for (z, nz) in [(top, 1.0), (0.0, -1.0)] {
            let t = (z - o.z) / d.z;
            let p = o + d * t;
            if p.x * p.x + p.y * p.y <= r * r {
                keep(t, Vector3::new(0.0, 0.0, nz));
            }
        }
    }
    best
}

/// Where the head camera is in the world now: the true base pose composed with the `head_camera` frame, so the
/// picture follows the robot's walk and its head's pan and tilt.
pub fn camera_pose(world: &SimWorld) -> Result<Isometry3<f64>, CameraError> {
    let frame = world.robot().frame_index("head_camera").map_err(|_| CameraError::NoFrame { frame: "head_camera" })?;
    Ok(world.base_truth() * world.frame_poses()[frame])
}

/// JPEG bytes of `frame` at `quality` (1..=100).
pub fn encode_jpeg(frame: &Frame, quality: u8) -> Result<Vec<u8>, CameraError> {
    let too_large = || CameraError::TooLarge { width_px: frame.width_px, height_px: frame.height_px };
    let w = u16::try_from(frame.width_px).map_err(|_| too_large())?;
    let h = u16::try_from(frame.height_px).map_err(|_| too_large())?;
    let mut out = Vec::with_capacity(frame.rgb.len() / 8);
    let encoder = jpeg_encoder::Encoder::new(&mut out, quality.clamp(1, 100));
    encoder.encode(&frame.rgb, w, h, jpeg_encoder::ColorType::Rgb).map_err(|source| CameraError::Jpeg { source })?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_and_cylinder_hits_face_the_ray() {
        let size = [0.2, 0.2, 0.4];
        let (t, n) = hit_box(&Vector3::new(-1.0, 0.0, 0.2), &Vector3::new(1.0, 0.0, 0.0), size).expect("box hit");
        assert!((t - 0.9).abs() < 1e-12 && n == Vector3::new(-1.0, 0.0, 0.0), "{t} {n}");
        let (t, n) = hit_cylinder(&Vector3::new(-1.0, 0.0, 0.2), &Vector3::new(1.0, 0.0, 0.0), size).expect("cylinder hit");
        assert!((t - 0.9).abs() < 1e-12 && (n - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-12, "{t} {n}");
        // From above onto the cap, and past the corner of the box where the cylinder is not.
        let (t, n) = hit_cylinder(&Vector3::new(0.0, 0.0, 1.0), &Vector3::new(0.0, 0.0, -1.0), size).expect("cap hit");
        assert!((t - 0.6).abs() < 1e-12 && n == Vector3::z(), "{t} {n}");
        let corner = Vector3::new(-1.0, 0.095, 0.2);
        assert!(hit_box(&corner, &Vector3::x(), [0.2, 0.2, 0.4]).is_some());
        assert!(hit_cylinder(&Vector3::new(-1.0, 0.099, 0.2), &Vector3::x(), [0.2, 0.2, 0.4]).is_some());
        assert!(hit_cylinder(&Vector3::new(-1.0, 0.101, 0.2), &Vector3::x(), [0.2, 0.2, 0.4]).is_none());
        // Behind the ray's origin is no hit.
        assert!(hit_box(&Vector3::new(1.0, 0.0, 0.2), &Vector3::x(), size).is_none());
    }
}
