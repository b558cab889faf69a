//! The training environment (MODEL.md §11): the one plant step on the precomputed demand of a
//! scenario, with the controller crate in the loop exactly as on the MCU — the observation is
//! rounded to f32 by [`Sil::measurement`], mapped to the policy state by
//! [`controller::observation::state`], and every raw actor command passes the controller's
//! [`Limiter`] before the plant applies it. So a policy learns inside the envelope it will fly
//! with, and an episode of the env with a policy's commands is, step for step, its SIL run
//! (tested against [`Sil`] through [`crate::sim::simulate::run`]).
//!
//! The reward is minus the stage cost J_k (MODEL.md §8) in units of a cost scale, plus, at the
//! last step, terminal regulation of SoC_sc towards `dp.soc_final` (0.75) ([`RewardConfig`]).

use crate::io::rng::SplitMix64;
use crate::plant::{Plant, PlantState};
use crate::sim::scenario::Scenario;
use crate::sim::strategy::sil::Sil;
use crate::sim::strategy::Observation;
use anyhow::{anyhow, bail, Result};
use controller::observation::{self, STATE_LEN};
use controller::{Limiter, Measurement, Normalisation};

/// The policy state `[P̃_d, SoC_bat, SoC_sc, τ̂]` (MODEL.md §11).
pub type State = [f32; STATE_LEN];

/// How the reward is made from the stage cost and the final SoC_sc.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RewardConfig {
    /// Stage costs are divided by this \[CNY\]; `None`: the mean stage cost of the scenario's
    /// SC-idle run ([`Env::idle_stage_cost_cny`]), so rewards are O(1) on every vehicle.
    pub cost_scale_cny: Option<f64>,
    /// Weight of the quadratic terminal term `((SoC_sc,T − target)/tolerance)²`, in cost-scale
    /// units. Default 0.05: a final SoC one tolerance (0.001) off costs a twentieth of a mean
    /// stage, ten tolerances off five mean stages — enough to steer, small against a cycle's
    /// ~1,800 stages so the cost still dominates.
    pub terminal_weight: f64,
    /// Cap of the quadratic term (in tolerances²) so a far-off start cannot swamp the critic.
    /// Default 400 (20 tolerances).
    pub terminal_cap: f64,
    /// Credit SC energy left above the target at the electricity price (default, the paper's
    /// corrected cost). With the cap, the credit outgrows the quadratic far above the target,
    /// so the terminal reward peaks at SoC_sc = 1 rather than at the target (issue 20: +6 to +50
    /// scale units at 1.0 against 0.75); without it only a deficit is charged and the terminal
    /// reward peaks at the target.
    pub surplus_credit: bool,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            cost_scale_cny: None,
            terminal_weight: 0.05,
            terminal_cap: 400.0,
            surplus_credit: true,
        }
    }
}

/// What one environment step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvStep {
    /// The command after the controller's limiter, the one the plant applied \[W\].
    pub u_w: f32,
    /// The limiter changed the raw command (or faulted).
    pub limited: bool,
    /// Stage cost J_k = C_deg + C_ele of the step \[CNY\] (MODEL.md §8).
    pub cost_cny: f64,
    /// The state at the next step (at the last step: the state after it, τ̂ = 1).
    pub next_state: State,
    /// This was the last step of the cycle.
    pub done: bool,
    /// SoC_sc after the step.
    pub soc_sc_next: f64,
}

/// One scenario as a reinforcement-learning environment.
pub struct Env<'s> {
    scen: &'s Scenario,
    norm: Normalisation,
    limiter: Limiter,
    v_sc_max_v: f64,
    trip_m: f64,
    soc_target: f64,
    soc_tol: f64,
    cost_scale_cny: f64,
    // episode state
    k: usize,
    plant_state: PlantState,
    distance_m: f64,
    soc_sc0: f64,
    /// Σ C_deg and Σ C_ele of the episode, summed apart as the simulator does (same bits).
    episode_deg_cny: f64,
    episode_ele_cny: f64,
    /// What the controller is told of the trip and how its sensors err ([`Sensing`]).
    expected_trip_m: f64,
    noise: Option<(f64, SplitMix64)>,
    /// The current relative errors of the measured P_d, SoC_bat and V_sc.
    noise_now: [f64; 3],
}

/// What the controller is told and how its sensors err (robustness runs of issue 20): the
/// expected trip distance it is given, as a factor of the true one (`None`: unknown, so τ̂ reads
/// 0), and a relative Gaussian error of standard deviation `noise_frac` on each measured P_d,
/// SoC_bat and V_sc, drawn afresh every step from `seed`. The default is the exact controller
/// of the paper (factor 1, no noise).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensing {
    pub trip_factor: Option<f64>,
    pub noise_frac: f64,
    pub seed: u64,
}

impl Default for Sensing {
    fn default() -> Self {
        Self {
            trip_factor: Some(1.0),
            noise_frac: 0.0,
            seed: 0,
        }
    }
}

impl<'s> Env<'s> {
    /// The environment of `scen` (which needs an SC pack); `norm` is the policy's P_d
    /// normalisation (normally [`Env::training_normalisation`] of this scenario).
    pub fn new(scen: &'s Scenario, norm: Normalisation) -> Result<Env<'s>> {
        let plant = &scen.plant;
        let Some(sc) = plant.sc.as_ref() else {
            bail!("the training environment needs an SC pack (--sc NsXpY)");
        };
        if scen.demand.steps.is_empty() {
            bail!("the training environment needs a cycle with at least one step");
        }
        let cfg = Sil::limiter_config(plant)
            .ok_or_else(|| anyhow!("the training environment needs an SC pack"))?;
        let limiter = Limiter::new(cfg).map_err(|e| anyhow!("controller limits: {e}"))?;
        let mut env = Env {
            scen,
            norm,
            limiter,
            v_sc_max_v: sc.v_max,
            trip_m: scen.demand.distance_km() * 1000.0,
            soc_target: scen.preset.dp.soc_final,
            soc_tol: scen.preset.dp.soc_final_tol,
            cost_scale_cny: 1.0,
            k: 0,
            plant_state: plant.initial_state(scen.preset.dp.soc_final),
            distance_m: 0.0,
            soc_sc0: scen.preset.dp.soc_final,
            episode_deg_cny: 0.0,
            episode_ele_cny: 0.0,
            expected_trip_m: 0.0,
            noise: None,
            noise_now: [0.0; 3],
        };
        env.expected_trip_m = env.trip_m;
        env.cost_scale_cny = env.idle_stage_cost_cny().max(f64::MIN_POSITIVE);
        env.reset(env.soc_target);
        Ok(env)
    }

    /// μ and σ of P_d over the scenario's cycle (MODEL.md §11: from the training cycle; stored
    /// in the blob). σ is the population standard deviation.
    pub fn training_normalisation(scen: &Scenario) -> Normalisation {
        Self::pooled_normalisation(&[scen])
    }

    /// μ and σ of P_d pooled over every step of `scens` (a general policy's training drives;
    /// one scenario gives [`Env::training_normalisation`]).
    pub fn pooled_normalisation(scens: &[&Scenario]) -> Normalisation {
        let p: Vec<f64> = scens.iter().flat_map(|s| s.demand.p_d_w()).collect();
        let n = p.len().max(1) as f64;
        let mean = p.iter().sum::<f64>() / n;
        let var = p.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n;
        Normalisation {
            p_d_mean_w: mean as f32,
            p_d_std_w: var.sqrt() as f32,
        }
    }

    pub fn scenario(&self) -> &'s Scenario {
        self.scen
    }

    pub fn plant(&self) -> &'s Plant {
        &self.scen.plant
    }

    pub fn normalisation(&self) -> Normalisation {
        self.norm
    }

    /// The action scale of the actor: the DC/DC rating \[W\].
    pub fn rating_w(&self) -> f64 {
        self.scen.plant.dcdc.rating_w
    }

    pub fn n_steps(&self) -> usize {
        self.scen.demand.steps.len()
    }

    /// The terminal target SoC_sc and tolerance (`dp.soc_final`, `dp.soc_final_tol`).
    pub fn soc_target(&self) -> (f64, f64) {
        (self.soc_target, self.soc_tol)
    }

    /// The SC window (`sc_cell.soc_min`, `sc_cell.soc_max`).
    pub fn soc_window(&self) -> (f64, f64) {
        self.scen
            .plant
            .sc
            .as_ref()
            .map_or((0.0, 0.0), |s| (s.soc_min, s.soc_max))
    }

    /// The cost scale of the reward \[CNY\] (see [`RewardConfig::cost_scale_cny`]).
    pub fn cost_scale_cny(&self, cfg: &RewardConfig) -> f64 {
        cfg.cost_scale_cny.unwrap_or(self.cost_scale_cny)
    }

    /// Mean stage cost of the run with the SC idle (u = 0) from the target SoC \[CNY\].
    pub fn idle_stage_cost_cny(&mut self) -> f64 {
        self.reset(self.soc_target);
        while !self.step_applied(0.0).done {}
        let c = self.episode_cost_cny() / self.n_steps() as f64;
        self.reset(self.soc_target);
        c
    }

    /// Start an episode at SoC_sc,0 = `soc_sc0` (clamped into the SC window), SoC_bat and the
    /// capacity loss at the preset's initial values; returns the state of step 0.
    pub fn reset(&mut self, soc_sc0: f64) -> State {
        let (lo, hi) = self.soc_window();
        let soc = if soc_sc0.is_finite() {
            soc_sc0.clamp(lo, hi)
        } else {
            self.soc_target
        };
        self.k = 0;
        self.plant_state = self.scen.plant.initial_state(soc);
        self.distance_m = 0.0;
        self.soc_sc0 = soc;
        self.episode_deg_cny = 0.0;
        self.episode_ele_cny = 0.0;
        self.limiter.reset();
        self.draw_noise();
        self.state()
    }

    /// Set what the controller is told and how its sensors err (from the next step on; the
    /// noise stream restarts at `sensing.seed`).
    pub fn set_sensing(&mut self, sensing: Sensing) -> Result<()> {
        let Sensing {
            trip_factor,
            noise_frac,
            seed,
        } = sensing;
        if trip_factor.is_some_and(|f| !(f.is_finite() && f > 0.0)) {
            bail!("sensing: the trip factor must be a finite number > 0 (or unknown)");
        }
        if !(noise_frac.is_finite() && (0.0..=0.5).contains(&noise_frac)) {
            bail!("sensing: the noise fraction must lie in [0, 0.5]");
        }
        self.expected_trip_m = trip_factor.map_or(0.0, |f| self.trip_m * f);
        self.noise = (noise_frac > 0.0).then(|| (noise_frac, SplitMix64::new(seed)));
        self.draw_noise();
        Ok(())
    }

    fn draw_noise(&mut self) {
        if let Some((frac, rng)) = self.noise.as_mut() {
            for e in &mut self.noise_now {
                *e = *frac * rng.normal();
            }
        }
    }

    /// The step about to be taken (= `n_steps()` after the last one).
    pub fn k(&self) -> usize {
        self.k
    }

    pub fn soc_sc(&self) -> f64 {
        self.plant_state.soc_sc
    }

    pub fn soc_bat(&self) -> f64 {
        self.plant_state.soc_bat
    }

    /// SoC_sc at the start of the episode.
    pub fn soc_sc0(&self) -> f64 {
        self.soc_sc0
    }

    /// Σ J_k so far in this episode \[CNY\].
    pub fn episode_cost_cny(&self) -> f64 {
        self.episode_deg_cny + self.episode_ele_cny
    }

    /// Distance of the whole cycle \[km\].
    pub fn distance_km(&self) -> f64 {
        self.trip_m / 1000.0
    }

    /// What the MCU measures now (the SIL rounding, [`Sil::measurement`]). After the last step
    /// the demand reads as that of the last step.
    pub fn measurement(&self) -> Measurement {
        let steps = &self.scen.demand.steps;
        let d = steps.get(self.k).or(steps.last());
        let ts = self.scen.plant.ts_s;
        // Sensor errors (none by default: the factors are then never applied).
        let err = |x: f64, i: usize| {
            if self.noise.is_some() {
                x * (1.0 + self.noise_now[i])
            } else {
                x
            }
        };
        Sil::measurement(&Observation {
            k: self.k,
            time_s: self.k as f64 * ts,
            p_d_w: err(d.map_or(0.0, |d| d.p_d_w), 0),
            soc_bat: err(self.plant_state.soc_bat, 1),
            soc_sc: self.plant_state.soc_sc,
            v_sc_v: err(self.plant_state.soc_sc * self.v_sc_max_v, 2),
            distance_m: self.distance_m,
            trip_distance_m: self.expected_trip_m,
        })
    }

    /// The policy state now (MODEL.md §11).
    pub fn state(&self) -> State {
        observation::state(
            &self.measurement(),
            &self.norm,
            self.limiter.config().v_sc_max_v,
        )
    }

    /// Apply the raw actor command `u_raw_w` \[W\]: limiter (MODEL.md §5, exactly as on the
    /// MCU), then the plant step. Stepping past the end repeats the terminal state with zero
    /// cost and `done`.
    pub fn step(&mut self, u_raw_w: f32) -> EnvStep {
        if self.k >= self.n_steps() {
            return self.past_end();
        }
        let m = self.measurement();
        let c = self.limiter.limit(u_raw_w, &m);
        let limited = c.fault.is_some() || c.active.any();
        let mut s = self.step_applied(c.u_w);
        s.limited = limited;
        s
    }

    /// A command that already passed the limiter (or u = 0) through the plant.
    fn step_applied(&mut self, u_w: f32) -> EnvStep {
        if self.k >= self.n_steps() {
            return self.past_end();
        }
        let plant = &self.scen.plant;
        let d = &self.scen.demand.steps[self.k];
        let (o, _) = plant.step_saturating(&self.plant_state, f64::from(u_w), d.p_d_w);
        let cost = o.cost_cny();
        self.plant_state = plant.advance(&self.plant_state, &o);
        self.distance_m += d.v_mean_ms * plant.ts_s;
        self.episode_deg_cny += o.cost_deg_cny;
        self.episode_ele_cny += o.cost_ele_cny;
        self.k += 1;
        self.draw_noise();
        EnvStep {
            u_w,
            limited: false,
            cost_cny: cost,
            next_state: self.state(),
            done: self.k >= self.n_steps(),
            soc_sc_next: self.plant_state.soc_sc,
        }
    }

    fn past_end(&self) -> EnvStep {
        EnvStep {
            u_w: 0.0,
            limited: false,
            cost_cny: 0.0,
            next_state: self.state(),
            done: true,
            soc_sc_next: self.plant_state.soc_sc,
        }
    }

    /// Fly `command(k, SoC_sc, state)` (the raw command in W) closed loop from `soc_sc0` to
    /// the end of the cycle — a policy's SIL run, or the DP expert's rollout — and return the
    /// number of steps the limiter changed the command. The one episode loop of the trainer's
    /// evaluations and expert rollouts and of `hess policies --general`.
    pub fn fly(
        &mut self,
        soc_sc0: f64,
        mut command: impl FnMut(usize, f64, &State) -> f32,
    ) -> usize {
        let mut s = self.reset(soc_sc0);
        let mut limited = 0;
        loop {
            let u = command(self.k, self.soc_sc(), &s);
            let st = self.step(u);
            limited += usize::from(st.limited);
            s = st.next_state;
            if st.done {
                return limited;
            }
        }
    }

    /// The episode's cost so far corrected to its start: plus the value of the SC energy it has
    /// not returned to SoC_sc,0 (negative when above it), [`Plant::sc_energy_change_cny`]
    /// \[CNY\]. At the end of an episode, what gaps to the DP are measured on.
    pub fn corrected_cost_cny(&self) -> f64 {
        self.episode_cost_cny()
            + self
                .scen
                .plant
                .sc_energy_change_cny(self.soc_sc(), self.soc_sc0)
    }

    /// The reward of step `s` (MODEL.md §11): −J_k / scale, and at the last step minus the
    /// terminal term (the SC energy deficit valued at the electricity price, [`Self::terminal_correction_cny`],
    /// in cost-scale units, plus the capped quadratic regulation term of [`RewardConfig`]).
    pub fn reward(&self, s: &EnvStep, cfg: &RewardConfig) -> f64 {
        let scale = self.cost_scale_cny(cfg);
        let mut r = -s.cost_cny / scale;
        if s.done {
            let e = (s.soc_sc_next - self.soc_target) / self.soc_tol;
            let corr = self.terminal_correction_cny(s.soc_sc_next);
            let corr = if cfg.surplus_credit {
                corr
            } else {
                corr.max(0.0)
            };
            r -= corr / scale + cfg.terminal_weight * (e * e).min(cfg.terminal_cap);
        }
        r
    }

    /// The cost of bringing the SC from `soc_sc_final` back to the target SoC, valued at the
    /// electricity price (MODEL.md §10, [`Plant::sc_energy_change_cny`]; negative when it ended
    /// above the target): added to a run's cost it gives the corrected cost on which gaps to the
    /// DP are measured when a policy does not end at the target.
    pub fn terminal_correction_cny(&self, soc_sc_final: f64) -> f64 {
        self.scen
            .plant
            .sc_energy_change_cny(soc_sc_final, self.soc_target)
    }

    /// The episode is over and its final SoC_sc is within the terminal tolerance (the success
    /// criterion |SoC_sc,T − 0.75| ≤ 0.001 of MODEL.md §11).
    pub fn success(&self) -> bool {
        self.k >= self.n_steps() && (self.soc_sc() - self.soc_target).abs() <= self.soc_tol
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scenario::ScenarioSpec;

    fn sedan() -> Scenario {
        ScenarioSpec {
            vehicle: "sedan",
            cycle: Some("cltc_p"),
            sc: Some("109s1p"),
            ..Default::default()
        }
        .load()
        .unwrap()
        .scenario()
        .unwrap()
    }

    #[test]
    fn idle_episode_costs_what_the_battery_only_run_of_the_same_plant_costs() {
        let scen = sedan();
        let mut env = Env::new(&scen, Env::training_normalisation(&scen)).unwrap();
        env.reset(0.75);
        let mut n = 0;
        while !env.step(0.0).done {
            n += 1;
        }
        assert_eq!(n + 1, scen.demand.steps.len());
        let run = scen.run(&mut crate::sim::strategy::BatteryOnly, 0.75, false);
        assert_eq!(env.episode_cost_cny(), run.summary.cost_cny);
        assert_eq!(env.soc_sc(), 0.75);
        assert!(env.success());
    }

    /// An episode of the env driven by a policy's f32 actor is its SIL run, bit for bit.
    #[test]
    fn policy_episode_is_its_sil_run() {
        let scen = sedan();
        let blob = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../firmware-example/weights/placeholder.bin");
        let policy = crate::io::weights::read_blob(&blob).unwrap();
        let mut env = Env::new(&scen, policy.meta.norm).unwrap();
        let mut s = env.reset(0.75);
        let mut us = Vec::new();
        loop {
            let step = env.step(policy.net.forward(&s, policy.meta.action_scale_w));
            us.push(step.u_w);
            s = step.next_state;
            if step.done {
                break;
            }
        }
        let mut sil = Sil::new(policy, controller::Path::F32).unwrap();
        let run = scen.run(&mut sil, 0.75, true);
        assert_eq!(env.episode_cost_cny(), run.summary.cost_cny);
        assert_eq!(Some(env.soc_sc()), run.summary.final_soc_sc);
        let sil_u: Vec<f32> = run.trace.iter().map(|r| r.u_w as f32).collect();
        assert_eq!(us, sil_u);
        assert!(us.iter().any(|&u| u != 0.0));
    }

    /// The default sensing is the exact controller; an unknown trip reads τ̂ = 0; the trip
    /// factor scales τ̂; noise is seeded (same seed, same episode) and perturbs the state.
    #[test]
    fn sensing_variants_change_only_what_the_controller_sees() {
        let scen = sedan();
        let norm = Env::training_normalisation(&scen);
        let mut env = Env::new(&scen, norm).unwrap();
        let scale = env.rating_w() as f32;
        let fly = |env: &mut Env<'_>| {
            let mut states = Vec::new();
            env.fly(0.75, |_, _, s| {
                states.push(*s);
                0.2 * scale * s[0].tanh()
            });
            (states, env.episode_cost_cny())
        };
        let (exact, c0) = fly(&mut env);
        env.set_sensing(Sensing::default()).unwrap();
        assert_eq!(fly(&mut env), (exact.clone(), c0));
        env.set_sensing(Sensing {
            trip_factor: None,
            ..Sensing::default()
        })
        .unwrap();
        let (unknown, _) = fly(&mut env);
        assert!(unknown.iter().all(|s| s[3] == 0.0));
        assert!(exact.last().unwrap()[3] > 0.99);
        env.set_sensing(Sensing {
            trip_factor: Some(2.0),
            ..Sensing::default()
        })
        .unwrap();
        let (long, _) = fly(&mut env);
        let k = exact.len() - 1;
        assert!((f64::from(long[k][3]) - 0.5 * f64::from(exact[k][3])).abs() < 1e-3);
        let noisy = Sensing {
            noise_frac: 0.01,
            seed: 7,
            ..Sensing::default()
        };
        env.set_sensing(noisy).unwrap();
        let a = fly(&mut env);
        env.set_sensing(noisy).unwrap();
        assert_eq!(fly(&mut env), a);
        assert_ne!(a.0, exact);
        for bad in [Some(0.0), Some(f64::NAN), Some(-1.0)] {
            assert!(env
                .set_sensing(Sensing {
                    trip_factor: bad,
                    ..Sensing::default()
                })
                .is_err());
        }
        assert!(env
            .set_sensing(Sensing {
                noise_frac: f64::INFINITY,
                ..Sensing::default()
            })
            .is_err());
    }

    #[test]
    fn limiter_keeps_the_soc_window_for_any_command() {
        let scen = sedan();
        let mut env = Env::new(&scen, Env::training_normalisation(&scen)).unwrap();
        let (lo, hi) = env.soc_window();
        for u in [f32::INFINITY, -1.0e9, 1.0e9, f32::NAN] {
            env.reset(0.75);
            loop {
                let s = env.step(u);
                assert!(s.u_w.abs() as f64 <= env.rating_w());
                assert!((lo..=hi).contains(&s.soc_sc_next), "{u} {}", s.soc_sc_next);
                if s.done {
                    break;
                }
            }
        }
    }

    #[test]
    fn reward_is_minus_scaled_cost_plus_terminal_term() {
        let scen = sedan();
        let mut env = Env::new(&scen, Env::training_normalisation(&scen)).unwrap();
        let cfg = RewardConfig::default();
        env.reset(0.75);
        let s = env.step(0.0);
        assert!(!s.done);
        assert_eq!(env.reward(&s, &cfg), -s.cost_cny / env.cost_scale_cny(&cfg));
        let mut last = s;
        while !last.done {
            last = env.step(1.0e9);
        }
        let off = last.soc_sc_next - 0.75;
        assert!(off < 0.0, "full discharge ends below the target");
        assert!(env.terminal_correction_cny(last.soc_sc_next) > 0.0);
        assert!(env.reward(&last, &cfg) < -last.cost_cny / env.cost_scale_cny(&cfg));
        assert!(!env.success());
    }

    #[test]
    fn normalisation_is_mean_and_std_of_the_demand() {
        let scen = sedan();
        let n = Env::training_normalisation(&scen);
        let p = scen.demand.p_d_w();
        let mean = p.iter().sum::<f64>() / p.len() as f64;
        assert!((f64::from(n.p_d_mean_w) - mean).abs() <= 1e-3 * mean.abs().max(1.0));
        assert!(n.p_d_std_w > 0.0);
    }
}
