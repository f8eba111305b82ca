//! Step-size control: the fixed step of a case, or the automatic step that
//! follows the contacts present and imminent.

use crate::contact::{ContactStats, normal};
use crate::persist::{Decoder, Encoder, Persist, StateError};

/// How the step is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepPolicy {
    /// A fixed step, s.
    Fixed(f64),
    /// Adaptive: see [`StepControl::next_step`].
    Auto {
        /// Steps per Hertz collision time.
        steps_per_collision: f64,
        /// Largest step allowed, s.
        max_step: f64,
    },
}

/// Chooses the next step from the contacts present and imminent.
#[derive(Debug, Clone)]
pub struct StepControl {
    /// The policy.
    pub policy: StepPolicy,
    /// (K/m*)^2 of the stiffest possible pair, for impacts not begun yet.
    pub stiffest: f64,
    /// |g|, m/s^2.
    pub gravity: f64,
    /// Neighbour skin, m.
    pub skin: f64,
    current: f64,
    /// Largest squared impact measure q^2 whose collision time still allows
    /// the current step (adaptive policy only).
    measure_limit: f64,
    /// Consecutive steps for which a larger step would have been acceptable.
    growth_streak: u32,
}

impl StepControl {
    /// A controller. An adaptive one starts at `max_step` and comes down
    /// to what the first contact statistics allow.
    pub fn new(policy: StepPolicy, stiffest: f64, gravity: f64, skin: f64) -> Self {
        let (current, measure_limit) = match policy {
            StepPolicy::Fixed(dt) => (dt, f64::NAN),
            StepPolicy::Auto { steps_per_collision, max_step } => {
                (max_step, (normal::measure_time_factor() / (steps_per_collision * max_step)).powi(10))
            }
        };
        StepControl { policy, stiffest, gravity, skin, current, measure_limit, growth_streak: 0 }
    }

    /// The step in force now, s.
    pub fn current(&self) -> f64 {
        self.current
    }

    /// The next step, given the contact statistics and the largest speed
    /// (m/s). In auto mode a step L is acceptable when it is at most
    /// - `max_step`, and the step that keeps every displacement under a
    ///   quarter skin;
    /// - the current contacts' collision time / steps_per_collision (the
    ///   collision time of each contact from its closing speed and stored
    ///   elastic energy);
    /// - for contacts that have not begun: half the shortest time in which a
    ///   gap could close at its pair's closing speed (exact free flight, any
    ///   length), unless the step also resolves an impact of the stiffest
    ///   pair at the largest possible closing speed.
    ///
    /// Steps are powers of two below `max_step`: the step halves until it is
    /// acceptable, and doubles when twice it would be acceptable, at once if
    /// nothing touches, else only after that has held for four collision
    /// times of steps (a step that changes inside a collision breaks the
    /// symplectic energy balance of a bounce; resting contacts may coarsen). Collision times enter through
    /// t_c <= L  <=>  q^2 >= (c / (N L))^10, so no power is evaluated per step.
    pub fn next_step(&mut self, stats: &ContactStats, max_speed: f64) -> f64 {
        let (steps, max_step) = match self.policy {
            StepPolicy::Fixed(dt) => return dt,
            StepPolicy::Auto { steps_per_collision, max_step } => (steps_per_collision, max_step),
        };
        let g = self.gravity;
        let v_close = 2.0 * max_speed + g * self.current;
        // Largest T with a T + b T^2 <= budget.
        let within = |a: f64, b: f64, budget: f64| {
            if b > 0.0 {
                (-a + (a * a + 4.0 * b * budget).sqrt()) / (2.0 * b)
            } else if a > 0.0 {
                budget / a
            } else {
                f64::INFINITY
            }
        };
        let free_limit = max_step.min(within(max_speed, 0.5 * g, 0.25 * self.skin));
        let gap_step = 0.5 * stats.min_closing_time.max(0.0);
        let impact = (self.stiffest * v_close).powi(2);
        let acceptable = |step: f64, limit: f64| {
            step <= free_limit
                && (stats.touching == 0 || stats.impact_measure <= limit)
                && (step <= gap_step || impact <= limit)
        };
        while !acceptable(self.current, self.measure_limit) && self.current > f64::MIN_POSITIVE {
            self.current *= 0.5;
            self.measure_limit *= 1024.0;
        }
        if acceptable(2.0 * self.current, self.measure_limit / 1024.0) {
            self.growth_streak += 1;
            if stats.touching == 0 || self.growth_streak as f64 > 4.0 * steps {
                self.current *= 2.0;
                self.measure_limit /= 1024.0;
                self.growth_streak = 0;
            }
        } else {
            self.growth_streak = 0;
        }
        self.current
    }
}

impl Persist for StepControl {
    /// The policy is stored too: its automatic maximum follows the run's
    /// end time, which an extended run changes.
    fn save(&self, out: &mut Encoder) {
        out.section("step_control");
        match self.policy {
            StepPolicy::Fixed(dt) => {
                out.value(0u8);
                out.value(dt);
                out.value(0.0f64);
            }
            StepPolicy::Auto { steps_per_collision, max_step } => {
                out.value(1u8);
                out.value(steps_per_collision);
                out.value(max_step);
            }
        }
        out.value(self.gravity);
        out.value(self.current);
        out.value(self.measure_limit);
        out.value(self.growth_streak);
    }

    fn restore(&mut self, input: &mut Decoder) -> Result<(), StateError> {
        input.section("step_control")?;
        let (kind, a, b) = (input.value::<u8>()?, input.value::<f64>()?, input.value::<f64>()?);
        self.policy = match kind {
            0 => StepPolicy::Fixed(a),
            1 => StepPolicy::Auto { steps_per_collision: a, max_step: b },
            _ => return Err(StateError(format!("unknown step policy {kind}"))),
        };
        self.gravity = input.value()?;
        self.current = input.value()?;
        self.measure_limit = input.value()?;
        self.growth_streak = input.value()?;
        Ok(())
    }
}
