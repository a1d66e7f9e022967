"""Fig. 5 of the paper from the API: the best trajectory and time split δ per slot at
P_WPT = 30 and 40 dBW (islands GA + IPSO, then the final polish). Writes fig5.png."""
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import skyisles

out = sys.argv[1] if len(sys.argv) > 1 else "fig5.png"
base = skyisles.Scenario.preset("seed")
geometry = base.to_dict()["geometry"]
fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 7), constrained_layout=True)
for power, style in (("30 dBW", "o-"), ("40 dBW", "s-")):
    result = skyisles.optimize(base.with_(power__p_wpt_w=power), islands="ga:1,ipso:1", seed=1)
    label = f"$P_{{\\mathrm{{WPT}}}}$ = {power}: {result.delivered_mbit:.2f} Mbit"
    (line,) = top.plot(result.waypoints[:, 0], result.waypoints[:, 1], style, ms=3, label=label)
    # The direction of flight: an arrow along every eighth step.
    w = result.waypoints
    for j in range(4, len(w) - 1, 8):
        top.annotate("", xy=w[j + 1], xytext=w[j], arrowprops=dict(arrowstyle="-|>", color=line.get_color(), lw=1.2))
    bottom.step(np.arange(1, len(result.delta) + 1), result.delta, where="mid", label=label)
    print(label, "feasible" if result.feasible else "infeasible")
for node, marker in (("gbs", "^"), ("user", "v")):
    x, y, _ = geometry[node]
    top.plot(x, y, marker, color="k", ms=9)
    top.annotate(node.upper(), (x, y), textcoords="offset points", xytext=(6, 4))
for end, marker in (("start", "o"), ("end", "X")):
    x, y = geometry[end][:2]
    top.plot(x, y, marker, color="0.3", ms=8, mfc="none" if end == "start" else "0.3")
    top.annotate(end, (x, y), textcoords="offset points", xytext=(6, -14) if end == "start" else (-26, -14))
top.set(xlabel="x [m]", ylabel="y [m]", title="UAV trajectory", xlim=(geometry["area_x"][0] - 0.5, geometry["area_x"][1] + 0.5), ylim=(-0.5, geometry["area_y"][1] + 0.5))
top.legend(loc="upper center")
bottom.set(xlabel="slot $n$", ylabel=r"$\delta_n$", title="Time split per slot", ylim=(-0.05, 1.05))
bottom.legend(loc="center right")
fig.savefig(out, dpi=120)
print("wrote", out)
