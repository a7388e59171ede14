//! CDR encode/decode cost of the messages the system sends most: a 28-joint JointState (100 Hz
//! and up), a TFMessage of the link tree, and a camera-sized CompressedImage.

use criterion::{criterion_group, criterion_main, Criterion};
use rcp_msgs::builtin_interfaces::Time;
use rcp_msgs::cdr;
use rcp_msgs::geometry_msgs::TransformStamped;
use rcp_msgs::sensor_msgs::{CompressedImage, JointState};
use rcp_msgs::std_msgs::Header;
use rcp_msgs::tf2_msgs::TFMessage;

fn header() -> Header {
    Header { stamp: Time { sec: 1_700_000_000, nanosec: 123 }, frame_id: "base_link".into() }
}

fn joint_state() -> JointState {
    let n = 28;
    JointState {
        header: header(),
        name: (0..n).map(|i| format!("joint_{i:02}")).collect(),
        position: (0..n).map(|i| i as f64 * 0.01).collect(),
        velocity: vec![0.0; n],
        effort: vec![],
    }
}

fn tf() -> TFMessage {
    TFMessage {
        transforms: (0..30)
            .map(|i| TransformStamped { header: header(), child_frame_id: format!("link_{i}"), ..Default::default() })
            .collect(),
    }
}

fn image() -> CompressedImage {
    CompressedImage { header: header(), format: "jpeg".into(), data: vec![0x5a; 100_000] }
}

fn bench(c: &mut Criterion) {
    let js = joint_state();
    let js_bytes = cdr::to_bytes(&js).unwrap_or_default();
    c.bench_function("encode JointState 28 joints", |b| b.iter(|| cdr::to_bytes(&js)));
    c.bench_function("decode JointState 28 joints", |b| b.iter(|| cdr::from_bytes::<JointState>(&js_bytes)));

    let t = tf();
    let tf_bytes = cdr::to_bytes(&t).unwrap_or_default();
    c.bench_function("encode TFMessage 30 transforms", |b| b.iter(|| cdr::to_bytes(&t)));
    c.bench_function("decode TFMessage 30 transforms", |b| b.iter(|| cdr::from_bytes::<TFMessage>(&tf_bytes)));

    let img = image();
    let img_bytes = cdr::to_bytes(&img).unwrap_or_default();
    c.bench_function("encode CompressedImage 100 kB", |b| b.iter(|| cdr::to_bytes(&img)));
    c.bench_function("decode CompressedImage 100 kB", |b| b.iter(|| cdr::from_bytes::<CompressedImage>(&img_bytes)));
}

criterion_group!(benches, bench);
criterion_main!(benches);
