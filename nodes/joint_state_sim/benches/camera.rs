//! Time per head camera frame: the ray-cast render at 320x240, the JPEG encoding, and both, from the start pose
//! and from near the antenna (objects in view). `cargo bench -p joint_state_sim --bench camera`.

use criterion::{criterion_group, criterion_main, Criterion};
use hoap3_kinematics::Robot;
use joint_state_sim::camera::{self, CameraRenderer};
use joint_state_sim::world::{DriftModel, SimWorld};
use joint_state_sim::SimParams;
use rcp_common::Scenario;

fn world_at(x: f64) -> (SimWorld, Scenario) {
    let mut s = Scenario::lunar().expect("scenario");
    s.world.start.x_m = x;
    let drift = DriftModel { scale_error: 0.0, yaw_drift_rad_per_m: 0.0, sigma_per_m: 0.0, sigma_initial_m: 0.0 };
    let mut w = SimWorld::new(Robot::hoap3().expect("model"), &s, drift, SimParams::default().camera(), 0.04, 0).expect("world");
    w.step(5_000_000);
    (w, s)
}

fn bench(c: &mut Criterion) {
    for (name, x) in [("start", 0.0), ("near_antenna", 1.0)] {
        let (w, s) = world_at(x);
        let r = CameraRenderer::new(SimParams::default().camera(), s.world.corridor);
        let pose = camera::camera_pose(&w).expect("camera");
        let mut frame = r.new_frame();
        c.bench_function(&format!("render_320x240_{name}"), |b| b.iter(|| r.render(&pose, w.objects(), &mut frame)));
        c.bench_function(&format!("jpeg_q80_320x240_{name}"), |b| b.iter(|| camera::encode_jpeg(&frame, camera::DEFAULT_JPEG_QUALITY).expect("jpeg")));
        c.bench_function(&format!("frame_total_{name}"), |b| {
            b.iter(|| {
                r.render(&pose, w.objects(), &mut frame);
                camera::encode_jpeg(&frame, camera::DEFAULT_JPEG_QUALITY).expect("jpeg")
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
