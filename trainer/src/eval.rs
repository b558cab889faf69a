//! Closed-loop episodes of a deterministic actor through the training environment — the
//! controller's own f32 forward pass, limiter and the plant, i.e. the policy's SIL run — and the
//! score checkpoint selection ranks them by: the episode cost corrected for the SC energy the
//! episode did not return (MODEL.md §10, [`Env::terminal_correction_cny`]).

use controller::{Actor as CtrlActor, QuantActor};
use hess::sim::env::{Env, State};
use serde::{Deserialize, Serialize};

/// What one closed-loop episode gave.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct Episode {
    pub soc_sc0: f64,
    /// Σ J_k \[CNY\].
    pub cost_cny: f64,
    pub final_soc_sc: f64,
    /// `cost_cny` + the value of the SC energy missing at the end relative to the target
    /// (negative when it ended above) \[CNY\].
    pub corrected_cost_cny: f64,
    /// |SoC_sc,T − 0.75| ≤ 0.001.
    pub success: bool,
    /// Steps where the controller's limiter changed the actor's command.
    pub limited_steps: usize,
}

/// One visited state of an episode: the step, SoC_sc (the DP's state) and the policy state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Visit {
    pub k: usize,
    pub soc_sc: f64,
    pub s: State,
}

/// Run `net` (controller f32 path, action scale = the env's rating) from `soc_sc0`; optionally
/// record every visited state.
pub fn episode(
    env: &mut Env<'_>,
    net: &CtrlActor,
    soc_sc0: f64,
    visits: Option<&mut Vec<Visit>>,
) -> Episode {
    closed_loop(env, soc_sc0, visits, |s, scale| net.forward(s, scale))
}

/// Run the integer actor `q` from `soc_sc0`.
pub fn int_episode(env: &mut Env<'_>, q: &QuantActor, soc_sc0: f64) -> Episode {
    closed_loop(env, soc_sc0, None, |s, scale| q.forward(s, scale))
}

/// `net` on both arithmetic paths from `soc_sc0`: its f32 episode, then the episode of its
/// quantised (integer) form.
pub fn both_paths(env: &mut Env<'_>, net: &CtrlActor, soc_sc0: f64) -> anyhow::Result<Selection> {
    let f32 = episode(env, net, soc_sc0, None);
    let mut q = Box::new(QuantActor::ZERO);
    q.quantise_from(net)
        .map_err(|e| anyhow::anyhow!("cannot quantise the actor: {e}"))?;
    Ok(Selection {
        f32,
        int: int_episode(env, &q, soc_sc0),
    })
}

/// One closed-loop episode of the command `forward(state, scale)` from `soc_sc0`.
fn closed_loop(
    env: &mut Env<'_>,
    soc_sc0: f64,
    visits: Option<&mut Vec<Visit>>,
    forward: impl Fn(&State, f32) -> f32,
) -> Episode {
    let mut rec = visits;
    let scale = env.rating_w() as f32;
    let limited = env.fly(soc_sc0, |k, soc_sc, s| {
        if let Some(v) = rec.as_deref_mut() {
            v.push(Visit { k, soc_sc, s: *s });
        }
        forward(s, scale)
    });
    summary(env, limited)
}

/// The episode summary once `env` is at its end; the cost corrected to the episode's own start
/// (= the target for the 0.75 episodes that matter).
pub fn summary(env: &Env<'_>, limited_steps: usize) -> Episode {
    Episode {
        soc_sc0: env.soc_sc0(),
        cost_cny: env.episode_cost_cny(),
        final_soc_sc: env.soc_sc(),
        corrected_cost_cny: env.corrected_cost_cny(),
        success: env.success(),
        limited_steps,
    }
}

/// What checkpoint selection ranks: the same actor's episodes on both arithmetic paths the
/// MCU can fly (the controller's f32 forward and its integer forward).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Selection {
    pub f32: Episode,
    pub int: Episode,
}

impl Selection {
    /// The worse of the two corrected costs \[CNY\].
    pub fn worst_corrected_cny(&self) -> f64 {
        self.f32.corrected_cost_cny.max(self.int.corrected_cost_cny)
    }
}

/// Checkpoint selection: is `a` better than `b`? An actor meeting the success criterion on the
/// f32 path (the paper's criterion, on the float policy) beats one that does not; among equals,
/// the lower of the two paths' worse corrected cost wins, so an actor that is good in f32 but
/// poor in integer arithmetic is passed over. Requiring success on the integer path as well
/// was tried and dropped: on the Bus it left only actors 0.70 % (f32) / 0.81 % (int) above the
/// DP, against 0.45 % / 0.56 % for the best f32-successful one (`*.log.csv`, columns
/// `success_int`, `gap_int_pct`).
pub fn better(a: &Selection, b: &Selection) -> bool {
    match (a.f32.success, b.f32.success) {
        (true, false) => true,
        (false, true) => false,
        _ => a.worst_corrected_cny() < b.worst_corrected_cny(),
    }
}

/// (corrected cost − reference) / reference \[%\].
pub fn gap_pct(corrected_cost_cny: f64, reference_cny: f64) -> f64 {
    100.0 * (corrected_cost_cny - reference_cny) / reference_cny
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ep(success: bool, c: f64) -> Episode {
        Episode {
            soc_sc0: 0.75,
            cost_cny: c,
            final_soc_sc: 0.75,
            corrected_cost_cny: c,
            success,
            limited_steps: 0,
        }
    }

    fn sel(f: Episode, i: Episode) -> Selection {
        Selection { f32: f, int: i }
    }

    #[test]
    fn f32_success_first_then_the_worse_path_cost() {
        let ok = |c, ci| sel(ep(true, c), ep(false, ci));
        let miss = |c, ci| sel(ep(false, c), ep(true, ci));
        assert!(better(&ok(2.0, 2.0), &miss(1.0, 1.0)));
        assert!(!better(&miss(1.0, 1.0), &ok(2.0, 2.0)));
        assert!(better(&ok(1.0, 1.0), &ok(2.0, 2.0)));
        assert!(!better(&ok(2.0, 2.0), &ok(2.0, 2.0)));
        // Among equals the worse path decides: 1.0 / 3.0 loses to 2.0 / 2.0 ...
        assert!(better(&ok(2.0, 2.0), &ok(1.0, 3.0)));
        // ... and success on the integer path is not a criterion of its own.
        assert!(better(&ok(1.0, 1.0), &sel(ep(true, 1.5), ep(true, 1.5))));
        assert_eq!(gap_pct(101.0, 100.0), 1.0);
    }
}
