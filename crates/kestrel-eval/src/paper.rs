//! The paper's published numbers (§IV, Tables I–III; §V-C, Figs. 9–11), typed in once.

/// One row of Table II: mean absolute deviations from the programmed rectangle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperAbsolute {
    /// Mean |Δx|, mm.
    pub x_mm: f64,
    /// Mean |Δy|, mm.
    pub y_mm: f64,
    /// Mean |Δyaw|, degrees.
    pub yaw_deg: f64,
}

/// One row of Table III: mean absolute deviation of 50 mm steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperRelative {
    /// Mean δx, mm.
    pub x_mm: f64,
    /// Mean δx, percent of the step.
    pub x_pct: f64,
    /// Mean δy, mm.
    pub y_mm: f64,
    /// Mean δy, percent of the step.
    pub y_pct: f64,
}

/// Table II for (converging, distance_m), `None` for a case the paper did not measure.
pub fn table2(converging: bool, distance_m: f64) -> Option<PaperAbsolute> {
    let row = |x_mm, y_mm, yaw_deg| {
        Some(PaperAbsolute {
            x_mm,
            y_mm,
            yaw_deg,
        })
    };
    match (converging, (distance_m * 10.0).round() as i64) {
        (false, 20) => row(43.0, 102.0, 1.1),
        (false, 40) => row(98.0, 137.0, 2.8),
        (true, 20) => row(18.0, 87.0, 1.1),
        (true, 40) => row(42.0, 120.0, 2.0),
        _ => None,
    }
}

/// Table III for (converging, distance_m), `None` for a case the paper did not measure.
pub fn table3(converging: bool, distance_m: f64) -> Option<PaperRelative> {
    let row = |x_mm, x_pct, y_mm, y_pct| {
        Some(PaperRelative {
            x_mm,
            x_pct,
            y_mm,
            y_pct,
        })
    };
    match (converging, (distance_m * 10.0).round() as i64) {
        (false, 20) => row(4.3, 8.7, 1.8, 3.5),
        (false, 40) => row(26.0, 52.1, 3.7, 7.3),
        (true, 20) => row(4.2, 8.3, 0.9, 1.7),
        (true, 40) => row(6.6, 13.1, 1.5, 3.1),
        _ => None,
    }
}

/// One row of Table I: processing times and delays, ms (`None`: the paper prints "-").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperTiming {
    /// Row label as printed.
    pub name: &'static str,
    /// Mean, ms (the paper's "< 0.1" is stored as 0.1).
    pub mean_ms: f64,
    /// Standard deviation, ms.
    pub std_ms: Option<f64>,
    /// Maximum, ms.
    pub max_ms: Option<f64>,
}

/// Table I as printed (2.4 GHz Core2Duo laptop, 15 FPS).
pub const TABLE1: [PaperTiming; 8] = [
    PaperTiming {
        name: "load image from driver",
        mean_ms: 0.5,
        std_ms: Some(0.4),
        max_ms: Some(1.9),
    },
    PaperTiming {
        name: "LED-recogn., all LEDs",
        mean_ms: 0.7,
        std_ms: Some(0.2),
        max_ms: Some(2.1),
    },
    PaperTiming {
        name: "LED-recogn., three LEDs",
        mean_ms: 5.8,
        std_ms: Some(0.6),
        max_ms: Some(7.3),
    },
    PaperTiming {
        name: "LED-recogn., no LED",
        mean_ms: 20.1,
        std_ms: Some(1.2),
        max_ms: Some(28.4),
    },
    PaperTiming {
        name: "3D-reconstruction",
        mean_ms: 0.1,
        std_ms: None,
        max_ms: None,
    },
    PaperTiming {
        name: "position- and orientation",
        mean_ms: 0.1,
        std_ms: None,
        max_ms: None,
    },
    PaperTiming {
        name: "communication, roundtrip",
        mean_ms: 55.1,
        std_ms: Some(18.8),
        max_ms: Some(96.0),
    },
    PaperTiming {
        name: "camera delay",
        mean_ms: 86.9,
        std_ms: Some(20.6),
        max_ms: Some(121.0),
    },
];

/// The paper's end-to-end figures (§IV-A): mean 71 ms, worst 121 + 96/2 = 169 ms from a
/// change of the vehicle to a response at the vehicle.
pub const LATENCY_MEAN_MS: f64 = 71.0;
/// See [`LATENCY_MEAN_MS`].
pub const LATENCY_WORST_MS: f64 = 169.0;

/// Fig. 9, stationary hovering (§V-C): "Only slow oscillation with an amplitude of
/// ≈ 15 cm occur." The amplitude of the horizontal wobble, m.
pub const HOVER_AMPLITUDE_M: f64 = 0.15;

/// Fig. 9 as a peak-to-peak figure (our `p2p_xy_cm`): an oscillation of amplitude A
/// swings over 2A, so ≈ 30 cm (derived from [`HOVER_AMPLITUDE_M`], §V-C).
pub const HOVER_P2P_XY_M: f64 = 2.0 * HOVER_AMPLITUDE_M;

/// Fig. 10, disturbances (§V-C): "The large disturbance of the y-axis for example could
/// be compensated within 5 s." An upper bound on the recovery time, s. (The paper's
/// pushes came at t = 3.5 s along y and 12.5 s along x; how large they were, and what
/// counted as compensated, it does not say.)
pub const DISTURBANCE_RECOVERY_MAX_S: f64 = 5.0;

/// Capture of a frame → its pose arriving at the vehicle, mean, ms, derived from Table I
/// and §IV-A: the camera delay of 86.9 ms "included an interframe delay of 33 ms on
/// average" (the wait for the next frame, before the capture), plus half the 55.1 ms
/// communication round trip; the processing times in between are "negligible" (§IV-A).
/// 86.9 − 33 + 55.1 / 2 = 81.45 ms: what our `delay_ts` (and `delay_est`) measure.
pub const CAPTURE_TO_VEHICLE_MS: f64 = 86.9 - 33.0 + 55.1 / 2.0;
