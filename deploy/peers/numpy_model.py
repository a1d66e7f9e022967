#!/usr/bin/env python3
"""skyisles' model in numpy: the fitness of one genome, as a pygmo user would write it.

Written from docs/model.md (§3–§5, §8): a genome of 3N − 2
genes in [0, 1] (M36)–(M37) is decoded into the N + 1 waypoints and the N ratios δ,
every per-slot quantity of §4 (M5)–(M26) is computed for all slots at once (numpy
arrays over the slots, no Python loop over slots), and the slacks (M28)–(M32), the
feasibility (M34) and the violation (M35) follow. No speed repair (§8.3): pygmo has
none.

The scenario is the `seed` preset as `skyisles scenario show` prints it (TOML), with
`--set KEY=VALUE` overrides read the way skyisles reads them (VALUE is TOML, or else a
string; powers accept units, §6.4); `skyisles scenario check` validates the result.

Modes:

    numpy_model.py --check COUNT [--set KEY=VALUE …]
        COUNT random genomes (four families in turn: uniform; around the straight path
        of `skyisles evaluate --genome-info` with σ = 0.1 and σ = 0.02 per gene; around
        it with σ = 0.02 and random δ; with --around SOLUTION.json, COUNT/4 more
        within σ = 1e-3 and 1e-5 of that plan), each evaluated here and by the
        co-process `skyisles evaluate --genomes -` (pygmo_peers.CoProcess). Exit 1, printing the worst genome's
        numbers, unless the delivered Mbit agree to 1e-9 relative, the feasibility
        agrees, and the violations agree to 1e-9 (absolute + relative).
    numpy_model.py --bench COUNT [--set …]
        Time COUNT evaluations of the numpy fitness alone.
    numpy_model.py --genome FILE [--set …]
        Evaluate the genomes of FILE (one per line, whitespace-separated) and print
        `<Mbit> <violation> <feasible 0|1>` per line, like `skyisles evaluate --genomes`.
"""

import argparse
import math
import os
import subprocess
import sys
import time

import numpy as np

try:
    import tomllib  # Python 3.11+
except ModuleNotFoundError:  # pragma: no cover - older Pythons: pip install tomli
    import tomli as tomllib

# §2.2 constants.
SPEED_OF_LIGHT = 299_792_458.0
EULER_GAMMA = 0.5772156649
FEASIBILITY_TOLERANCE = 1e-9

SKYISLES_DEFAULT = "target/release/skyisles"


def fail(message):
    print(f"error: {message}", file=sys.stderr)
    sys.exit(2)


# ---------------------------------------------------------------------------------------
# Scenario: `skyisles scenario show` (TOML) plus --set overrides (§6.3, §6.4)
# ---------------------------------------------------------------------------------------

POWER_UNITS = {"": 1.0, "W": 1.0, "w": 1.0, "kW": 1e3, "mW": 1e-3, "uW": 1e-6, "µW": 1e-6, "nW": 1e-9,
               "pW": 1e-12}


def parse_power(text):
    """A power written with a unit (§6.4) in watts: "40 dBW", "16 dBm", "5 mW", "1e-6 W"."""
    t = text.strip()
    split = len(t)
    for i, ch in enumerate(t):
        if (ch.isalpha() and ch not in "eE") or ch == "µ":
            split = i
            break
    number, unit = t[:split].strip(), t[split:].strip()
    try:
        value = float(number)
    except ValueError:
        raise ValueError(f"`{text}` is not a power")
    if not math.isfinite(value):
        raise ValueError(f"`{text}` is not a finite power")
    if unit in ("dBW", "dB"):
        return 10.0 ** (value / 10.0)
    if unit == "dBm":
        return 10.0 ** (value / 10.0) * 1e-3
    if unit not in POWER_UNITS:
        raise ValueError(f"`{text}`: unknown power unit `{unit}`")
    return value * POWER_UNITS[unit]


def parse_set(assignment):
    """`section.key=VALUE` -> (section, key, value); VALUE is TOML, or else a string."""
    if "=" not in assignment:
        fail(f"--set {assignment!r}: expected KEY=VALUE")
    key, value = assignment.split("=", 1)
    key = key.strip()
    if key.count(".") != 1:
        fail(f"--set {assignment!r}: the key must be section.name")
    section, name = key.split(".")
    try:
        parsed = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip('"')
    return section, name, parsed


def load_scenario(skyisles, sets):
    """The seed preset (as `skyisles scenario show` prints it) with the --set overrides."""
    check = subprocess.run([skyisles, "scenario", "check"] + [a for s in sets for a in ("--set", s)],
                           capture_output=True, text=True)
    if check.returncode == 2:
        fail(f"skyisles scenario check rejected the scenario:\n{check.stderr.strip()}")
    shown = subprocess.run([skyisles, "scenario", "show"], capture_output=True, text=True, check=True).stdout
    scenario = tomllib.loads(shown)
    for s in sets:
        section, name, value = parse_set(s)
        if section not in scenario or name not in scenario[section]:
            fail(f"--set {s!r}: unknown key {section}.{name}")
        scenario[section][name] = value
    for section in ("channel", "power"):
        for name, value in scenario[section].items():
            if name.endswith("_w") and isinstance(value, str):
                scenario[section][name] = parse_power(value)
    return scenario


# ---------------------------------------------------------------------------------------
# J0 (§2.3): the trapezoidal rule on J0(x) = (1/2π) ∫_0^{2π} cos(x sin θ) dθ
# ---------------------------------------------------------------------------------------

_J0_RULES = {}


def _j0_rule(m):
    """Nodes and weights of the M-point periodic trapezoidal rule (M a multiple of 4),
    folded by the symmetry of |sin θ| onto θ_k = kπ/(2q), k = 0..q, q = M/4."""
    rule = _J0_RULES.get(m)
    if rule is None:
        q = m // 4
        k = np.arange(q + 1)
        nodes = np.sin(k * np.pi / (2 * q))
        weights = np.full(q + 1, 4.0 / m)
        weights[0] = weights[-1] = 2.0 / m
        rule = _J0_RULES[m] = (nodes, weights)
    return rule


def j0(x):
    """J0 of a 1-D array x ≥ 0.

    The M-point trapezoidal rule of the periodic integrand is J0(x) + 2 Σ_j J_{jM}(x),
    so its error is about 2|J_M(x)|: with M ≥ max(32, 1.5 x + 24) (a multiple of 4)
    that is below 1e-19 for every x, far under the rounding of the sum. (skyisles
    evaluates J0 differently, §4.10; the check mode compares the results.) One outer
    product and one matrix-vector product.
    """
    xmax = float(x.max()) if x.size else 0.0
    m = 4 * math.ceil(max(32.0, 1.5 * xmax + 24.0) / 4.0)
    nodes, weights = _j0_rule(m)
    return np.cos(np.multiply.outer(x, nodes)) @ weights


# ---------------------------------------------------------------------------------------
# The model
# ---------------------------------------------------------------------------------------

class NumpyModel:
    """The fitness of a genome (docs/model.md §8.2): delivered Mbit, violation, feasible."""

    def __init__(self, scenario):
        t, g, c, p, l, r = (scenario[k] for k in ("time", "geometry", "channel", "power", "link", "propulsion"))
        self.scenario = scenario
        self.slot_s = sigma = float(t["slot_s"])
        # (M1): round half away from zero (T / σ_t > 0).
        self.n = n = int(math.floor(float(t["flight_s"]) / sigma + 0.5))
        self.m = n - 1
        self.genome_len = 3 * n - 2
        self.altitude = h = float(g["altitude_m"])
        self.v_max = float(g["v_max_mps"])
        self.step_max = self.v_max * sigma
        gbs = [float(v) for v in g["gbs"]]
        user = [float(v) for v in g["user"]]
        self.start = [float(v) for v in g["start"]]
        self.end = [float(v) for v in g["end"]]
        self.area_lo = (float(g["area_x"][0]), float(g["area_y"][0]))
        self.area_w = (float(g["area_x"][1]) - self.area_lo[0], float(g["area_y"][1]) - self.area_lo[1])
        # Ground nodes, GBS first: horizontal positions (2 × 2 × 1) and (H − z)² (2 × 1).
        self._nodes_xy = np.array([gbs[:2], user[:2]])[:, :, None]
        self._nodes_dz2 = np.array([[(h - gbs[2]) ** 2], [(h - user[2]) ** 2]])
        self._area_lo = np.array(self.area_lo)[:, None]
        self._area_w = np.array(self.area_w)[:, None]

        omega0 = float(c["omega0"])
        self.half_alpha = 0.5 * float(c["alpha"])
        self.doppler = c["doppler"]
        if self.doppler not in ("j0-squared", "j0", "none"):
            fail(f"channel.doppler {self.doppler!r}")
        # (M8)-(M9): x_i = 2π f_0 T_b V_i / c.
        self.x_per_speed = 2.0 * math.pi * float(c["carrier_hz"]) * float(c["sampling_s"]) / SPEED_OF_LIGHT
        self.noise_u = float(c["noise_u_w"])
        self.noise_d = float(c["noise_d_w"])
        self.noise_n = float(c["noise_n_w"])
        p_s, p_u, p_b = float(p["p_s_w"]), float(p["p_u_w"]), float(p["p_b_w"])
        tau, eta, xi = float(l["cache_fraction"]), float(l["backscatter_coeff"]), float(l["demand_bits"])
        gain = math.exp(-EULER_GAMMA) * omega0
        p_u_bar = math.ceil(tau) * p_u  # (M15)
        # (M13), (M14) numerators without the distance and ζ factors.
        self.snr_u_coef = gain * p_s
        self.snr_d_back = gain * eta * omega0 * p_s
        self.snr_d_cache = gain * p_u_bar
        # (M16)-(M17): σ_t B log2(1 + SNR) = σ_t B / ln 2 · ln(1 + SNR).
        self.bits_coef = sigma * float(c["bandwidth_hz"]) / math.log(2.0)
        # (M18) without (1 − δ_i) and d_su^{−α}.
        self.harvest_coef = omega0 * float(p["harvest_efficiency"]) * sigma * float(p["p_wpt_w"])
        # (M19)-(M24).
        w, rho, radius, area = (float(r[k]) for k in ("weight_n", "air_density", "rotor_radius_m", "disc_area_m2"))
        omega, solidity, d0 = float(r["blade_angular_velocity"]), float(r["solidity"]), float(r["fuselage_drag_ratio"])
        k_ind, delta_p = float(r["induced_correction"]), float(r["profile_drag"])
        self.p0 = delta_p / 8.0 * rho * solidity * area * omega ** 3 * radius ** 3
        self.p1 = (1.0 + k_ind) * w ** 1.5 / math.sqrt(2.0 * rho * area)
        u_tip = omega * radius
        v0 = math.sqrt(w / (2.0 * rho * area))
        if r["lambda1"] == "zeng":
            self.lambda1 = 3.0 / u_tip ** 2
        elif r["lambda1"] == "seed":
            self.lambda1 = 3.0 * sigma / u_tip ** 2
        else:
            fail(f"propulsion.lambda1 {r['lambda1']!r}")
        self.inv_4v04 = 1.0 / (4.0 * v0 ** 4)
        self.inv_2v02 = 1.0 / (2.0 * v0 ** 2)
        self.parasite = 0.5 * d0 * rho * solidity * area
        self.fly_coef = float(r["energy_scale"]) * sigma
        # (M25) per unit δ.
        self.e_circuit = sigma * (p_b + p_u)
        # (M28)-(M31), (M34).
        self.relay_base = tau * xi
        self.demand = xi
        self.demand_scale = max(xi, 1.0)
        self.energy_form = l["energy"]
        if self.energy_form not in ("total", "causal"):
            fail(f"link.energy {self.energy_form!r}")

    def power_fly(self, v2, v):
        """(M19): P_fly(V) [W] from arrays V² and V; the bracket clamped at 0 (§4.8 note)."""
        induced = np.sqrt(np.maximum(np.sqrt(1.0 + v2 * v2 * self.inv_4v04) - v2 * self.inv_2v02, 0.0))
        return self.p0 * (1.0 + self.lambda1 * v2) + self.p1 * induced + self.parasite * v2 * v

    def waypoints(self, genome):
        """(M36)-(M37): the N + 1 waypoints as a 2 × (N + 1) array (rows x, y), endpoints
        included, and the N ratios δ."""
        m = self.m
        xy = np.empty((2, self.n + 1))
        xy[:, 0] = self.start
        xy[:, -1] = self.end
        xy[:, 1:-1] = self._area_lo + genome[:2 * m].reshape(2, m) * self._area_w
        return xy, genome[2 * m:]

    def fitness(self, genome):
        """(delivered Mbit, violation, feasible) of one genome (1-D, 3N − 2 genes in [0, 1]).

        Every per-slot quantity is an array over the N slots; the GBS and the user are
        handled together as the two rows of 2 × N arrays.
        """
        genome = np.asarray(genome, dtype=float)
        if not np.isfinite(genome).all():
            return float("nan"), float("inf"), False  # (M35): non-finite genome
        xy, delta = self.waypoints(genome)
        # (M5)-(M6): steps Δ_i and speeds V_i.
        d = np.diff(xy, axis=1)
        step2 = (d * d).sum(axis=0)
        step = np.sqrt(step2)
        speed = step / self.slot_s
        v2 = speed * speed
        # (M7): slot i starts at waypoint i (R13); squared distances to the GBS (row 0)
        # and the user (row 1); d^{−α} = (d²)^{−α/2}.
        rel = xy[None, :, :-1] - self._nodes_xy
        d2 = (rel * rel).sum(axis=1) + self._nodes_dz2
        gain_su, gain_du = d2 ** -self.half_alpha
        # (M8)-(M10): ζ_i.
        if self.doppler == "none":
            z2 = np.ones(self.n)
        else:
            j = j0(self.x_per_speed * speed)
            zeta = j * j if self.doppler == "j0-squared" else j
            z2 = zeta * zeta
        # (M11)-(M12): effective noises, decor = 1 − ζ².
        decor_n = (1.0 - z2) * self.noise_n
        # (M13)-(M14): the two SNRs as the rows of one array.
        snr = np.empty((2, self.n))
        snr[0] = self.snr_u_coef * z2 * gain_su / (self.noise_u + decor_n)
        snr[1] = (self.snr_d_back * z2 * gain_su + self.snr_d_cache) * z2 * gain_du \
            / (self.noise_d + decor_n + decor_n * decor_n)
        # (M16)-(M17): D_u^i, D_d^i = δ_i σ_t B log2(1 + SNR).
        bits = np.log1p(snr) * (self.bits_coef * delta)
        sum_u, sum_d = bits.sum(axis=1).tolist()
        # (M18): E_h^i; (M24)-(M26): E_con^i.
        e_harvest = (self.harvest_coef * (1.0 - delta)) * gain_su
        e_consumed = self.fly_coef * self.power_fly(v2, speed) + self.e_circuit * delta
        sum_con = float(e_consumed.sum())
        # (M28)-(M32): the slacks.
        relay = self.relay_base + sum_u - sum_d
        demand = sum_d - self.demand
        if self.energy_form == "total":
            energy = float(e_harvest.sum()) - sum_con
        else:
            energy = float(np.cumsum(e_harvest - e_consumed).min())
        speed_slack = self.step_max - float(step.max())
        # (M34)-(M35): feasibility within ε relative to each scale; the violation.
        feasible = True
        violation = 0.0
        for slack, scale in ((relay, self.demand_scale), (demand, self.demand_scale),
                             (energy, max(sum_con, sys.float_info.min)), (speed_slack, self.step_max)):
            if not slack >= -FEASIBILITY_TOLERANCE * scale:  # NaN: infeasible
                feasible = False
            shortfall = max(-slack / scale, 0.0) if slack == slack else math.inf
            violation += shortfall
        return sum_d * 1e-6, violation, feasible

    def paper_fitness(self, genome):
        """(M38), to minimize: −Mbit when feasible, −1 otherwise."""
        mbit, _, feasible = self.fitness(genome)
        return -mbit if feasible else -1.0


def model_for(skyisles, sets):
    return NumpyModel(load_scenario(skyisles, sets))


# ---------------------------------------------------------------------------------------
# Modes
# ---------------------------------------------------------------------------------------

def genome_info(skyisles, sets):
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import pygmo_peers
    return pygmo_peers.genome_info(skyisles, sets)


def draw_genomes(count, straight, seed, slots):
    """Four families in turn: uniform in [0, 1]; N(straight, 0.1²) and N(straight, 0.02²)
    per gene, clamped; and the waypoints of N(straight, 0.02²) with δ_i = c·U(0, 1), one
    c ~ U(0, 1) per genome (its energy slack crosses 0 at every P_WPT, so the feasibility
    test sees genomes on both sides)."""
    rng = np.random.default_rng(seed)
    dim = straight.size
    out = []
    for k in range(count):
        family = k % 4
        if family == 0:
            out.append(("uniform", rng.random(dim)))
        elif family in (1, 2):
            sd = 0.1 if family == 1 else 0.02
            out.append((f"straight ± {sd}", np.clip(straight + rng.normal(0.0, sd, dim), 0.0, 1.0)))
        else:
            g = np.clip(straight + rng.normal(0.0, 0.02, dim), 0.0, 1.0)
            g[dim - slots:] = rng.random() * rng.random(slots)
            out.append(("straight ± 0.02, δ = c·U(0,1)", g))
    return out


def draw_around(count, centre, seed):
    """N(centre, σ²) per gene, clamped, σ = 1e-3 and 1e-5 in turn: for a plan on the
    boundary of the feasible set (an optimizer's), genomes on both sides of it."""
    rng = np.random.default_rng(seed + 1)
    out = []
    for k in range(count):
        sd = 1e-3 if k % 2 == 0 else 1e-5
        out.append((f"around the plan ± {sd:g}", np.clip(centre + rng.normal(0.0, sd, centre.size), 0.0, 1.0)))
    return out


def encode_solution(model, path):
    """The genome (M36)-(M37) of a solution file {"waypoints": [[x, y], …], "delta": […]}."""
    import json
    with open(path) as f:
        sol = json.load(f)
    wp = np.array(sol["waypoints"], dtype=float)
    delta = np.array(sol["delta"], dtype=float)
    if wp.shape != (model.n + 1, 2) or delta.shape != (model.n,):
        fail(f"--around {path}: expected {model.n + 1} waypoints and {model.n} ratios")
    genes = []
    for k in range(2):
        w = model.area_w[k]
        genes.append(np.clip((wp[1:-1, k] - model.area_lo[k]) / w, 0.0, 1.0) if w > 0 else np.zeros(model.m))
    return np.concatenate(genes + [delta])


def check(skyisles, sets, count, seed, around=None):
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from pygmo_peers import CoProcess

    model = model_for(skyisles, sets)
    info = genome_info(skyisles, sets)
    if info["genome_len"] != model.genome_len or info["slots"] != model.n:
        print(f"FAIL: genome shape: skyisles N = {info['slots']}, {info['genome_len']} genes; "
              f"numpy N = {model.n}, {model.genome_len} genes")
        return 1
    straight = np.array(info["straight_genome"], dtype=float)
    genomes = draw_genomes(count, straight, seed, model.n)
    if around:
        genomes += draw_around(count // 4, encode_solution(model, around), seed)
        count = len(genomes)
    coprocess = CoProcess(skyisles, sets, "bits")
    worst = None  # (relative Mbit error, index)
    failures = []
    stats = {}
    try:
        for idx, (family, gnm) in enumerate(genomes):
            mine = model.fitness(gnm)
            ref = coprocess.evaluate(gnm)
            rel = abs(mine[0] - ref[0]) / max(abs(ref[0]), sys.float_info.min) if mine[0] != ref[0] else 0.0
            dv = abs(mine[1] - ref[1]) if mine[1] != ref[1] else 0.0
            s = stats.setdefault(family, {"count": 0, "feasible": 0, "max_rel": 0.0, "max_dv": 0.0})
            s["count"] += 1
            s["feasible"] += int(ref[2])
            s["max_rel"] = max(s["max_rel"], rel)
            s["max_dv"] = max(s["max_dv"], dv)
            if worst is None or rel > worst[0]:
                worst = (rel, idx, mine, ref)
            bad = (not rel <= 1e-9) or mine[2] != ref[2] or not dv <= 1e-9 * (1.0 + abs(ref[1]))
            if bad:
                failures.append((idx, family, rel, dv, mine, ref))
    finally:
        coprocess.close()

    label = " ".join(sets) if sets else "seed preset"
    print(f"scenario: {label}; N = {model.n}, {count} genomes (seed {seed})")
    print("| genomes | count | feasible (skyisles) | max relative Mbit error | max |Δ violation| |")
    print("|---|---|---|---|---|")
    for family, s in stats.items():
        print(f"| {family} | {s['count']} | {s['feasible']} | {s['max_rel']:.3e} | {s['max_dv']:.3e} |")
    all_rel = max(s["max_rel"] for s in stats.values())
    all_dv = max(s["max_dv"] for s in stats.values())
    print(f"overall: max relative Mbit error {all_rel:.3e}, max |Δ violation| {all_dv:.3e}, "
          f"feasibility disagreements {sum(1 for f in failures if f[4][2] != f[5][2])}")
    rel, idx, mine, ref = worst
    print(f"worst Mbit genome #{idx} ({genomes[idx][0]}): numpy {mine[0]!r} Mbit, violation {mine[1]!r}, "
          f"feasible {int(mine[2])}; skyisles {ref[0]!r} Mbit, violation {ref[1]!r}, feasible {int(ref[2])}")
    if failures:
        idx, family, rel, dv, mine, ref = max(failures, key=lambda f: (f[4][2] != f[5][2], f[2], f[3]))
        print(f"FAIL: {len(failures)} of {count} genomes disagree; worst #{idx} ({family}): "
              f"relative Mbit error {rel:.3e}, |Δ violation| {dv:.3e}")
        print(f"  numpy:    {mine[0]!r} Mbit, violation {mine[1]!r}, feasible {int(mine[2])}")
        print(f"  skyisles: {ref[0]!r} Mbit, violation {ref[1]!r}, feasible {int(ref[2])}")
        print("  genome: " + " ".join(repr(v) for v in genomes[idx][1].tolist()))
        return 1
    print("PASS: delivered Mbit within 1e-9 relative, feasibility equal, violation within 1e-9 (abs + rel)")
    return 0


def bench(skyisles, sets, count, seed=1):
    """Per-evaluation time of the numpy fitness alone [s] (best of 3 passes)."""
    model = model_for(skyisles, sets)
    rng = np.random.default_rng(seed)
    genomes = [rng.random(model.genome_len) for _ in range(min(count, 1000))]
    best = float("inf")
    for _ in range(3):
        started = time.perf_counter()
        for k in range(count):
            model.fitness(genomes[k % len(genomes)])
        best = min(best, (time.perf_counter() - started) / count)
    return model.n, best


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--skyisles", default=SKYISLES_DEFAULT, help="the skyisles binary")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="scenario override, as for skyisles (repeatable)")
    p.add_argument("--seed", type=int, default=1, help="random seed of the drawn genomes")
    p.add_argument("--around", metavar="SOLUTION.json",
                   help="with --check: COUNT/4 more genomes drawn tightly around this plan (e.g. a skyisles "
                        "run's solution.json, which lies on the feasible set's boundary)")
    mode = p.add_mutually_exclusive_group(required=True)
    mode.add_argument("--check", type=int, metavar="COUNT", help="compare COUNT random genomes with the co-process")
    mode.add_argument("--bench", type=int, metavar="COUNT", help="time COUNT numpy evaluations")
    mode.add_argument("--genome", metavar="FILE", help="evaluate the genomes of FILE ('-': standard input)")
    a = p.parse_args()
    if not os.path.exists(a.skyisles):
        fail(f"--skyisles {a.skyisles}: no such file (build it: cargo build --release)")
    if a.check is not None:
        sys.exit(check(a.skyisles, a.set, a.check, a.seed, a.around))
    if a.bench is not None:
        n, per = bench(a.skyisles, a.set, a.bench, a.seed)
        print(f"N = {n}: numpy fitness {1e6 * per:.1f} µs per evaluation (best of 3 passes of {a.bench})")
        return
    model = model_for(a.skyisles, a.set)
    source = sys.stdin if a.genome == "-" else open(a.genome)
    for line in source:
        if line.strip():
            mbit, violation, feasible = model.fitness(np.array(line.split(), dtype=float))
            print(f"{mbit!r} {violation!r} {int(feasible)}", flush=True)


if __name__ == "__main__":
    main()
