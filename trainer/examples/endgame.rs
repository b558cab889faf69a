use hess::sim::env::Env;
fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let blob = hess::io::weights::read_blob(std::path::Path::new(&args[1]))?;
    let inputs = hess::sim::scenario::ScenarioSpec {
        vehicle: "sedan",
        cycle: Some("cltc_p"),
        sc: Some("109s1p"),
        ..Default::default()
    }
    .load()?;
    let setup = hess::dp::DpSetup::from_scenario(inputs.scenario()?);
    let ex = hess::ems::expert::DpExpert::new(&setup)?;
    let mut env = Env::new(&setup.scenario, blob.meta.norm)?;
    let mut env2 = Env::new(&setup.scenario, blob.meta.norm)?;
    let n = env.n_steps();
    let mut s = env.reset(0.75);
    env2.reset(0.75);
    let r = env.rating_w();
    let from: usize = args.get(2).and_then(|x| x.parse().ok()).unwrap_or(n - 80);
    loop {
        let k = env.k();
        let x = env.soc_sc();
        let ua = blob.net.forward(&s, blob.meta.action_scale_w);
        let lab = ex.label_w(k, x);
        let x2 = env2.soc_sc();
        let u2 = ex.label_w(k, x2).unwrap_or(0.0);
        if k >= from {
            println!("k {k:4} Pd {:8.0} tau {:.4} socbat {:.5} | actor soc {:.4} u {:7.0} label {:7.0} | dp soc {:.4} u {:7.0}", setup.scenario.demand.steps[k].p_d_w, s[3], s[1], x, ua, lab.unwrap_or(f64::NAN), x2, u2);
        }
        env2.step(u2 as f32);
        let st = env.step(ua);
        s = st.next_state;
        if st.done {
            break;
        }
    }
    println!(
        "final actor {:.5} dp {:.5} rating {r}",
        env.soc_sc(),
        env2.soc_sc()
    );
    Ok(())
}
