//! The numbers the paper prints in Tables V-IX, to stand beside ours.
//!
//! Order of scenarios: straight line ("fixed lane"), lane change, double lane change, cross
//! traffic, left turn. Each entry is `[ycoo, luenberger]` for position (m), psi (deg), V (m/s).

/// Scenario names in the order of the paper's tables.
pub const SCENARIOS: [&str; 5] = [
    "straight_line",
    "lane_change",
    "double_lane_change",
    "cross_traffic",
    "left_turn",
];

/// `[pos, psi, v]` each as `[ycoo, luenberger]`.
pub type PerState = [[f64; 2]; 3];

/// Table V: mean RMS over 30 runs.
pub const TABLE_V_RMS: [PerState; 5] = [
    [[0.0001, 0.0001], [0.0209, 0.0599], [0.0048, 0.0302]],
    [[0.0001, 0.0002], [0.0207, 0.0599], [0.0003, 0.0005]],
    [[0.0001, 0.0022], [0.0277, 0.0599], [0.0048, 0.0155]],
    [[0.0001, 0.0080], [0.0528, 0.0599], [0.0048, 0.0223]],
    [[0.0001, 0.0194], [0.0466, 0.0627], [0.0051, 0.0097]],
];

/// Table VI: mean standard deviation of the errors over 30 runs.
pub const TABLE_VI_STD: [PerState; 5] = [
    [[0.0003, 0.0005], [0.0050, 0.0209], [0.0048, 0.0300]],
    [[0.0005, 0.0012], [0.0005, 0.0207], [0.0036, 0.0048]],
    [[0.0005, 0.0013], [0.0050, 0.0270], [0.0048, 0.0151]],
    [[0.0002, 0.0005], [0.0126, 0.0133], [0.0121, 0.0382]],
    [[0.0005, 0.0073], [0.0060, 0.0420], [0.0054, 0.0108]],
];

/// Table VII: p-values `[pos, psi, v]`.
pub const TABLE_VII_P: [[f64; 3]; 5] = [
    [1.0, 2.37e-11, 7.39e-5],
    [0.6758, 2.84e-11, 0.007],
    [5.92e-10, 3.71e-7, 7.43e-4],
    [0.0, 0.038, 0.022],
    [8.22e-15, 0.046, 0.043],
];

/// Table VIII: mean error frequency (Hz).
pub const TABLE_VIII_FREQ: [PerState; 5] = [
    [[4.393, 30.021], [6.191, 42.630], [0.166, 28.113]],
    [[0.020, 30.152], [3.920, 42.603], [0.817, 28.121]],
    [[0.333, 30.045], [2.593, 42.596], [0.215, 28.098]],
    [[0.028, 30.041], [0.136, 42.612], [0.309, 28.113]],
    [[0.004, 30.367], [0.046, 38.738], [0.671, 24.987]],
];

/// Table IX: wheelbase scale, then `[psi, v]` each as `[ycoo, luenberger]` (RMS).
pub const TABLE_IX: [(f64, [[f64; 2]; 2]); 3] = [
    (1.0, [[0.0001, 0.0001], [0.0001, 0.0001]]),
    (0.8, [[0.001, 0.053], [0.012, 0.143]]),
    (1.2, [[0.001, 0.133], [0.011, 0.134]]),
];

/// Index of a scenario in the paper's tables.
pub fn scenario_index(name: &str) -> Option<usize> {
    SCENARIOS.iter().position(|&s| s == name)
}
