//! The one plant step (MODEL.md §4–§8): every strategy, the DP and SIL step this code (and the
//! trainer's environment will, once the trainer exists).

pub mod aging;
pub mod battery;
pub mod cost;
pub mod dcdc;
pub mod supercap;

use crate::config::{Era, Preset};
use crate::plant::aging::AgingModel;
use crate::plant::battery::{BatteryPack, WindowLimit};
use crate::plant::cost::CostModel;
use crate::plant::dcdc::Dcdc;
use crate::plant::supercap::{ScConfig, ScLimit, ScPack};
use serde::Serialize;

/// Battery, optional SC pack, converter, aging and prices of one vehicle in one era.
#[derive(Debug, Clone)]
pub struct Plant {
    pub battery: BatteryPack,
    pub sc: Option<ScPack>,
    pub dcdc: Dcdc,
    pub aging: AgingModel,
    pub cost: CostModel,
    pub ts_s: f64,
    pub era: Era,
}

/// The plant's dynamic state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlantState {
    pub soc_bat: f64,
    pub soc_sc: f64,
    /// Accumulated capacity loss (fraction).
    pub q_loss: f64,
}

/// Why a step cannot be taken as commanded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Infeasible {
    /// An SC limit of MODEL.md §5 (or a non-zero command without an SC pack).
    Sc(ScLimit),
    /// The battery cannot supply P_bat at any current (MODEL.md §4).
    BatteryLimit,
    /// The step would take SoC_bat outside its window (MODEL.md §4).
    BatteryWindow,
}

/// Whether a step met the battery's SoC window (MODEL.md §4).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub enum BatteryWindow {
    #[default]
    Inside,
    /// SoC_bat reached soc_min: the battery gave what it had left.
    Empty,
    /// SoC_bat reached soc_max: the battery took what it had room for.
    Full,
}

/// Everything one step produces.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct StepOutcome {
    pub p_d_w: f64,
    pub u_w: f64,
    pub p_sc_w: f64,
    pub i_sc_a: f64,
    pub p_bat_w: f64,
    pub i_bat_a: f64,
    pub p_bat_int_w: f64,
    pub voc_v: f64,
    pub v_cell_terminal_v: f64,
    pub soc_bat_next: f64,
    pub soc_sc_next: f64,
    pub dq_loss: f64,
    pub cost_deg_cny: f64,
    pub cost_ele_cny: f64,
    pub loss_bat_w: f64,
    pub loss_sc_w: f64,
    pub loss_dcdc_w: f64,
    /// Power the battery could not give (battery beyond its pack limit) \[W\].
    pub shortfall_w: f64,
    /// Power the battery could not give (> 0, empty) or take (< 0, full) because SoC_bat would
    /// have left its window (MODEL.md §4, §6) \[W\]: not delivered, not costed.
    pub window_w: f64,
    pub window: BatteryWindow,
}

impl StepOutcome {
    /// Stage cost J_k = C_deg + C_ele (MODEL.md §8).
    pub fn cost_cny(&self) -> f64 {
        self.cost_deg_cny + self.cost_ele_cny
    }

    /// The demand actually met, P_d − shortfall − window part (MODEL.md §6) \[W\].
    pub fn delivered_w(&self) -> f64 {
        self.p_d_w - self.shortfall_w - self.window_w
    }
}

impl Plant {
    /// The plant of `preset` in `era`, with an SC pack of `sc` cells or battery-only.
    pub fn new(preset: &Preset, sc: Option<ScConfig>, era: &Era) -> Plant {
        let battery = BatteryPack::from_preset(preset, era);
        let cost = CostModel::new(
            battery.q_ah,
            battery.v_nom_pack,
            era.battery_cny_kwh,
            preset.prices.electricity_cny_kwh,
            preset.aging.eol_loss,
        );
        Plant {
            sc: sc.map(|c| ScPack::new(&preset.sc_cell, c)),
            dcdc: Dcdc {
                efficiency: preset.dcdc.efficiency,
                rating_w: preset.dcdc.rating_w,
            },
            aging: AgingModel::new(&preset.aging, preset.constants.gas_constant),
            cost,
            ts_s: preset.constants.ts_s,
            era: era.clone(),
            battery,
        }
    }

    /// Mass the SC pack adds to the vehicle (0 battery-only).
    pub fn added_mass_kg(&self) -> f64 {
        self.sc.as_ref().map_or(0.0, |s| s.mass_kg)
    }

    pub fn initial_state(&self, soc_sc0: f64) -> PlantState {
        PlantState {
            soc_bat: self.battery.soc0,
            soc_sc: soc_sc0,
            q_loss: self.aging.p.q_loss0,
        }
    }

    /// The SC side of a step: next SoC, current and terminal power for command `u_w` (MODEL.md §5).
    pub fn sc_side(&self, soc_sc: f64, u_w: f64) -> Result<(f64, f64, f64), Infeasible> {
        match &self.sc {
            None if u_w == 0.0 => Ok((soc_sc, 0.0, 0.0)),
            None => Err(Infeasible::Sc(ScLimit::Rating)),
            Some(sc) => {
                let next = sc
                    .check(soc_sc, u_w, self.dcdc.rating_w, self.ts_s)
                    .map_err(Infeasible::Sc)?;
                let i = sc.current_a(soc_sc, u_w);
                Ok((next, i, sc.terminal_power_w(i, u_w)))
            }
        }
    }

    /// One step at battery open-circuit voltage `voc_v` (MODEL.md §4–§8). The DP calls this with the
    /// V_oc(k) of the battery-only run; [`Plant::step`] with V_oc of the current SoC_bat.
    pub fn step_at(
        &self,
        voc_v: f64,
        state: &PlantState,
        u_w: f64,
        p_d_w: f64,
    ) -> Result<StepOutcome, Infeasible> {
        let (soc_sc_next, i_sc, p_sc) = self.sc_side(state.soc_sc, u_w)?;
        let p_bat = self.dcdc.battery_power_w(p_d_w, p_sc);
        let i_bat = self
            .battery
            .current_a(voc_v, p_bat)
            .ok_or(Infeasible::BatteryLimit)?;
        Ok(self.finish(
            voc_v,
            state,
            u_w,
            p_d_w,
            (soc_sc_next, i_sc, p_sc),
            p_bat,
            i_bat,
            0.0,
        ))
    }

    /// One step from `state` (V_oc from SoC_bat), infeasible also where SoC_bat would leave
    /// its window (MODEL.md §4). ([`Plant::step_at`] does not check the window: the DP calls it
    /// at a fixed SoC_bat, see `dp` for how the window enters there.)
    pub fn step(
        &self,
        state: &PlantState,
        u_w: f64,
        p_d_w: f64,
    ) -> Result<StepOutcome, Infeasible> {
        let o = self.step_at(self.battery.ocv_v(state.soc_bat), state, u_w, p_d_w)?;
        match self
            .battery
            .window_limit(state.soc_bat, o.i_bat_a, self.ts_s)
        {
            WindowLimit::Inside => Ok(o),
            _ => Err(Infeasible::BatteryWindow),
        }
    }

    /// The simulator's step: the command is first projected into the SC's feasible range (the
    /// returned limit says which bound was active), and a battery beyond its pack limit gives its
    /// maximum power V_oc²/(4R) with the rest recorded as shortfall (MODEL.md §6). Likewise a
    /// battery that would leave its SoC window (MODEL.md §4) runs at the current that ends the
    /// step exactly at the edge: empty, it gives only the charge it has left (nothing once at
    /// soc_min); full, it takes only what it has room for. The power it could not give or take
    /// is recorded as `window_w` (not delivered, not costed; a full battery's surplus regeneration
    /// goes to the friction brakes) and the run is flagged.
    #[inline(always)]
    pub fn step_saturating(
        &self,
        state: &PlantState,
        u_w: f64,
        p_d_w: f64,
    ) -> (StepOutcome, Option<ScLimit>) {
        let (u, limit) = self.project_command(state.soc_sc, u_w);
        let voc = self.battery.ocv_v(state.soc_bat);
        // project_command guarantees the SC side is feasible; fall back to u = 0 defensively.
        let (u, sc_side) = match self.sc_side(state.soc_sc, u) {
            Ok(s) => (u, s),
            Err(_) => (0.0, (state.soc_sc, 0.0, 0.0)),
        };
        let p_bat_wanted = self.dcdc.battery_power_w(p_d_w, sc_side.2);
        let (p_bat, i_bat, shortfall) = self.battery_saturated(voc, p_bat_wanted);
        let b = &self.battery;
        let (i_bat, window, edge) = match b.window_limit(state.soc_bat, i_bat, self.ts_s) {
            WindowLimit::Inside => (i_bat, BatteryWindow::Inside, 0.0),
            WindowLimit::Empty(i) => (i, BatteryWindow::Empty, b.soc_min),
            WindowLimit::Full(i) => (i, BatteryWindow::Full, b.soc_max),
        };
        let p_window = if window == BatteryWindow::Inside {
            p_bat
        } else {
            b.terminal_power_w(voc, i_bat)
        };
        let mut o = self.finish(voc, state, u, p_d_w, sc_side, p_window, i_bat, shortfall);
        if window != BatteryWindow::Inside {
            (o.window, o.window_w) = (window, p_bat - p_window);
            // exactly at the edge (the current's rounding may miss it by an ulp)
            o.soc_bat_next = edge;
        }
        (o, limit)
    }

    /// The battery side of a step asked for `p_bat_wanted` at V_oc = `voc_v` (MODEL.md §4, §6):
    /// (P_bat, I_bat, shortfall). Within the pack limit it is the power asked with no shortfall;
    /// beyond it the battery gives its maximum V_oc²/(4R) and the rest is the shortfall, the part
    /// of the bus demand neither source delivers. The simulator's step and the DP's shortfall
    /// mode ([`Plant::step_at_saturating`]) share it, so both call the same power unserved.
    #[inline(always)]
    fn battery_saturated(&self, voc_v: f64, p_bat_wanted: f64) -> (f64, f64, f64) {
        match self.battery.current_a(voc_v, p_bat_wanted) {
            Some(i) => (p_bat_wanted, i, 0.0),
            None => {
                let p_max = self.battery.max_power_w(voc_v);
                let i = self
                    .battery
                    .current_a(voc_v, p_max)
                    .unwrap_or(voc_v / (2.0 * self.battery.r_ohm));
                (p_max, i, p_bat_wanted - p_max)
            }
        }
    }

    /// [`Plant::step_at`] with the battery saturated at its pack limit instead of infeasible
    /// (MODEL.md §6, §10 shortfall mode): the SC limits of §5 stay hard (an infeasible command is
    /// an error, as in `step_at`), and where the battery cannot supply P_bat it gives
    /// V_oc²/(4R) and the rest is `shortfall_w`, not delivered and not in the stage cost. The
    /// DP's shortfall mode prices that shortfall; within the limit the outcome is `step_at`'s.
    pub fn step_at_saturating(
        &self,
        voc_v: f64,
        state: &PlantState,
        u_w: f64,
        p_d_w: f64,
    ) -> Result<StepOutcome, Infeasible> {
        let sc_side = self.sc_side(state.soc_sc, u_w)?;
        let p_bat_wanted = self.dcdc.battery_power_w(p_d_w, sc_side.2);
        let (p_bat, i_bat, shortfall) = self.battery_saturated(voc_v, p_bat_wanted);
        Ok(self.finish(voc_v, state, u_w, p_d_w, sc_side, p_bat, i_bat, shortfall))
    }

    /// Clamp a command into the SC's feasible interval (MODEL.md §5); `None` if it was inside,
    /// else the limit that bound it. A non-finite command becomes 0.
    pub fn project_command(&self, soc_sc: f64, u_w: f64) -> (f64, Option<ScLimit>) {
        let Some(sc) = &self.sc else {
            return (0.0, (u_w != 0.0).then_some(ScLimit::Rating));
        };
        if !u_w.is_finite() {
            return (0.0, Some(ScLimit::NonFinite));
        }
        let (lo, hi) = sc.u_range_w(soc_sc, self.dcdc.rating_w, self.ts_s);
        if lo > hi {
            return (0.0, Some(ScLimit::SocWindow));
        }
        if (lo..=hi).contains(&u_w) {
            return (u_w, None);
        }
        let bound = if u_w > hi { hi } else { lo };
        // u_range_w returns one of its operands exactly, so equality identifies the binding limit.
        let which = if bound.abs() == self.dcdc.rating_w {
            ScLimit::Rating
        } else if bound.abs() == sc.i_max_a * soc_sc * sc.v_max {
            ScLimit::Current
        } else {
            ScLimit::SocWindow
        };
        (bound, Some(which))
    }

    /// Battery internal power, losses, aging and cost of a step whose powers are settled.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn finish(
        &self,
        voc_v: f64,
        state: &PlantState,
        u_w: f64,
        p_d_w: f64,
        (soc_sc_next, i_sc, p_sc): (f64, f64, f64),
        p_bat: f64,
        i_bat: f64,
        shortfall_w: f64,
    ) -> StepOutcome {
        let b = &self.battery;
        let p_int = b.internal_power_w(p_bat, i_bat);
        let dq = self
            .aging
            .delta_q(i_bat, b.q_ah, b.np, self.ts_s, state.q_loss);
        StepOutcome {
            p_d_w,
            u_w,
            p_sc_w: p_sc,
            i_sc_a: i_sc,
            p_bat_w: p_bat,
            i_bat_a: i_bat,
            p_bat_int_w: p_int,
            voc_v,
            v_cell_terminal_v: b.cell_terminal_v(voc_v, i_bat),
            soc_bat_next: b.soc_next(state.soc_bat, i_bat, self.ts_s),
            soc_sc_next,
            dq_loss: dq,
            cost_deg_cny: self.cost.degradation_cny(dq),
            cost_ele_cny: self.cost.electricity_cny(p_int + u_w, self.ts_s),
            loss_bat_w: p_int - p_bat,
            loss_sc_w: u_w - p_sc,
            loss_dcdc_w: self.dcdc.loss_w(p_sc),
            shortfall_w,
            window_w: 0.0,
            window: BatteryWindow::Inside,
        }
    }

    /// The SC energy gained from SoC_sc `soc_from` to `soc_to` valued at the electricity price,
    /// price_ele·(E_sc(to) − E_sc(from)) \[CNY\] (MODEL.md §10; 0 without an SC pack): what a run
    /// reports beside its cost, and the correction of a run that does not end where it started.
    pub fn sc_energy_change_cny(&self, soc_from: f64, soc_to: f64) -> f64 {
        self.sc.as_ref().map_or(0.0, |sc| {
            self.cost
                .electricity_cny(sc.energy_j(soc_to) - sc.energy_j(soc_from), 1.0)
        })
    }

    /// The state after `out`.
    pub fn advance(&self, state: &PlantState, out: &StepOutcome) -> PlantState {
        PlantState {
            soc_bat: out.soc_bat_next,
            soc_sc: out.soc_sc_next,
            q_loss: state.q_loss + out.dq_loss,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sedan(sc: Option<&str>) -> Plant {
        let p = Preset::load("sedan").unwrap();
        Plant::new(&p, sc.map(|s| s.parse().unwrap()), p.default_era())
    }

    /// MODEL.md §4, §6: an empty battery gives only the charge it has left, the rest is recorded
    /// (not delivered, not costed), SoC_bat ends exactly at soc_min, and the energy balance holds
    /// for what was delivered.
    #[test]
    fn empty_battery_gives_what_it_has_left() {
        let plant = sedan(None);
        let b = &plant.battery;
        let p_d = 0.5 * b.max_power_w(b.ocv_v(0.0));
        let i_full = b.current_a(b.ocv_v(0.0), p_d).unwrap();
        let soc = 0.5 * i_full / (3600.0 * b.q_ah);
        let state = PlantState {
            soc_bat: soc,
            soc_sc: 0.0,
            q_loss: 0.0,
        };
        let (o, _) = plant.step_saturating(&state, 0.0, p_d);
        assert_eq!(o.window, BatteryWindow::Empty);
        assert_eq!(o.soc_bat_next, b.soc_min);
        assert_eq!(o.shortfall_w, 0.0);
        assert!(
            o.window_w > 0.3 * p_d && o.window_w < 0.7 * p_d,
            "{}",
            o.window_w
        );
        assert!((o.p_bat_w + o.window_w - p_d).abs() <= 1e-9 * p_d);
        let balance = o.p_bat_int_w + o.u_w - (o.delivered_w() + o.loss_bat_w);
        assert!(balance.abs() <= 1e-9 * p_d, "{balance}");
        assert_eq!(
            plant.step(&state, 0.0, p_d).unwrap_err(),
            Infeasible::BatteryWindow
        );
        // at soc_min nothing more, however little is asked
        let empty = PlantState {
            soc_bat: b.soc_min,
            ..state
        };
        let (o, _) = plant.step_saturating(&empty, 0.0, 10.0);
        assert_eq!(
            (o.window, o.i_bat_a, o.p_bat_w),
            (BatteryWindow::Empty, 0.0, 0.0)
        );
        assert_eq!(
            (o.window_w, o.delivered_w(), o.cost_cny()),
            (10.0, 0.0, 0.0)
        );
        // regeneration still charges it
        let (o, _) = plant.step_saturating(&empty, 0.0, -10e3);
        assert_eq!(o.window, BatteryWindow::Inside);
        assert!(o.soc_bat_next > b.soc_min);
    }

    /// A full battery takes only what it has room for; the surplus regeneration is recorded.
    #[test]
    fn full_battery_takes_what_it_has_room_for() {
        let plant = sedan(Some("109s1p"));
        let b = &plant.battery;
        let p_d = -40e3;
        let state = PlantState {
            soc_bat: b.soc_max,
            soc_sc: 0.75,
            q_loss: 0.0,
        };
        let (o, _) = plant.step_saturating(&state, 0.0, p_d);
        assert_eq!(
            (o.window, o.i_bat_a, o.p_bat_w),
            (BatteryWindow::Full, 0.0, 0.0)
        );
        assert_eq!((o.window_w, o.soc_bat_next), (p_d, b.soc_max));
        // the SC still takes its share: the battery's window limits the battery only
        let (o, _) = plant.step_saturating(&state, -20e3, p_d);
        assert_eq!(o.window, BatteryWindow::Full);
        assert!(o.soc_sc_next > 0.75);
        assert!((o.delivered_w() - (p_d - o.window_w)).abs() < 1e-9);
        // and discharging is free
        let (o, _) = plant.step_saturating(&state, 0.0, 10e3);
        assert_eq!(o.window, BatteryWindow::Inside);
    }

    /// The DP's shortfall step (MODEL.md §10): within the pack limit it is `step_at` to the bit;
    /// beyond it the battery gives V_oc²/(4R), the rest is the shortfall the simulator's step
    /// records for the same command, and an SC limit stays an error.
    #[test]
    fn saturating_step_at_is_step_at_within_the_limit_and_the_simulators_beyond() {
        let plant = sedan(Some("109s1p"));
        let state = plant.initial_state(0.75);
        let voc = plant.battery.ocv_v(state.soc_bat);
        let p_max = plant.battery.max_power_w(voc);
        for (u, p_d) in [(5e3, 20e3), (-20e3, -30e3), (0.0, 0.0), (40e3, p_max)] {
            let a = plant.step_at(voc, &state, u, p_d).unwrap();
            let b = plant.step_at_saturating(voc, &state, u, p_d).unwrap();
            assert_eq!(format!("{a:?}"), format!("{b:?}"));
        }
        let p_d = p_max + 60e3;
        let u = 30e3;
        assert_eq!(
            plant.step_at(voc, &state, u, p_d).unwrap_err(),
            Infeasible::BatteryLimit
        );
        let o = plant.step_at_saturating(voc, &state, u, p_d).unwrap();
        let (sim, limit) = plant.step_saturating(&state, u, p_d);
        assert_eq!(limit, None);
        assert_eq!(o.p_bat_w, p_max);
        assert_eq!(o.shortfall_w, sim.shortfall_w);
        assert_eq!(o.cost_cny(), sim.cost_cny());
        let bus = plant.dcdc.bus_power_w(o.p_sc_w);
        assert!((o.shortfall_w - (p_d - bus - p_max)).abs() <= 1e-9 * p_d);
        assert_eq!(
            plant
                .step_at_saturating(voc, &state, 2.0 * plant.dcdc.rating_w, p_d)
                .unwrap_err(),
            Infeasible::Sc(ScLimit::Rating)
        );
    }

    /// Inside the window the step is what it always was (the paper scenarios never reach an
    /// edge, and their numbers must not move).
    #[test]
    fn inside_the_window_nothing_changes() {
        let plant = sedan(Some("109s1p"));
        let state = plant.initial_state(0.75);
        let (o, _) = plant.step_saturating(&state, 5e3, 20e3);
        let strict = plant.step(&state, 5e3, 20e3).unwrap();
        assert_eq!(o.window, BatteryWindow::Inside);
        assert_eq!(o.window_w, 0.0);
        assert_eq!(o.soc_bat_next, strict.soc_bat_next);
        assert_eq!(o.cost_cny(), strict.cost_cny());
    }
}
