//! The actuator stage: command → transport delay → rate limit → lag → saturation.

use super::{Command, Plant, SpeedOverride, SpeedSource};
use crate::can::{MODE_DAMPING, MODE_FORCE};
use crate::hil::rt::fault_engine::ActuatorFault;
use crate::model::StepInputs;

impl Plant {
    /// Command → delay → rate limit → lag → saturation, then the model's step inputs.
    pub(super) fn actuate(&mut self, c: Command) -> StepInputs {
        let a = self.params.actuator;
        let target = if c.mode == MODE_FORCE { c.force } else { 0.0 };
        self.delay_line[self.delay_pos] = target;
        self.delay_pos = (self.delay_pos + 1) % self.delay_line.len();
        let delayed = self.delay_line[self.delay_pos];
        let t = self.tick as f64 * self.dt;
        // The tick's mean speed, so position advances by the distance travelled:
        // exact for a profile (piecewise linear), the trapezoid between the last
        // two bus samples for `SpeedCommand`. A constant speed stays bit for bit.
        let bus_mean = 0.5 * (self.bus_speed_end + self.bus_speed);
        self.bus_speed_end = self.bus_speed;
        let speed = match (self.speed_override, &self.params.speed) {
            (SpeedOverride::Constant(v), _) => v,
            (SpeedOverride::Bus, _) => bus_mean,
            (SpeedOverride::Config, SpeedSource::Constant(v)) => *v,
            (SpeedOverride::Config, SpeedSource::Profile(p)) => p.mean_speed(t, t + self.dt),
            (SpeedOverride::Config, SpeedSource::Bus) => bus_mean,
        };
        match self.faults.actuator() {
            ActuatorFault::None => {}
            // Commands keep flowing through the delay line, but the output does not move.
            ActuatorFault::Stuck => {
                return StepInputs {
                    speed,
                    damper_force: self.force,
                    brush_damping: self.applied.brush_damping,
                };
            }
            // Cut: no force; when it returns it ramps up from zero through the limits.
            ActuatorFault::Passive => {
                self.force = 0.0;
                self.coefficient = 0.0;
                return StepInputs::passive(speed);
            }
        }
        let step = (delayed - self.force).clamp(-a.rate_limit * self.dt, a.rate_limit * self.dt);
        let limited = self.force + step;
        let alpha = if a.lag > 0.0 {
            1.0 - (-self.dt / a.lag).exp()
        } else {
            1.0
        };
        let lagged = self.force + alpha * (limited - self.force);
        self.force = lagged.clamp(-a.max_force, a.max_force);
        let mut saturated = self.force != lagged;
        let brush_damping = if c.mode == MODE_DAMPING {
            let lagged = self.coefficient + alpha * (c.coefficient - self.coefficient);
            self.coefficient = lagged.clamp(0.0, a.max_coefficient);
            saturated |= self.coefficient != lagged;
            Some(self.coefficient)
        } else {
            self.coefficient = 0.0;
            None
        };
        self.counters.actuator_saturations += saturated as u64;
        StepInputs {
            speed,
            damper_force: self.force,
            brush_damping,
        }
    }
}
