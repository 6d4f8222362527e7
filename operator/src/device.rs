//! The simulated PHANTOM Omni: joint-space dynamics (eq. 54) with the device's own gravity
//! compensation, viscous joint friction and hard joint stops, integrated with RK4.
//!
//!   M(th) thdd + C(th, thd) thd + g(th) = tau - D thd,   tau = J^T f + g_comp(th)
//!
//! f is the total Cartesian force at the HIP (device axes): the hand plus the motors' f_m.
//! g_comp = g(th) is what the device's firmware adds so that the hand feels no weight.

use crate::dynamics::{coriolis, gravity, inertia, kinetic_energy};
use crate::error::{finite, non_negative, positive};
use crate::kinematics::{hip_position, jacobian, singularity_margin};
use crate::{JointLimits, OperatorError};
use nalgebra::{Matrix3, Vector3};
use teleswarm_config::OmniParams;

/// Inside the joint stops the device must stay at least this far from a singularity
/// (`kinematics::singularity_margin`) and keep M(theta) safely positive definite.
const MIN_MARGIN_IN_LIMITS: f64 = 0.05;
/// Resolution of the survey of the (th2, th3) region allowed by the stops (M and det J do not
/// depend on th1).
const SURVEY_STEPS: usize = 64;
/// Accuracy bound of one RK4 substep: joints move at most this far in it, rad.
const MAX_ANGLE_PER_SUBSTEP_RAD: f64 = 0.01;
/// However fast the arm, a step is never split into more substeps than this.
const MAX_SUBSTEPS: usize = 256;

#[derive(Clone, Debug)]
pub struct Omni {
    params: OmniParams,
    limits: JointLimits,
    theta: Vector3<f64>,
    theta_dot: Vector3<f64>,
    damping: Vector3<f64>,
    gravity_compensation: bool,
}

impl Omni {
    /// A device at rest at `home_joint_rad`. Refuses parameters whose joint stops would let the
    /// arm reach a singularity or a pose where M(theta) is not positive definite.
    pub fn new(params: &OmniParams) -> Result<Self, OperatorError> {
        positive("operator.device.link_lengths_m", &params.link_lengths_m)?;
        finite("operator.device.offsets_m", &params.offsets_m)?;
        positive("operator.device.inertia_k", &params.inertia_k)?;
        finite("operator.device.gravity_k", &params.gravity_k)?;
        non_negative("operator.device.joint_damping_n_m_s", &params.joint_damping_n_m_s)?;
        finite("operator.device.home_joint_rad", &params.home_joint_rad)?;
        let limits = JointLimits::from_params(params)?;
        survey_limits(params, &limits)?;
        Ok(Omni {
            params: params.clone(),
            theta: Vector3::from(params.home_joint_rad),
            theta_dot: Vector3::zeros(),
            damping: Vector3::from(params.joint_damping_n_m_s),
            limits,
            gravity_compensation: true,
        })
    }

    pub fn params(&self) -> &OmniParams {
        &self.params
    }
    pub fn limits(&self) -> &JointLimits {
        &self.limits
    }
    pub fn theta(&self) -> Vector3<f64> {
        self.theta
    }
    pub fn theta_dot(&self) -> Vector3<f64> {
        self.theta_dot
    }

    /// Places the device; the pose must be finite and inside the joint limits.
    pub fn set_state(&mut self, theta: Vector3<f64>, theta_dot: Vector3<f64>) -> Result<(), OperatorError> {
        finite("theta", theta.as_slice())?;
        finite("theta_dot", theta_dot.as_slice())?;
        if !self.limits.contains(&theta) {
            return Err(OperatorError::invalid("theta", "must lie within the joint limits"));
        }
        self.theta = theta;
        self.theta_dot = theta_dot;
        Ok(())
    }

    /// On by default; tests switch it off to show that gravity is really there.
    pub fn set_gravity_compensation(&mut self, on: bool) {
        self.gravity_compensation = on;
    }

    /// HIP position in device axes, m (eq. 51).
    pub fn hip_position(&self) -> Vector3<f64> {
        hip_position(&self.params, &self.theta)
    }
    /// HIP velocity in device axes, m/s (eq. 52: qdot = J thetadot).
    pub fn hip_velocity(&self) -> Vector3<f64> {
        jacobian(&self.params, &self.theta) * self.theta_dot
    }
    /// 0.5 thetadot^T M thetadot, J.
    pub fn kinetic_energy(&self) -> f64 {
        kinetic_energy(&self.params, &self.theta, &self.theta_dot)
    }

    /// Joint accelerations for a Cartesian HIP force `f` (device axes, N), ignoring the stops.
    pub fn acceleration(
        &self,
        th: &Vector3<f64>,
        thd: &Vector3<f64>,
        f: &Vector3<f64>,
    ) -> Result<Vector3<f64>, OperatorError> {
        self.free_acceleration(th, thd, f, &inertia(&self.params, th))
    }

    /// M^-1 (J^T f + g_comp - C thetadot - g - D thetadot), with M = `m` given.
    fn free_acceleration(
        &self,
        th: &Vector3<f64>,
        thd: &Vector3<f64>,
        f: &Vector3<f64>,
        m: &Matrix3<f64>,
    ) -> Result<Vector3<f64>, OperatorError> {
        let p = &self.params;
        let g = gravity(p, th);
        let g_comp = if self.gravity_compensation { g } else { Vector3::zeros() };
        let tau = jacobian(p, th).transpose() * f + g_comp;
        // Written so that at rest with f = 0 and compensation on the sum is exactly zero.
        let rhs = tau - coriolis(p, th, thd) * thd - g - self.damping.component_mul(thd);
        solve_inertia(m, &rhs).ok_or(OperatorError::InertiaNotPositiveDefinite { theta: (*th).into() })
    }

    /// Advances by `h` seconds with RK4. `force(s, hip, hip_velocity)` is the Cartesian HIP force
    /// (device axes, N) at `s` seconds into the step, evaluated at every stage so that springs
    /// and dampers acting on the stylus are integrated, not sampled. The joint stops are applied
    /// after the step; returns whether one is engaged. On error the state is unchanged.
    ///
    /// The step is split when the arm is fast: near the edge |th2 - th3| = D the model's inertia
    /// has a very light direction, and a hard push can spin the joints at tens of rad/s, where
    /// one 1 ms step would jump across the workspace.
    pub fn step<F>(&mut self, h: f64, force: F) -> Result<bool, OperatorError>
    where
        F: Fn(f64, &Vector3<f64>, &Vector3<f64>) -> Vector3<f64>,
    {
        let (th0, thd0) = (self.theta, self.theta_dot);
        let first = self.derivative(&force, 0.0, &th0, &thd0)?;
        let accel = first.1;
        // Substeps so that no joint moves more than MAX_ANGLE_PER_SUBSTEP_RAD in one.
        let speed = thd0.amax();
        let n_v = speed * h / MAX_ANGLE_PER_SUBSTEP_RAD;
        let n_a = h * (0.5 * accel.amax() / MAX_ANGLE_PER_SUBSTEP_RAD).sqrt();
        let n = (n_v.max(n_a).ceil() as usize).clamp(1, MAX_SUBSTEPS);
        let dt = h / n as f64;
        let mut engaged = false;
        let (mut th, mut thd) = (th0, thd0);
        for i in 0..n {
            let k1 = if i == 0 { first } else { self.derivative(&force, i as f64 * dt, &th, &thd)? };
            let (t_next, td_next) = self.rk4(&force, k1, i as f64 * dt, dt, &th, &thd)?;
            th = t_next;
            thd = td_next;
            let m = inertia(&self.params, &self.limits.project(&th));
            engaged |= self.limits.enforce(&mut th, &mut thd, &m);
        }
        self.theta = th;
        self.theta_dot = thd;
        Ok(engaged)
    }

    /// One RK4 step of `dt` from `s` seconds into the outer step; `k1` is the derivative at its start.
    fn rk4<F>(
        &self,
        force: &F,
        (k1p, k1v): (Vector3<f64>, Vector3<f64>),
        s: f64,
        dt: f64,
        th0: &Vector3<f64>,
        thd0: &Vector3<f64>,
    ) -> Result<(Vector3<f64>, Vector3<f64>), OperatorError>
    where
        F: Fn(f64, &Vector3<f64>, &Vector3<f64>) -> Vector3<f64>,
    {
        let (k2p, k2v) = self.derivative(force, s + 0.5 * dt, &(th0 + 0.5 * dt * k1p), &(thd0 + 0.5 * dt * k1v))?;
        let (k3p, k3v) = self.derivative(force, s + 0.5 * dt, &(th0 + 0.5 * dt * k2p), &(thd0 + 0.5 * dt * k2v))?;
        let (k4p, k4v) = self.derivative(force, s + dt, &(th0 + dt * k3p), &(thd0 + dt * k3v))?;
        let th = th0 + dt / 6.0 * (k1p + 2.0 * k2p + 2.0 * k3p + k4p);
        let thd = thd0 + dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        if !(th.iter().chain(thd.iter()).all(|v| v.is_finite())) {
            return Err(OperatorError::NonFinite { theta: (*th0).into() });
        }
        Ok((th, thd))
    }

    /// (thetadot, thetaddot) at a stage.
    fn derivative<F>(
        &self,
        force: &F,
        s: f64,
        th: &Vector3<f64>,
        thd: &Vector3<f64>,
    ) -> Result<(Vector3<f64>, Vector3<f64>), OperatorError>
    where
        F: Fn(f64, &Vector3<f64>, &Vector3<f64>) -> Vector3<f64>,
    {
        let p = &self.params;
        // An intermediate stage may overshoot a stop, where the model is not valid (M may even be
        // indefinite there): evaluate it at the nearest pose inside, where the stop will put the
        // arm anyway.
        let inside = self.limits.project(th);
        let f = force(s, &hip_position(p, &inside), &(jacobian(p, &inside) * thd));
        let m = inertia(p, &inside);
        let free = self.free_acceleration(&inside, thd, &f, &m)?;
        Ok((*thd, self.limits.constrain_acceleration(&inside, thd, &free, &m)))
    }
}

/// M x = b by Cholesky; None when M is not positive definite (outside the model's validity).
fn solve_inertia(m: &Matrix3<f64>, b: &Vector3<f64>) -> Option<Vector3<f64>> {
    let x = m.cholesky()?.solve(b);
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Checks the whole (th2, th3) region allowed by the stops: regular Jacobian, M positive definite.
fn survey_limits(p: &OmniParams, lim: &JointLimits) -> Result<(), OperatorError> {
    // The smallest eigenvalue of M is compared with its value at home, so the test is unit-free.
    let home = Vector3::from(p.home_joint_rad);
    let m_home = inertia(p, &home).symmetric_eigenvalues().min();
    if m_home.is_nan() || m_home <= 0.0 {
        return Err(OperatorError::InertiaNotPositiveDefinite { theta: p.home_joint_rad });
    }
    let n = SURVEY_STEPS;
    for a in 0..=n {
        for b in 0..=n {
            let t2 = lim.min[1] + (lim.max[1] - lim.min[1]) * a as f64 / n as f64;
            let mut t3 = lim.min[2] + (lim.max[2] - lim.min[2]) * b as f64 / n as f64;
            // Points of the grid outside the band are pulled onto its edge: the edges matter most.
            t3 = t3.clamp(t2 - lim.max_difference, t2 + lim.max_difference);
            if t3 < lim.min[2] || t3 > lim.max[2] {
                continue;
            }
            let th = Vector3::new(0.0, t2, t3);
            if singularity_margin(p, &th) < MIN_MARGIN_IN_LIMITS {
                return Err(OperatorError::invalid(
                    "operator.device.joint_min_rad/joint_max_rad/max_joint_difference_rad",
                    format!("the joint limits allow the near-singular pose theta = {:?} rad", [0.0, t2, t3]),
                ));
            }
            if inertia(p, &th).symmetric_eigenvalues().min() < MIN_MARGIN_IN_LIMITS * m_home {
                return Err(OperatorError::invalid(
                    "operator.device.joint_min_rad/joint_max_rad/max_joint_difference_rad",
                    format!(
                        "the joint limits allow theta = {:?} rad, where M(theta) is (nearly) not positive definite",
                        [0.0, t2, t3]
                    ),
                ));
            }
        }
    }
    Ok(())
}
