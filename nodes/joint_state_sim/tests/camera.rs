//! The head camera's picture against the simulator's own detections: the antenna is drawn where its detection
//! box says, the picture follows the head's pan and tilt and the robot's heading, and the JPEG decodes back.

use hoap3_kinematics::Robot;
use joint_state_sim::camera::{self, CameraRenderer, Frame};
use joint_state_sim::trajectory::{PointRequest, TrajectoryRequest};
use joint_state_sim::world::{CameraModel, Detection, DriftModel, SimWorld};
use rcp_common::Scenario;

const MS: i64 = 1_000_000;

fn camera_model() -> CameraModel {
    CameraModel { hfov_rad: 60f64.to_radians(), vfov_rad: 45f64.to_radians(), range_m: 1.5, width_px: 320, height_px: 240 }
}

/// The lunar scenario with the robot started at `(x, y, yaw)`.
fn world_at(x: f64, y: f64, yaw: f64) -> (SimWorld, Scenario) {
    let mut s = Scenario::lunar().expect("scenario");
    s.world.start.x_m = x;
    s.world.start.y_m = y;
    s.world.start.yaw_rad = yaw;
    let drift = DriftModel { scale_error: 0.0, yaw_drift_rad_per_m: 0.0, sigma_per_m: 0.0, sigma_initial_m: 0.01 };
    let mut w = SimWorld::new(Robot::hoap3().expect("model"), &s, drift, camera_model(), 0.04, 0).expect("world");
    w.step(5 * MS);
    (w, s)
}

fn move_head(w: &mut SimWorld, pan: f64, tilt: f64) {
    let req = TrajectoryRequest {
        joint_names: vec!["head_pan".into(), "head_tilt".into()],
        points: vec![PointRequest { time_from_start_s: 0.5, positions: vec![pan, tilt], velocities: vec![] }],
        start_ns: None,
    };
    w.command(&req).expect("head trajectory accepted");
    let end = w.now_ns() + 600 * MS;
    while w.now_ns() < end {
        let t = w.now_ns() + 5 * MS;
        w.step(t);
    }
}

fn render(w: &SimWorld, s: &Scenario) -> Frame {
    let r = CameraRenderer::new(camera_model(), s.world.corridor);
    let mut f = r.new_frame();
    r.render(&camera::camera_pose(w).expect("camera frame"), w.objects(), &mut f);
    f
}

fn antenna_index(w: &SimWorld) -> usize {
    w.objects().iter().position(|o| o.spec.id == "antenna").expect("antenna in the scenario")
}

fn detection<'a>(ds: &'a [Detection], id: &str) -> &'a Detection {
    ds.iter().find(|d| d.object_id == id).unwrap_or_else(|| panic!("{id} not detected in {ds:?}"))
}

/// The antenna's pixels lie inside its detection box (a pixel of slack for rounding), and fill most of it: the
/// box is that of the object's bounding box, the picture that of the mast inscribed in it.
fn assert_drawn_in_box(frame: &Frame, index: usize, bbox: [u32; 4]) -> [u32; 4] {
    let drawn = frame.object_bbox(index).expect("antenna drawn");
    let [bx, by, bw, bh] = bbox.map(i64::from);
    let [dx, dy, dw, dh] = drawn.map(i64::from);
    assert!(dx >= bx - 1 && dy >= by - 1 && dx + dw <= bx + bw + 1 && dy + dh <= by + bh + 1, "drawn {drawn:?} outside detected {bbox:?}");
    assert!(dh as f64 >= 0.9 * bh as f64, "drawn {drawn:?} much shorter than detected {bbox:?}");
    assert!(dw as f64 >= 0.6 * bw as f64, "drawn {drawn:?} much narrower than detected {bbox:?}");
    drawn
}

#[test]
fn antenna_ahead_is_drawn_inside_its_detection_box() {
    // The antenna stands at (2.2, 0.1): from x = 1.0 it is 1.2 m ahead, a little to the left.
    let (w, s) = world_at(1.0, 0.0, 0.0);
    let ds = w.detections();
    let d = detection(&ds, "antenna");
    let frame = render(&w, &s);
    let a = antenna_index(&w);
    let drawn = assert_drawn_in_box(&frame, a, d.bbox);
    // Left of the robot's heading is left of the image centre.
    assert!(drawn[0] + drawn[2] / 2 < 160, "antenna at {drawn:?} should be left of centre");
    // Lit by the sun, in the antenna's own colour (light grey-white), not the floor's.
    let [x, y, w_, h] = drawn;
    let centre = frame.pixel(x + w_ / 2, y + h / 2).expect("inside");
    assert!(centre.iter().all(|&c| c > 120) && centre[2] >= centre[0], "antenna pixel {centre:?}");
    // Below the horizon is floor, above it the black sky (the camera is level and lower than the walls' far end
    // is high, so the top rows see the far wall or sky, the bottom rows the floor).
    let bottom = frame.pixel(160, 239).expect("inside");
    assert!(bottom.iter().all(|&c| (70..220).contains(&c)), "floor pixel {bottom:?}");
    assert_eq!(frame.object_pixels(a), frame.mask.iter().filter(|&&m| m == camera::MASK_OBJECT0 + a as u8).count());
}

#[test]
fn panning_and_tilting_the_head_moves_the_antenna_in_the_picture() {
    let (mut w, s) = world_at(1.0, 0.0, 0.0);
    let a = antenna_index(&w);
    let before = render(&w, &s).object_bbox(a).expect("antenna seen");
    // Pan left (positive about z): the antenna slides to the right of the picture.
    move_head(&mut w, 0.3, 0.0);
    let ds = w.detections();
    let panned = assert_drawn_in_box(&render(&w, &s), a, detection(&ds, "antenna").bbox);
    assert!(panned[0] > before[0] + 40, "pan left: {before:?} -> {panned:?}");
    // Tilt down (positive about y): the antenna rises in the picture and more floor shows.
    move_head(&mut w, 0.0, 0.25);
    let ds = w.detections();
    let tilted_frame = render(&w, &s);
    let tilted = assert_drawn_in_box(&tilted_frame, a, detection(&ds, "antenna").bbox);
    assert!(tilted[1] + tilted[3] < before[1] + before[3] - 20, "tilt down: {before:?} -> {tilted:?}");
}

#[test]
fn turned_away_the_camera_sees_no_antenna_but_the_corridor() {
    let (w, s) = world_at(1.0, 0.0, std::f64::consts::PI);
    assert!(w.detections().iter().all(|d| d.object_id != "antenna"));
    let frame = render(&w, &s);
    assert_eq!(frame.object_pixels(antenna_index(&w)), 0);
    // Facing the near end wall 1.5 m away: the middle of the picture is wall, not sky.
    let mid = frame.pixel(160, 120).expect("inside");
    assert!(mid.iter().all(|&c| c > 30), "wall pixel {mid:?}");
}

#[test]
fn drop_site_is_drawn_on_the_floor() {
    // The drop site is a flat patch at (2.6, -0.35): seen from 1.3 m before it with the head tilted down.
    let (mut w, s) = world_at(1.3, -0.35, 0.0);
    move_head(&mut w, 0.0, 0.25);
    let frame = render(&w, &s);
    let site = w.objects().iter().position(|o| o.spec.id == "drop_site").expect("drop site");
    let drawn = frame.object_bbox(site).expect("drop site drawn");
    // A 30 cm patch 1.3 m away, on the floor: low in the picture and wide.
    assert!(drawn[1] > 100 && drawn[2] > 30, "{drawn:?}");
    let [x, y, dw, dh] = drawn;
    let p = frame.pixel(x + dw / 2, y + dh / 2).expect("inside");
    assert!(p[0] > p[2] + 40, "drop site should be orange: {p:?}");
}

#[test]
fn jpeg_decodes_to_the_rendered_picture() {
    let (w, s) = world_at(1.0, 0.0, 0.0);
    let frame = render(&w, &s);
    let jpeg = camera::encode_jpeg(&frame, camera::DEFAULT_JPEG_QUALITY).expect("encoded");
    assert!(jpeg.len() < frame.rgb.len() / 4, "JPEG of {} bytes for {} raw", jpeg.len(), frame.rgb.len());
    let mut decoder = jpeg_decoder::Decoder::new(jpeg.as_slice());
    let pixels = decoder.decode().expect("valid JPEG");
    let info = decoder.info().expect("header");
    assert_eq!((info.width, info.height), (320, 240));
    assert_eq!(pixels.len(), frame.rgb.len());
    let mean_error = pixels.iter().zip(&frame.rgb).map(|(&a, &b)| (a as f64 - b as f64).abs()).sum::<f64>() / pixels.len() as f64;
    assert!(mean_error < 6.0, "mean error {mean_error}");
}
