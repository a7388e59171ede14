//! Writes the head camera's picture from a chosen pose to a JPEG file, to look at the renderer's output:
//! `cargo run --example camera_snapshot -- OUT.jpg X Y YAW_DEG [PAN_DEG TILT_DEG]`.

use hoap3_kinematics::Robot;
use joint_state_sim::camera::{self, CameraRenderer};
use joint_state_sim::trajectory::{PointRequest, TrajectoryRequest};
use joint_state_sim::world::{DriftModel, SimWorld};
use joint_state_sim::SimParams;
use rcp_common::Scenario;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let num = |i: usize| -> anyhow::Result<f64> { Ok(args.get(i).map(|s| s.parse()).transpose()?.unwrap_or(0.0)) };
    let out = args.first().cloned().unwrap_or_else(|| "camera.jpg".into());
    let mut scenario = Scenario::lunar()?;
    scenario.world.start.x_m = num(1)?;
    scenario.world.start.y_m = num(2)?;
    scenario.world.start.yaw_rad = num(3)?.to_radians();
    let params = SimParams::default();
    let drift = DriftModel { scale_error: 0.0, yaw_drift_rad_per_m: 0.0, sigma_per_m: 0.0, sigma_initial_m: 0.0 };
    let mut world = SimWorld::new(Robot::hoap3()?, &scenario, drift, params.camera(), 0.04, 0)?;
    let req = TrajectoryRequest {
        joint_names: vec!["head_pan".into(), "head_tilt".into()],
        points: vec![PointRequest { time_from_start_s: 0.5, positions: vec![num(4)?.to_radians(), num(5)?.to_radians()], velocities: vec![] }],
        start_ns: None,
    };
    world.command(&req).map_err(|e| anyhow::anyhow!("{e}"))?;
    for k in 1..=120 {
        world.step(k * 5_000_000);
    }
    let renderer = CameraRenderer::new(params.camera(), scenario.world.corridor);
    let mut frame = renderer.new_frame();
    let t = std::time::Instant::now();
    renderer.render(&camera::camera_pose(&world)?, world.objects(), &mut frame);
    let render_s = t.elapsed().as_secs_f64();
    let jpeg = camera::encode_jpeg(&frame, camera::DEFAULT_JPEG_QUALITY)?;
    std::fs::write(&out, &jpeg)?;
    println!("{out}: {} bytes, rendered in {:.2} ms; detections: {:?}", jpeg.len(), render_s * 1e3, world.detections().iter().map(|d| (&d.object_id, d.bbox)).collect::<Vec<_>>());
    Ok(())
}
