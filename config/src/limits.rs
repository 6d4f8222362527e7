//! Sanity limits: values a scenario may not exceed, whatever the physics would allow. Each one
//! keeps every position, time and energy of a run finite and the run finishable; the reasons are
//! in docs/scenario.md ("Limits").

/// The longest simulated run, s (11.6 days). `SimTime` counts u64 nanoseconds, so the type alone
/// would allow 1.8e10 s; at the default 1 ms step 1e6 s is already 1e9 physics steps, about 5 h
/// in process and days over Zenoh on a 2-core machine. Anything longer is a typo, not an
/// experiment (`duration_s = 1e300` used to run until it was killed).
pub const MAX_DURATION_S: f64 = 1e6;

// No step counter can overflow: a run of MAX_DURATION_S at the finest step (1 ms, since the step
// divides 1000 ms) is 1e9 steps, 1e15 ns, far below u64::MAX = 1.8e19 ns (and below u32::MAX
// steps). Checked at compile time, so a larger limit cannot slip in unnoticed.
const _: () = assert!(MAX_DURATION_S * 1e9 < u64::MAX as f64 && MAX_DURATION_S * 1e3 < u32::MAX as f64);

/// The largest |coordinate| of any position in a scenario (UAVs, template, obstacles, ground
/// station), m. Squared distances of 1e300 overflow to infinity; 1e6 m (1000 km) keeps the radio
/// model's d^4 term and every distance finite with room to spare.
pub const MAX_COORDINATE_M: f64 = 1e6;

/// The largest magnitude of any number in a scenario. No quantity of the schema comes near it
/// (the largest default is 1000); a gain or a size of 1e300 only ever produced infinities.
pub const MAX_MAGNITUDE: f64 = 1e9;

/// The most surface charges the flux field may be estimated to need (obstacle surface area over
/// `charge_spacing_m` squared), 10 x the agents' exact limit of 2,000,000: past it a spacing is
/// refused before anything counts the charges one by one.
pub const MAX_CHARGE_ESTIMATE: f64 = 2e7;
