//! The node's estimator per encoder message (issue 14): a minute of both
//! wheels at 30 Hz (3600 messages), through the channel, the merge, the
//! pairing, the covariance and the twist, as the node runs them; wheels
//! only, and with a 100 Hz IMU through the gyro-aided filter.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use duckiebot::{RobotParams, Wheel};
use duckiebot_io::Stamp;
use duckiebot_ros::live::{self, Input, Msg, Published, Report, Settings};
use std::sync::mpsc::sync_channel;
use std::time::{Duration, Instant};

struct Count(usize);
impl Report for Count {
    fn estimate(&mut self, p: Published) {
        self.0 += usize::from(!p.heartbeat);
    }
    fn warn(&mut self, _: &'static str, _: String) {}
}

fn inputs(imu: bool) -> Vec<Input> {
    let mut out = Vec::new();
    for k in 0..1800u32 {
        let t = 1.7e9 + f64::from(k) / 30.0;
        for (wheel, lag, speed) in [(Wheel::Left, 0.0, 60.0), (Wheel::Right, 0.011, 80.0)] {
            let t = t + lag;
            let data = (speed * f64::from(k) / 30.0) as i64;
            out.push(Input::Tick {
                wheel,
                t: Stamp::from_secs_f64(t).unwrap(),
                data,
                seq: k,
            });
        }
        if imu {
            for j in 0..3 {
                let t = Stamp::from_secs_f64(t + f64::from(j) * 0.0111).unwrap();
                out.push(Input::Imu {
                    t,
                    gyro_z: 0.3,
                    accel: [0.0, 0.0, 9.81],
                });
            }
        }
    }
    out
}

fn live(c: &mut Criterion) {
    let mut g = c.benchmark_group("node");
    g.sample_size(10);
    g.warm_up_time(Duration::from_millis(500));
    g.measurement_time(Duration::from_secs(2));
    g.throughput(Throughput::Elements(3600));
    for (name, fusion) in [("wheels", None), ("gyro", Some(duckiebot::Fusion::Ekf))] {
        let inputs = inputs(fusion.is_some());
        let settings = Settings {
            fusion,
            ..Settings::defaults(RobotParams::db21m())
        };
        g.bench_function(name, |b| {
            b.iter(|| {
                let (tx, rx) = sync_channel(inputs.len() + 1);
                let now = Instant::now();
                for &i in &inputs {
                    tx.send(Msg::Input(i, now)).unwrap();
                }
                tx.send(Msg::Shutdown).unwrap();
                let mut n = Count(0);
                live::run(rx, &settings, &mut n);
                assert_eq!(n.0, 3600);
            })
        });
    }
    g.finish();
}

criterion_group!(benches, live);
criterion_main!(benches);
