//! Rotor speed dynamics: each rotor's speed follows its command through a first-order lag
//! (`motor_time_constant_s`) and stays within [rotor_speed_min, rotor_speed_max].

use teleswarm_config::Airframe;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorModel {
    pub time_constant_s: f64,
    pub speed_min_rad_s: f64,
    pub speed_max_rad_s: f64,
}

impl MotorModel {
    pub fn new(airframe: &Airframe) -> Self {
        MotorModel {
            time_constant_s: airframe.motor_time_constant_s,
            speed_min_rad_s: airframe.rotor_speed_min_rad_s,
            speed_max_rad_s: airframe.rotor_speed_max_rad_s,
        }
    }

    /// A speed or command brought within the rotor's limits.
    pub fn clamp(&self, speed_rad_s: f64) -> f64 {
        speed_rad_s.clamp(self.speed_min_rad_s, self.speed_max_rad_s)
    }

    /// dw/dt = (clamp(w_cmd) - w) / tau. With the command clamped and the speed inside the
    /// limits, the lag never leaves them.
    pub fn speed_rate(&self, speed_rad_s: f64, command_rad_s: f64) -> f64 {
        (self.clamp(command_rad_s) - speed_rad_s) / self.time_constant_s
    }

    /// The command that makes a rotor's *squared* speed (hence its thrust and drag torque, which
    /// are linear in w^2) start towards `target_speed_sq` as a first-order lag with the motor's time
    /// constant: d(w^2)/dt = 2 w (c - w)/tau = (target - w^2)/tau gives c = (w^2 + target) / (2 w).
    ///
    /// Without this, a lag in w seen through the square law lowers the total thrust whenever the
    /// rotors spread apart (a yaw or roll manoeuvre at constant thrust): sqrt is concave, so the
    /// speeds on their way pass below the squares' mean. It uses the measured rotor speeds, which
    /// the motor controllers of an AR.Drone-class vehicle report. The result is clamped to the
    /// limits; near zero speed the square law gives no useful linearisation and the command is
    /// pushed to the limit until the rotor spins up.
    pub fn command_for_speed_sq(&self, speed_rad_s: f64, target_speed_sq: f64) -> f64 {
        let target = target_speed_sq.max(0.0);
        let w = speed_rad_s.max(0.0);
        let command = if w > 1e-6 * self.speed_max_rad_s {
            (w * w + target) / (2.0 * w)
        } else if target > 0.0 {
            self.speed_max_rad_s
        } else {
            0.0
        };
        self.clamp(command)
    }

    /// [`MotorModel::command_for_speed_sq`] for the four rotors.
    pub fn commands_for_speed_sq(&self, speeds_rad_s: &[f64; 4], targets_sq: &[f64; 4]) -> [f64; 4] {
        std::array::from_fn(|j| self.command_for_speed_sq(speeds_rad_s[j], targets_sq[j]))
    }
}
