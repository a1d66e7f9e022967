"""GA and IPSO (one island each, five seeds, without the final polish: the algorithms
alone) against BCD on the paper's scenario at 40 dBW."""
import statistics, skyisles

scenario = skyisles.Scenario.preset("seed")
for name in ("ga", "ipso"):
    runs = [skyisles.optimize(scenario, islands=f"{name}:1", seed=s, polish=False) for s in range(5)]
    mbit = [r.delivered_mbit for r in runs]
    print(f"{name:5} {statistics.mean(mbit):7.3f} Mbit (min {min(mbit):.3f}, max {max(mbit):.3f}), {statistics.mean(r.wall_time_s for r in runs):.2f} s")
b = skyisles.bcd(scenario)
print(f"bcd   {b.delivered_mbit:7.3f} Mbit, {b.wall_time_s:.2f} s")
