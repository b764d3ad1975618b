//! What travels on the simulated ground → vehicle link: the MAVLink 2 bytes a real
//! Kestrel sends (the same codec, `kestrel-mavlink`): per message an `ODOMETRY` (capture
//! time in `time_usec`, `world_from_body` in `LOCAL_FRD` / `BODY_FRD`, estimator
//! `VISION`, quality −1 with NaN fields when tracking failed) and a
//! `SET_POSITION_TARGET_LOCAL_NED` (the setpoint; the send time in `time_boot_ms`). The
//! vehicle side decodes them back into a [`LinkMessage`], so the demo exercises the codec
//! and flies on what survives it: f32 positions and quaternions (≈ 0.1 µm at 1 m),
//! microsecond capture times and millisecond send times (the simulator's tick).

use kestrel_mavlink::messages::{
    MAV_ESTIMATOR_TYPE_VISION, MAV_FRAME_BODY_FRD, MAV_FRAME_LOCAL_FRD, MAV_FRAME_LOCAL_NED,
    Message, Odometry, SetPositionTargetLocalNed, TYPE_MASK_POSITION_YAW,
};
use kestrel_mavlink::wire::{FrameHeader, decode_all, encode};
use kestrel_types::{LinkMessage, Setpoint};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

/// Ground-station side: `LinkMessage` → bytes, with its own sequence numbers.
#[derive(Debug, Default)]
pub struct LinkEncoder {
    seq: u8,
}

impl LinkEncoder {
    /// The frames for one message (two MAVLink 2 frames, concatenated).
    pub fn encode(&mut self, msg: &LinkMessage) -> Vec<u8> {
        let nan = f32::NAN;
        let (p, q, quality) = match &msg.world_from_body {
            Some(w) => {
                let t = w.translation.vector;
                let r = w.rotation;
                (
                    [t.x as f32, t.y as f32, t.z as f32],
                    [r.w as f32, r.i as f32, r.j as f32, r.k as f32],
                    100,
                )
            }
            None => ([nan; 3], [nan; 4], -1),
        };
        let mut unknown = [0f32; 21];
        unknown[0] = nan;
        let odometry = Message::Odometry(Box::new(Odometry {
            time_usec: msg.t_capture_ns / 1000,
            x: p[0],
            y: p[1],
            z: p[2],
            q,
            vx: nan,
            vy: nan,
            vz: nan,
            rollspeed: nan,
            pitchspeed: nan,
            yawspeed: nan,
            pose_covariance: unknown,
            velocity_covariance: unknown,
            frame_id: MAV_FRAME_LOCAL_FRD,
            child_frame_id: MAV_FRAME_BODY_FRD,
            reset_counter: 0,
            estimator_type: MAV_ESTIMATOR_TYPE_VISION,
            quality,
        }));
        let sp = msg.setpoint.position_m;
        let target = Message::SetPositionTargetLocalNed(Box::new(SetPositionTargetLocalNed {
            time_boot_ms: (msg.t_sent_ns / 1_000_000) as u32,
            x: sp.x as f32,
            y: sp.y as f32,
            z: sp.z as f32,
            vx: 0.0,
            vy: 0.0,
            vz: 0.0,
            afx: 0.0,
            afy: 0.0,
            afz: 0.0,
            yaw: msg.setpoint.yaw_rad as f32,
            yaw_rate: 0.0,
            type_mask: TYPE_MASK_POSITION_YAW,
            target_system: 1,
            target_component: 1,
            coordinate_frame: MAV_FRAME_LOCAL_NED,
        }));
        let mut out = Vec::with_capacity(400);
        for m in [odometry, target] {
            let header = FrameHeader {
                seq: self.seq,
                system_id: 1,
                component_id: kestrel_mavlink::messages::MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY,
                msg_id: m.id(),
            };
            self.seq = self.seq.wrapping_add(1);
            if let Some(frame) = encode(header, &m) {
                out.extend_from_slice(&frame);
            }
        }
        out
    }
}

/// Vehicle side: the bytes of one message → the `LinkMessage`, or `None` when either
/// frame did not survive (bad CRC, cut).
pub fn decode(bytes: &[u8]) -> Option<LinkMessage> {
    let mut odometry = None;
    let mut target = None;
    for (_, m) in decode_all(bytes) {
        match m {
            Message::Odometry(o) => odometry = Some(o),
            Message::SetPositionTargetLocalNed(s) => target = Some(s),
            _ => {}
        }
    }
    let (o, s) = (odometry?, target?);
    let world_from_body = (o.quality >= 0 && o.x.is_finite()).then(|| {
        let q = Quaternion::new(
            f64::from(o.q[0]),
            f64::from(o.q[1]),
            f64::from(o.q[2]),
            f64::from(o.q[3]),
        );
        Isometry3::from_parts(
            Translation3::new(f64::from(o.x), f64::from(o.y), f64::from(o.z)),
            UnitQuaternion::from_quaternion(q),
        )
    });
    Some(LinkMessage {
        t_capture_ns: o.time_usec * 1000,
        t_sent_ns: u64::from(s.time_boot_ms) * 1_000_000,
        world_from_body,
        setpoint: Setpoint {
            position_m: Vector3::new(f64::from(s.x), f64::from(s.y), f64::from(s.z)),
            yaw_rad: f64::from(s.yaw),
        },
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    fn message(pose: Option<Isometry3<f64>>) -> LinkMessage {
        LinkMessage {
            t_capture_ns: 12_345_000_000,
            t_sent_ns: 12_400_000_000,
            world_from_body: pose,
            setpoint: Setpoint {
                position_m: Vector3::new(0.5, -0.25, -1.0),
                yaw_rad: 0.7,
            },
        }
    }

    #[test]
    fn a_message_survives_the_codec_to_f32_precision() {
        let pose = Isometry3::from_parts(
            Translation3::new(1.25, -0.5, -1.1),
            UnitQuaternion::from_euler_angles(0.05, -0.1, 2.0),
        );
        let mut enc = LinkEncoder::default();
        let back = decode(&enc.encode(&message(Some(pose)))).unwrap();
        assert_eq!(back.t_capture_ns, 12_345_000_000);
        assert_eq!(back.t_sent_ns, 12_400_000_000);
        let w = back.world_from_body.unwrap();
        // f32: 2⁻²⁴ relative, ≈ 1e-7 m at 1 m; the rotation to ≈ 1e-7 rad.
        assert!((w.translation.vector - pose.translation.vector).norm() < 1e-6);
        assert!(w.rotation.angle_to(&pose.rotation) < 1e-6);
        assert!((back.setpoint.position_m - Vector3::new(0.5, -0.25, -1.0)).norm() < 1e-6);
        assert!((back.setpoint.yaw_rad - 0.7).abs() < 1e-6);
    }

    #[test]
    fn lost_tracking_arrives_as_no_pose_and_a_cut_message_as_nothing() {
        let mut enc = LinkEncoder::default();
        let bytes = enc.encode(&message(None));
        assert!(decode(&bytes).unwrap().world_from_body.is_none());
        assert!(decode(&bytes[..bytes.len() - 3]).is_none());
    }
}
