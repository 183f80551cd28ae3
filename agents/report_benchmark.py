"""The benchmark's ``report.md`` and its targets, computed from the numbers."""

from __future__ import annotations

import math
from pathlib import Path

from agents.benchmark import EARLY, REPLICATED
from classifiers.metrics import undefined_metrics
from classifiers.report_tables import UNDEFINED_MARK
from collar_gym.costs import DEFAULT_LINE_COSTS

#: The best early policy's targets: its cost at most this share of its full_length's, ...
COST_RATIO = 0.7
#: ... its jammed recall at least this, ...
JAMMED_RECALL = 0.95
#: ... and its median jam decision at most these seconds after the onset.
JAM_DELAY_S = 2.0
#: The RL agents' abort rate at most this far from the set's failure rate (no collapse).
ABORT_RATE_GAP = 0.1


def _base(name: str) -> str:
    return name.split("[")[0]


def pins_for_interval(paired: list[float], n: int) -> int | None:
    """Pins at which a paired difference ``[mean, low, high]`` measured on ``n`` pins would
    have a 95 % interval that excludes 0, at the same mean and spread (the interval narrows
    as one over the square root of the pins); None for a mean of 0."""
    mean, low, high = paired
    if mean == 0:
        return None
    return max(2, math.ceil(n * ((high - low) / 2 / abs(mean)) ** 2))


def _below(a: float, b: float) -> bool:
    """``a < b`` beyond rounding (the RL rows' costs are summed in another order)."""
    return a < b - 1e-9


def is_early(name: str) -> bool:
    """Whether a row is an early policy of the project (RL rows carry their seed: rl_ppo_s0)."""
    return _base(name).rsplit("_s", 1)[0] in EARLY


def best_early(block: dict) -> dict | None:
    """The cheapest early policy of a set's rows (``{"n_episodes", "policies"}``) and the
    best-early targets checked on it; None when the rows hold no early policy."""
    sim = block["policies"]
    early = {n: s for n, s in sim.items() if is_early(n)}
    if not early:
        return None
    best = min(early, key=lambda n: early[n]["mean_cost"])
    s, ref = early[best], sim[early[best]["paired_to"]]
    delay = s["jam_onset_delay"]["median"]
    checks = {
        f"cost_at_most_{COST_RATIO:g}x_full_length": not _below(
            COST_RATIO * ref["mean_cost"], s["mean_cost"]
        ),
        "paired_ci_below_0": s["paired_cost_difference"][2] < 0,
        # a policy that never says "mounted" has no precision to claim (its 0 is 0/0)
        "mounted_precision_at_least_full_length": "mounted_precision" not in undefined(s)
        and s["mounted_precision"] >= ref["mounted_precision"],
        f"jammed_recall_at_least_{JAMMED_RECALL:g}": s["jammed_recall"] >= JAMMED_RECALL,
        f"median_jam_decision_within_{JAM_DELAY_S:g}s_of_onset": delay is not None
        and delay <= JAM_DELAY_S,
    }
    out = {
        "policy": best, "mean_cost": s["mean_cost"], "full_length": ref["mean_cost"],
        "ratio": s["mean_cost"] / ref["mean_cost"], "paired": s["paired_cost_difference"],
        "mounted_precision": [s["mounted_precision"], ref["mounted_precision"]],
        "jammed_recall": s["jammed_recall"], "median_jam_delay": delay,
        "pins_for_paired_ci": pins_for_interval(s["paired_cost_difference"], block["n_episodes"]),
        "checks": checks, "met": all(checks.values()),
    }  # fmt: skip
    if "oracle" in sim and "oracle_at_end" in sim:  # what the timing alone is worth
        out["true_outcome"] = {
            "at_contact": sim["oracle"]["mean_cost"],
            "at_end": sim["oracle_at_end"]["mean_cost"],
        }
    return out


def on_test_split(test: dict) -> dict | None:
    """The test split's target on its rows: the cheapest early policy below its full_length."""
    early = {n: s for n, s in test.items() if is_early(n)}
    if not early:
        return None
    best = min(early, key=lambda n: early[n]["mean_cost"])
    ref = test[early[best]["paired_to"]]
    return {"policy": best, "mean_cost": early[best]["mean_cost"], "full_length": ref["mean_cost"],
            "met": _below(early[best]["mean_cost"], ref["mean_cost"])}  # fmt: skip


def belief_seeds(results: dict) -> dict | None:
    """The best-early and test-split targets of the rules alone (:data:`REPLICATED`), on the
    protocol's belief and on each of the run's other belief seeds, and on how many of those
    beliefs each check is met; None when the run replayed no seed."""
    if not results.get("belief_seeds"):
        return None

    def rules_only(block: dict) -> dict:
        kept = {n: s for n, s in block["policies"].items() if _base(n) in REPLICATED}
        return {"n_episodes": block["n_episodes"], "policies": kept}

    replicas = {
        "protocol": {name: rules_only(results["sets"][name]) for name in ("test", "simulated")}
    }
    replicas.update(results["belief_seeds"])
    beliefs = {}
    for label, sets in replicas.items():
        b, ts = best_early(sets["simulated"]), on_test_split(sets["test"]["policies"])
        kept = {k: v for k, v in b.items() if k not in ("pins_for_paired_ci", "true_outcome")}
        beliefs[label] = {"best_early": kept, "test_split": ts}
    checks = next(iter(beliefs.values()))["best_early"]["checks"]
    met_on = {k: sum(r["best_early"]["checks"][k] for r in beliefs.values()) for k in checks}
    met_on["test_split"] = sum(r["test_split"]["met"] for r in beliefs.values())
    return {"beliefs": beliefs, "n_beliefs": len(beliefs), "met_on": met_on}


def targets(results: dict) -> dict:
    """The issue's "done when" targets, each with the numbers that decide it."""
    out: dict = {}
    sim = results["sets"]["simulated"]["policies"]
    early = {n: s for n, s in sim.items() if is_early(n)}
    found = best_early(results["sets"]["simulated"])
    if found:
        out["best_early"] = found
    rl = {n: s for n, s in sim.items() if _base(n).startswith("rl_ppo")}
    if rl:
        failure = results["failure_rate"]["simulated"]
        rows = {}
        for n, s in rl.items():
            ref = sim[s["paired_to"]]
            checks = {
                "below_full_length": _below(s["mean_cost"], ref["mean_cost"]),
                "below_abort_at_contact": _below(
                    s["mean_cost"], sim["abort_at_contact"]["mean_cost"]
                ),
                "below_always_mounted": _below(s["mean_cost"], sim["always_mounted"]["mean_cost"]),
                f"abort_rate_within_{ABORT_RATE_GAP:g}_of_failure_rate": abs(
                    s["abort_rate"] - failure
                )
                <= ABORT_RATE_GAP,
            }
            rows[n] = {"mean_cost": s["mean_cost"], "abort_rate": s["abort_rate"],
                       "failure_rate": failure, "checks": checks, "met": all(checks.values())}  # fmt: skip
        out["rl"] = {"agents": rows, "met": all(r["met"] for r in rows.values())}
    peer_rows = {n: s["mean_cost"] for n, s in sim.items() if _base(n).startswith("aeon_")}
    if peer_rows:
        cheapest_peer = min(peer_rows.values())
        losers = [n for n, s in early.items() if not _below(s["mean_cost"], cheapest_peer)]
        out["beat_peers"] = {
            "peers": peer_rows,
            "early_not_below_every_peer": losers,
            "met": not losers,
        }
    else:
        out["beat_peers"] = {"met": None, "note": results["peers_status"]}
    if results.get("new_user_ppo"):
        rows = {}
        for seed, r in results["new_user_ppo"].items():
            checks = {"not_one_verdict": r["one_verdict"] is None,
                      "below_always_mounted": r["pays"]}  # fmt: skip
            rows[seed] = {"first_verdicts": r["first_verdicts"], "mean_cost": r["mean_cost"],
                          "always_mounted_cost": r["always_mounted_cost"],
                          "median_first_decision_s": r["median_first_decision_s"],
                          "checks": checks, "met": all(checks.values())}  # fmt: skip
        out["new_user_ppo"] = {"seeds": rows, "met": all(r["met"] for r in rows.values())}
    found = on_test_split(results["sets"]["test"]["policies"])
    if found:
        out["test_split"] = found
    seeds = belief_seeds(results)
    if seeds:
        out["belief_seeds"] = seeds
    return out


def _f(x, digits: int = 3) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def undefined(s: dict) -> list[str]:
    """The metrics of a row that are a zero division settled as 0 (the mounted precision of a
    policy that never says "mounted", the recall of a class the set lacks): the row's
    ``undefined`` (:func:`agents.scoring.score`), or from its confusion matrix where a results
    file predates it; empty for a row with neither."""
    if "undefined" in s:
        return list(s["undefined"])
    return undefined_metrics(s["confusion"]) if "confusion" in s else []


def _m(s: dict, key: str, digits: int = 3) -> str:
    """A row's metric, marked :data:`~classifiers.report_tables.UNDEFINED_MARK` where it is
    a zero division settled as 0."""
    return f"{s[key]:.{digits}f}" + (f" {UNDEFINED_MARK}" if key in undefined(s) else "")


#: Said under a table that holds a figure marked by :func:`_m`.
UNDEFINED_NOTE = (
    f'{UNDEFINED_MARK} undefined, a zero division counted as 0: no "mounted" verdict for the '
    "mounted precision, no episode of the class for a recall."
)


def table(policies: dict) -> list[str]:
    head = ("| policy | mean cost [95 % CI] | paired diff to full_length [95 % CI] | mounted precision "
            "| jammed recall | recall mounted / not mounted / jammed | earliness | harmonic mean "
            "| abort rate | jam delay after onset median / p90 (s) |")  # fmt: skip
    lines = [head, "|" + "---|" * 10]
    for name, s in sorted(policies.items(), key=lambda kv: kv[1]["mean_cost"]):
        d = s["paired_cost_difference"]
        j = s["jam_onset_delay"]
        lines.append(
            f"| {name} | {s['mean_cost']:.3f} [{s['cost_ci95'][0]:.3f}, {s['cost_ci95'][1]:.3f}] "
            f"| {d[0]:+.3f} [{d[1]:+.3f}, {d[2]:+.3f}] | {_m(s, 'mounted_precision')} | {_m(s, 'jammed_recall')} "
            f"| {_m(s, 'recall_mounted', 2)} / {_m(s, 'recall_not_mounted', 2)} / {_m(s, 'recall_jammed', 2)} "
            f"| {s['earliness']:.3f} | {s['harmonic_mean']:.3f} | {s['abort_rate']:.3f} "
            f"| {_f(j['median'], 1)} / {_f(j['p90'], 1)} |"
        )
    if any(undefined(s) for s in policies.values()):
        lines += ["", UNDEFINED_NOTE]
    return lines


def visibility(by_inputs: dict) -> list[str]:
    """How soon the belief itself shows the set's jams (:func:`agents.scoring.jam_visibility`)."""
    if not by_inputs:
        return []
    first = next(iter(by_inputs.values()))[0]
    after = " / ".join(f"{s} s" for s in first["shown_after_onset"])
    n, timed = first["n_jams"], first["n_onsets"]
    jams = f"{n} jams" if timed == n else f"{n} jams, {timed} of them with a known onset"
    lines = [
        f"Jam visibility ({jams}): the share of jams whose calibrated jam "
        "probability has reached the level since the first contact, by the onset plus "
        f"{after} (of the jams with a known onset) and by the recording's end, and the share of "
        "mounted attempts that reach it (false alarms at that level). A rule that calls "
        "\"jammed\" only at or above a level catches no more jams by a time than the share "
        "shown at that level.", "",
        f"| inputs | level | jams shown by onset + {after} | by the end | mounted attempts shown |",
        "|---|---|---|---|---|",
    ]  # fmt: skip
    for inputs, rows in by_inputs.items():
        for v in rows:
            shown = " / ".join(_f(x, 2) for x in v["shown_after_onset"].values())
            lines.append(f"| {inputs} | {v['level']:g} | {shown} | {_f(v['shown_by_end'], 2)} "
                         f"| {_f(v['mounted_shown'], 2)} |")  # fmt: skip
    return lines + [""]


def tried(results: dict) -> list[str]:
    """What the run tried against the best-early targets: every early policy's figure for
    each of them, and the closest one to each target that no policy met."""
    sim = results["sets"]["simulated"]["policies"]
    early = {n: s for n, s in sim.items() if is_early(n)}
    if not early:
        return []
    rows = {
        n: {"ratio": s["mean_cost"] / sim[s["paired_to"]]["mean_cost"],
            "precision_gap": None if "mounted_precision" in undefined(s)
            else s["mounted_precision"] - sim[s["paired_to"]]["mounted_precision"],
            "jammed_recall": s["jammed_recall"], "delay": s["jam_onset_delay"]["median"]}
        for n, s in early.items()
    }  # fmt: skip
    lines = [
        "## What this run tried (every early policy, fresh simulated set)", "",
        f"| policy | cost / its full_length (target <= {COST_RATIO}) | mounted precision minus its "
        f"full_length's (target >= 0) | jammed recall (target >= {JAMMED_RECALL}) | median jam "
        f"delay, s (target <= {JAM_DELAY_S:g}) |",
        "|---|---|---|---|---|",
    ]  # fmt: skip
    for n, r in sorted(rows.items(), key=lambda kv: kv[1]["ratio"]):
        gap = "undefined" if r["precision_gap"] is None else f"{r['precision_gap']:+.3f}"
        lines.append(f"| {n} | {r['ratio']:.2f} | {gap} | "
                     f"{r['jammed_recall']:.2f} | {_f(r['delay'], 1)} |")  # fmt: skip
    delays = {n: r["delay"] for n, r in rows.items() if r["delay"] is not None}
    gaps = {n: r["precision_gap"] for n, r in rows.items() if r["precision_gap"] is not None}
    closest = {
        "cost ratio": min(rows, key=lambda n: rows[n]["ratio"]),
        "jammed recall": max(rows, key=lambda n: rows[n]["jammed_recall"]),
    }
    if gaps:
        closest["mounted precision"] = max(gaps, key=gaps.get)
    if delays:
        closest["jam delay"] = min(delays, key=delays.get)
    met = {
        "cost ratio": rows[closest["cost ratio"]]["ratio"] <= COST_RATIO,
        "mounted precision": bool(gaps) and max(gaps.values()) >= 0,
        "jammed recall": rows[closest["jammed recall"]]["jammed_recall"] >= JAMMED_RECALL,
        "jam delay": bool(delays) and min(delays.values()) <= JAM_DELAY_S,
    }
    lines += ["", "Each target on its own, reached by some early policy (the targets ask all of "
              "them of the cheapest one): " + ", ".join(
        f"{k} {'yes' if met[k] else 'no'} (closest: {closest[k]})" if k in closest else f"{k} no"
        for k in met
    ) + ". The RL agents' settings are in `rl/<agent>/rl.json`, their validation evaluations in "
        "`rl/<agent>/validation.json`; what earlier versions tried is in the project's "
        "`docs/benchmark-notes.md`.", ""]  # fmt: skip
    return lines


def _timing(best: dict) -> str:
    """What deciding early is worth by its timing alone, beside what the cost target asks."""
    contact, end = best["true_outcome"]["at_contact"], best["true_outcome"]["at_end"]
    full, asked = best["full_length"], (1 - COST_RATIO) * best["full_length"]
    rest = asked - (end - contact)
    where = (
        "the timing alone could give it" if rest <= 0 else
        f"so about {rest:.3f} of it has to come from avoiding the errors full_length makes at "
        f"the end (they cost it {full - end:.3f})"
    )  # fmt: skip
    return (
        f"- the timing alone: the true outcome costs {contact:.3f} committed at the first contact "
        f"(`oracle`) and {end:.3f} at the recording's end (`oracle_at_end`, a perfect full_length), "
        f"{contact / end:.2f}x: watching every attempt to its end costs {end - contact:.3f} per pin "
        f"with no error at all. The {COST_RATIO}x target asks a saving of {asked:.3f} on full_length's "
        f"{full:.3f}, {where}; **{best['policy']}** saves {full - best['mean_cost']:.3f} in all."
    )


def new_user_line(results: dict) -> str:
    """The new user's PPO target: per seed, the test pins' first verdicts and the checks.

    Not collapsing onto one verdict is what the target names; costing less than accepting
    every attempt on the same pins is asked too, since a verdict that varies without
    following the outcome is no policy learned either.
    """
    t = results["targets"]["new_user_ppo"]
    first = next(iter(results["new_user_ppo"].values()))
    seeds = []
    for seed, r in t["seeds"].items():
        counts = " / ".join(f"{c} {n}" for c, n in r["first_verdicts"].items())
        seeds.append(
            f"{seed}: first verdicts {counts}, median first decision "
            f"{r['median_first_decision_s']:.1f} s, cost {r['mean_cost']:.3f} against "
            f"{r['always_mounted_cost']:.3f} accepting every attempt; "
            + ", ".join(f"{k}: {'met' if v else 'MISSED'}" for k, v in r["checks"].items())
        )
    return (
        f"- a new user's PPO (SB3's defaults and `MultiInputPolicy` on `CollarScrewLine-v0`, "
        f"stride {first['stride']}, {first['timesteps']} steps; the test split's "
        f"{first['n_pins']} pins, first attempts): {'met' if t['met'] else 'MISSED'}. "
        + "; ".join(seeds)
    )


def _met_on(t: dict) -> str:
    n = t["n_beliefs"]
    return ", ".join(f"{k} {v} of {n}" for k, v in t["met_on"].items())


def seeds_section(t: dict) -> list[str]:
    """The rules' targets on each belief of :func:`belief_seeds`, and how often each is met."""
    n = t["n_beliefs"]
    lines = [
        "## The targets over the belief's torch seeds (the rules alone)", "",
        f"The protocol's belief and {n - 1} more, trained on the same episodes with other torch "
        "seeds; on each, the rules that read a belief fitted and scored again. The RL agents "
        "observe the protocol's belief alone, and no row of the tables above changes. The "
        "cheapest early rule on each belief, fresh simulated set, pin level:", "",
        "| belief | cheapest early rule | cost / its full_length | paired diff [95 % CI] "
        "| mounted precision / full_length's | jammed recall | median jam delay (s) "
        "| test split: cheapest early rule / full_length |",
        "|---|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    for label, r in t["beliefs"].items():
        b, ts = r["best_early"], r["test_split"]
        d, p = b["paired"], b["mounted_precision"]
        lines.append(
            f"| {label} | {b['policy']} | {b['mean_cost']:.3f} / {b['full_length']:.3f} "
            f"| {d[0]:+.3f} [{d[1]:+.3f}, {d[2]:+.3f}] | {p[0]:.3f} / {p[1]:.3f} "
            f"| {b['jammed_recall']:.3f} | {_f(b['median_jam_delay'], 1)} "
            f"| {ts['policy']} {ts['mean_cost']:.3f} / {ts['full_length']:.3f} |"
        )
    return lines + ["", f"Met on how many of the {n} beliefs: {_met_on(t)}.", ""]


def _numerics(n: dict) -> str:
    """One line on what decides the run's last bits (:func:`classifiers.numerics.numerics`)."""
    where = f"{n['cpu']}, torch {n['torch']} ({n['torch_cpu_capability']})"
    if n["mkl_compatible"]:
        return f"MKL in its compatible mode, the same kernels on every x86 CPU ({where})"
    return (f"MKL in mode {n['mkl_mode']}, not its compatible mode: the RL agents may train "
            f"otherwise on another CPU ({where})")  # fmt: skip


def _differences(found: dict[str, list], profile: str) -> str:
    """The settings line: the profile's, or each setting that differs from it."""
    if not found:
        return f"profile {profile}'s"
    return f"**{len(found)} differ from profile {profile}'s**: " + "; ".join(
        f"{k} {run} ({profile}: {base})" for k, (run, base) in found.items()
    )


def _domain(p: dict) -> list[str]:
    """A line when the beliefs learn from data other than the simulator's: the fresh set (and
    the policy episodes) are then another domain than the one they learned from."""
    sources = p["data_sources"]
    if sources == ["sim"]:
        return []
    simulated = p["config"]["train_episodes"]
    also = f" (and {simulated} simulated ones)" if simulated else ""
    mixed = (f"; the decisions are also fitted on {p['n_policy_episodes']} simulated policy "
             "episodes (`--policy-episodes 0` fits them on the data alone)"
             if p["n_policy_episodes"] else "")  # fmt: skip
    return [
        f"- data: the beliefs learn from the dataset's {', '.join(f'`{s}`' for s in sources)} "
        f"episodes{also}, not the simulator's alone; the fresh simulated set's rows measure how "
        f"they carry over to the simulator{mixed}. The test split is the dataset's own."
    ]


def write(results: dict, path: str | Path) -> Path:
    """Write ``report.md``."""
    p = results["protocol"]
    n = results["sets"]["simulated"]["n_episodes"]
    fresh = (f"seed {p['fresh_seed']}" if p["fresh_seed"] is not None
             else f"given by the caller ({n} episodes)")  # fmt: skip
    lines = [
        f"# Early-decision benchmark (protocol v{p['version']}, profile {p['profile']})", "",
        f"- data: {p['data']}",
        f"- fresh simulated set: {fresh}; each pin's retries, uniform draws from its set, integrated out exactly",
        f"- settings: {_differences(p['differs_from_profile'], p['profile'])}",
        *_domain(p),
        f"- aeon peers: {results['peers_status']}",
        f"- numerics: {_numerics(p['numerics'])}",
        "- timings (s): " + ", ".join(f"{k} {v:.1f}" for k, v in results["timings_s"].items()), "",
        "Pin-level costs (`CollarScrewLine-v0`: an abort is followed by a fresh attempt; manual rework after "
        f"{DEFAULT_LINE_COSTS.max_aborts} aborts) are the headline; single-attempt costs (`CollarScrew-v0`) follow. Rows `[ft]` use the F/T "
        "channels, `[ft+kin]` also z and rotz; each is compared with `full_length` of the same inputs.", "",
    ]  # fmt: skip
    for key, title in (("sets", "pin level"), ("sets_single_attempt", "single attempt")):
        for name, block in results[key].items():
            lines += (
                [f"## {name} set, {title} ({block['n_episodes']} episodes)", ""]
                + table(block["policies"])
                + [""]
            )
            if key == "sets":
                lines += [f"![cost vs earliness](cost_vs_earliness_{name}.png)",
                          f"![detection CDFs](detection_cdf_{name}.png)", ""]  # fmt: skip
                lines += visibility(block.get("jam_visibility", {}))
    lines += ["## Targets (fresh simulated set, pin level; computed from the tables)", ""]
    t = results["targets"]
    if "best_early" in t:
        b = t["best_early"]
        lines.append(
            f"- best early policy **{b['policy']}**: cost {b['mean_cost']:.3f} = {b['ratio']:.2f}x full_length "
            f"({b['full_length']:.3f}); paired difference {b['paired'][0]:+.3f} [{b['paired'][1]:+.3f}, "
            f"{b['paired'][2]:+.3f}]; mounted precision {b['mounted_precision'][0]:.3f} vs {b['mounted_precision'][1]:.3f}; "
            f"jammed recall {b['jammed_recall']:.3f}; median jam delay {_f(b['median_jam_delay'], 1)} s. "
            + ", ".join(f"{k}: {'met' if v else 'MISSED'}" for k, v in b["checks"].items())
        )
        n, need = results["sets"]["simulated"]["n_episodes"], b["pins_for_paired_ci"]
        if need is not None and b["paired"][0] < 0:
            lines.append(
                f"- power: at this difference and spread the paired interval excludes 0 from about "
                f"{need} fresh pins on (this set holds {n}; `--fresh-episodes` sets the size)"
            )
        if "true_outcome" in b:
            lines.append(_timing(b))
    if "rl" in t:
        for n, r in t["rl"]["agents"].items():
            lines.append(
                f"- {n}: cost {r['mean_cost']:.3f}, abort rate {r['abort_rate']:.3f} (failure rate "
                f"{r['failure_rate']:.3f}); "
                + ", ".join(f"{k}: {'met' if v else 'MISSED'}" for k, v in r["checks"].items())
            )
    bp = t["beat_peers"]
    lines.append(
        "- every early policy below both aeon peers: "
        + (
            f"no peer rows, {bp['note']}"
            if bp["met"] is None
            else ("met" if bp["met"] else f"MISSED by {bp['early_not_below_every_peer']}")
        )
    )
    if "test_split" in t:
        ts = t["test_split"]
        lines.append(f"- test split: best early {ts['policy']} {ts['mean_cost']:.3f} vs full_length "
                     f"{ts['full_length']:.3f}: {'met' if ts['met'] else 'MISSED'}")  # fmt: skip
    if "new_user_ppo" in t:
        lines.append(new_user_line(results))
    if "belief_seeds" in t:
        lines.append(f"- the rules alone over {t['belief_seeds']['n_beliefs']} beliefs (the "
                     f"protocol's and other torch seeds; next section): {_met_on(t['belief_seeds'])}")  # fmt: skip
    lines.append("")
    if "belief_seeds" in t:
        lines += seeds_section(t["belief_seeds"])
    lines += tried(results)
    Path(path).write_text("\n".join(lines))
    return Path(path)
