"""Sweep the SC pack size of the Sedan on CLTC-P with the DP and plot what it buys (PNG).

For each series count Ns (one string, Np = 1) the DP optimum is solved and re-simulated by the
library (`hess.dp`, the `hess dp` command); this script only loops, collects `.summary` and
plots. A second panel overlays the DP's SoC_sc trace of three sizes (`.trace`, numpy arrays).

    python examples/python/sweep_sc_size.py --out sc_sweep.png [--vehicle sedan] [--ns 40:200:20]
"""

import argparse

import matplotlib

matplotlib.use("Agg")  # files only, no display needed
import matplotlib.pyplot as plt  # noqa: E402

import hess  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicle", default="sedan")
    ap.add_argument("--cycle", default=None, help="built-in cycle or CSV (default: the vehicle's)")
    ap.add_argument("--ns", default="40:200:20", help="START:STOP:STEP of the series count")
    ap.add_argument("--era", default=None)
    ap.add_argument("--out", default="sc_sweep.png")
    ap.add_argument("--csv", default=None, help="also write the table (needs pandas)")
    a = ap.parse_args()

    vehicle = hess.Vehicle.preset(a.vehicle)
    cycle = hess.Cycle.load(a.cycle or vehicle.default_cycle)
    start, stop, step = (int(x) for x in a.ns.split(":"))
    rows, traces = [], {}
    for ns in range(start, stop + 1, step):
        sc = f"{ns}s1p"
        try:
            r = hess.dp(vehicle, cycle, sc=sc, era=a.era)
        except hess.InfeasibleError as e:  # too small a pack to reach the terminal SoC
            print(f"{sc}: infeasible ({e})")
            continue
        s = r.summary
        rows.append({"ns": ns, "sc": sc, **{k: s[k] for k in (
            "capacity_loss_reduction_pct", "cost_reduction_pct", "cost_per_100km",
            "capacity_loss_pct", "dp_feasible")}})
        traces[ns] = r.trace["soc_sc"]
        print(f"{sc}: capacity loss −{s['capacity_loss_reduction_pct']:.2f} %, "
              f"cost {s['cost_per_100km']:.3f} CNY/100 km")
    if not rows:
        raise SystemExit("no feasible pack in the range")

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    ns = [r["ns"] for r in rows]
    ax1.plot(ns, [r["capacity_loss_reduction_pct"] for r in rows], "o-", label="capacity loss")
    ax1.plot(ns, [r["cost_reduction_pct"] for r in rows], "s-", label="operation cost")
    ax1.set_xlabel("SC cells in series (Np = 1)")
    ax1.set_ylabel("reduction vs battery-only [%]")
    ax1.set_title(f"{vehicle.name} on {cycle.name}: DP optimum per pack")
    ax1.legend()
    ax1.grid(alpha=0.3)
    picks = sorted(traces)[:: max(1, len(traces) // 3)][:3]
    for n in picks:
        ax2.plot(traces[n], label=f"{n}s1p")
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("SoC_sc")
    ax2.set_title("DP SoC_sc trajectories")
    ax2.legend()
    fig.tight_layout()
    fig.savefig(a.out, dpi=120)
    print(f"wrote {a.out}")
    if a.csv:
        import pandas as pd

        pd.DataFrame(rows).to_csv(a.csv, index=False)
        print(f"wrote {a.csv}")


if __name__ == "__main__":
    main()
