#!/usr/bin/env python3
"""tools/model_card.py — writes the shipped model's card (models/cogdrive.card.md) and its
machine-readable numbers (models/cogdrive.card.json) from what the run and `cogdrive eval`
wrote; nothing in the card is typed by hand.

  python3 tools/model_card.py --run out/runs/cogdrive_route8 --evals out/runs/cogdrive_route8/eval \
      --checkpoint models/cogdrive.pt --out models/cogdrive.card      # tools/ship_model.sh runs this
      [--config-path CONFIG] [--stage RUN,CONFIG[,UNTIL_STEP,CHECKPOINT]]...   # earlier training stages

Inputs:
  RUN/config.resolved.json, RUN/log.jsonl      the training run (steps, seed, wall time)
  EVALS/heldout_{model,constant-velocity,lane-following}.json
  EVALS/av2_{model,constant-velocity,lane-following}.json
                                               `cogdrive eval ... --json` outputs
  EVALS/commands.txt                           the commands that made them (one per line)
  DATA/train/part-*/generate_config.json, DATA/heldout/generate_config.json
                                               the generated data's settings (DATA from the
                                               resolved config's data.train)
"""
import argparse
import glob
import hashlib
import json
import os
import sys

SOURCES = [("model", "CogDrive (this checkpoint)"), ("constant-velocity", "constant velocity"),
           ("lane-following", "lane-following (K = 6)")]
COLUMNS = ["minADE_1", "minFDE_1", "MR_1", "minADE_6", "minFDE_6", "MR_6", "brier_minFDE_6", "ece_6",
           "mean_p_best_6", "minJointFDE_1", "minJointFDE_6"]


def load(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError) as e:
        sys.exit(f"model_card: {path}: {e}")


def wall_time_s(log_path, until_step=None):
    """Sum over the run's segments (each resume restarts elapsed_s) of each segment's last
    elapsed_s: the training time spent, including steps lost after a segment's last
    checkpoint. With until_step, only log rows up to that step count."""
    total, last_elapsed, last_step, segments = 0.0, 0.0, -1, 0
    with open(log_path) as f:
        for line in f:
            row = json.loads(line)
            if until_step is not None and row["step"] > until_step:
                continue
            if row["step"] <= last_step or row["elapsed_s"] < last_elapsed:
                total += last_elapsed
                segments += 1
            last_elapsed, last_step = row["elapsed_s"], row["step"]
    return total + last_elapsed, segments + 1, last_step


def fmt(v, key):
    if v is None:
        return "–"
    return f"{v:.3f}" if key.startswith(("MR", "ece", "mean_p")) else f"{v:.2f}"


def table(rows, first="predictor"):
    """rows: [(label, metrics dict)] -> Markdown table over COLUMNS plus the scene count."""
    out = [f"| {first} | scenes | " + " | ".join(COLUMNS) + " |",
           "|---|---|" + "---|" * len(COLUMNS)]
    for label, m in rows:
        out.append(f"| {label} | {m.get('num_scenes', 0)} | " +
                   " | ".join(fmt(m.get(c), c) for c in COLUMNS) + " |")
    return "\n".join(out)


def subsets(report):
    """(name, metrics) of every breakdown of one eval report, in a fixed order."""
    yield "all", report
    for k, v in sorted(report.get("by_layout", {}).items()):
        yield f"layout {k}", v
    for k, v in sorted(report.get("by_interaction_mode", {}).items()):
        yield f"interaction mode {k}", v
    rare = report.get("rare", {})
    if "yield_or_aggressive" in rare:
        yield "yield or aggressive", rare["yield_or_aggressive"]
    if "tagged" in rare:
        yield "rare behaviour (any tag)", rare["tagged"]
    for k, v in sorted(rare.get("by_tag", {}).items()):
        yield f"rare behaviour {k}", v


def summary(reports):
    """One row per subset: minFDE_6 / MR_6 of the model and both baselines, the best of the
    three in bold."""
    by_source = {s: dict(subsets(r)) for s, r in reports.items()}
    head = ("| subset | scenes | " + " | ".join(f"{label} minFDE_6 / MR_6" for _, label in SOURCES) +
            " |\n|---|---|" + "---|" * len(SOURCES))
    rows = [head]
    for name, m in subsets(reports["model"]):
        cells = []
        best_fde = min(by_source[s].get(name, {}).get("minFDE_6", 1e9) for s, _ in SOURCES)
        best_mr = min(by_source[s].get(name, {}).get("MR_6", 1e9) for s, _ in SOURCES)
        for s, _ in SOURCES:
            x = by_source[s].get(name, {})
            fde, mr = fmt(x.get("minFDE_6"), "minFDE"), fmt(x.get("MR_6"), "MR")
            if x.get("minFDE_6") == best_fde: fde = f"**{fde}**"
            if x.get("MR_6") == best_mr: mr = f"**{mr}**"
            cells.append(f"{fde} / {mr}")
        rows.append(f"| {name} | {m.get('num_scenes', 0)} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def comparison(reports):
    """One table per subset, each with the model and both baselines."""
    names = [n for n, _ in subsets(reports["model"])]
    by_source = {s: dict(subsets(r)) for s, r in reports.items()}
    parts = []
    for name in names:
        rows = [(label, by_source[s].get(name, {})) for s, label in SOURCES if s in by_source]
        parts.append(f"**{name}**\n\n" + table(rows))
    return "\n\n".join(parts)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", required=True)
    ap.add_argument("--evals", required=True)
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--out", required=True, help="path prefix: writes PREFIX.md and PREFIX.json")
    ap.add_argument("--notes", default="", help="Markdown file appended as the card's last section")
    ap.add_argument("--config-path", default="configs/cogdrive_cpu.json", help="the config file the run was started with")
    ap.add_argument("--stage", action="append", default=[], metavar="RUN,CONFIG[,UNTIL_STEP,CHECKPOINT]",
                    help="an earlier training stage, first stage first: its run folder and config; UNTIL_STEP "
                         "and CHECKPOINT when the next stage started from that run's checkpoint at that step, "
                         "kept as CHECKPOINT (train --until-step)")
    ap.add_argument("--prior-card", default="",
                    help="a previous card's JSON: its stages come first (their run folders need not exist here); "
                         "its checkpoint is the next stage's init_checkpoint")
    ap.add_argument("--real-key", default="av2",
                    help="the real-data evals are EVALS/<KEY>_{model,...}.json (av2, or interaction)")
    ap.add_argument("--real-title", default="The four real Argoverse 2 scenarios in ../shared/data (focal track)")
    a = ap.parse_args()

    config = load(os.path.join(a.run, "config.resolved.json"))
    wall, segments, last_step = wall_time_s(os.path.join(a.run, "log.jsonl"))
    # Training stages: the earlier ones (--stage), then this run.
    stages = []
    if a.prior_card:
        prior = load(a.prior_card)
        for st, c in zip(prior["stages"], prior["stage_configs"] + [prior["config"]]):
            st = dict(st, config=c)
            st.setdefault("checkpoint_sha256", None)
            stages.append(st)
        stages[-1]["checkpoint_sha256"] = prior["sha256"]
        stages[-1].pop("init_checkpoint", None)
    for spec in a.stage:
        fields = spec.split(",")
        if len(fields) not in (2, 4):
            sys.exit(f"model_card: --stage {spec}: expected RUN,CONFIG or RUN,CONFIG,UNTIL_STEP,CHECKPOINT")
        run, config_path = fields[0], fields[1]
        until = int(fields[2]) if len(fields) == 4 else None
        ckpt = fields[3] if len(fields) == 4 else os.path.join(run, "checkpoint.pt")
        s_config = load(os.path.join(run, "config.resolved.json"))
        s_wall, s_segments, s_step = wall_time_s(os.path.join(run, "log.jsonl"), until)
        digest_s = hashlib.sha256(open(ckpt, "rb").read()).hexdigest() if os.path.exists(ckpt) else None
        stages.append({"run": run, "config_path": config_path, "steps": s_step, "until_step": until,
                       "kept_checkpoint": ckpt if until is not None else None,
                       "seed": s_config["train"]["seed"], "wall_time_s": s_wall, "run_segments": s_segments,
                       "checkpoint_sha256": digest_s, "config": s_config})
    # A stage's checkpoint is copied to where the next stage starts from (its config's
    # init_checkpoint), unless that stage reads it from the run folder; a --stage with an
    # UNTIL_STEP names its copy itself.
    for i, st in enumerate(stages):
        if st.get("until_step"):
            continue
        nxt = stages[i + 1]["config"] if i + 1 < len(stages) else config
        init = nxt["train"].get("init_checkpoint") or None
        own = os.path.join(st["run"], "checkpoint.pt")
        st["kept_checkpoint"] = init if init and os.path.normpath(init) != os.path.normpath(own) else None
    stages.append({"run": a.run, "config_path": a.config_path, "steps": last_step, "seed": config["train"]["seed"],
                   "wall_time_s": wall, "run_segments": segments,
                   "init_checkpoint": config["train"].get("init_checkpoint", "")})
    reports = {ds: {s: load(os.path.join(a.evals, f"{ds}_{s}.json")) for s, _ in SOURCES}
               for ds in ("heldout", a.real_key)}
    # Every scored track (`eval --targets scored`), where ship_model.sh wrote them.
    for ds in ("heldout", a.real_key):
        if all(os.path.exists(os.path.join(a.evals, f"{ds}_scored_{s}.json")) for s, _ in SOURCES):
            reports[ds + "_scored"] = {s: load(os.path.join(a.evals, f"{ds}_scored_{s}.json")) for s, _ in SOURCES}
    commands = open(os.path.join(a.evals, "commands.txt")).read().strip()
    with open(a.checkpoint, "rb") as f:
        digest = hashlib.sha256(f.read()).hexdigest()
    size_mb = os.path.getsize(a.checkpoint) / 1e6

    # Every training directory of every stage, first seen first: its chunks (DIR/*/) or
    # itself, each with the generate_config.json it was made with.
    train_dirs = []
    for st in stages:
        for d in (st.get("config") or config)["data"]["train"]:
            if d.rstrip("/") not in train_dirs:
                train_dirs.append(d.rstrip("/"))
    train_dir = train_dirs[0]
    data_root = os.path.dirname(train_dir)
    parts = []
    for d in train_dirs:
        own = os.path.join(d, "generate_config.json")
        parts += [own] if os.path.exists(own) else sorted(glob.glob(os.path.join(d, "*", "generate_config.json")))
    train_cfgs = [load(p) for p in parts]
    held_cfg = load(os.path.join(data_root, "heldout", "generate_config.json"))
    n_train = sum(c["num_scenes"] for c in train_cfgs)
    seeds = sorted(c["seed"] for c in train_cfgs)

    def generate_command(out_dir, g):
        # Track realism (generate --realism): "av2" is the only preset; any of its effects on is it
        # (noise_correlation only shapes the noise).
        realism = g.get("realism", {})
        effects = ("position_noise_m", "late_start_share", "gap_share", "parked_vehicles")
        flag = " --realism av2" if any(realism.get(k, 0) for k in effects) else ""
        if realism.get("lateral_offset_m", 0):
            flag += f" --lateral-offset {realism['lateral_offset_m']:g}"
        return (f"cogdrive generate --out {out_dir} --scenes {g['num_scenes']} --seed {g['seed']} "
                f"--timing {g['timing']} --rare-share {g['rare_share']}{flag}")
    data_commands = [generate_command(os.path.dirname(p), g) for p, g in zip(parts, train_cfgs)]
    data_commands.append(generate_command(os.path.join(data_root, "heldout"), held_cfg))
    val_path = os.path.join(data_root, "val", "generate_config.json")  # model selection, if one was made
    val_cfg = load(val_path) if os.path.exists(val_path) else None
    if val_cfg:
        data_commands.append(generate_command(os.path.join(data_root, "val"), val_cfg) + "   # validation (selection)")
    train_commands = ""
    for i, st in enumerate(stages):
        train_commands += (f"\ncogdrive train {st['config_path']} --threads 1" +
                           (f" --until-step {st['until_step']}" if st.get("until_step") else "") +
                           f"   # [--resume]; stage {i + 1} of {len(stages)}, {st['steps']} steps" +
                           (", from the previous stage's checkpoint" if i > 0 else ""))
        if st.get("kept_checkpoint"):
            train_commands += f"\ncp {st['run']}/checkpoint.pt {st['kept_checkpoint']}   # the next stage's init_checkpoint"
    commands = (("# data and training: `bash tools/train_shipped.sh` runs all of these (resumable)\n" if a.real_key == "av2"
                 else "# data and training (each step resumable)\n") +
                "\n".join(data_commands) + train_commands + "   (resolved config below)\n" +
                "# evaluation: `bash tools/ship_model.sh RUN_DIR` runs these\n" + commands)
    total_steps = sum(st["steps"] for st in stages)
    total_wall = sum(st["wall_time_s"] for st in stages)

    card = {
        "checkpoint": os.path.basename(a.checkpoint),
        "sha256": digest,
        "steps": last_step,
        "seed": config["train"]["seed"],
        "wall_time_s": wall,
        "run_segments": segments,
        "steps_total": total_steps,
        "wall_time_total_s": total_wall,
        "stages": [{k: v for k, v in st.items() if k != "config"} for st in stages],
        "config": config,
        "stage_configs": [st["config"] for st in stages[:-1]],
        "data": {"train_scenes": n_train, "train_seeds": seeds, "heldout": held_cfg, "validation": val_cfg},
        "eval": reports,
    }
    tmp = a.out + ".json.tmp"
    with open(tmp, "w") as f:
        json.dump(card, f, indent=1)
    os.replace(tmp, a.out + ".json")

    t, net = config["train"], config["model"]
    val_row = (f"\n| validation | {val_cfg['num_scenes']} generated scenes, seed {val_cfg['seed']}: the choice "
               f"among candidate checkpoints (last section), never the held-out set |" if val_cfg else "")
    def stage_text(st):
        return (f"{st['steps']} steps, batch {t['batch_size']}, seed {st['seed']}, {t['threads']} thread, "
                f"{st['wall_time_s'] / 3600:.2f} h wall in {st['run_segments']} segment(s) (`{st['config_path']}`)")
    if len(stages) == 1:
        training_row = stage_text(stages[0])
    else:
        training_row = (f"{total_steps} steps in {len(stages)} stages, {total_wall / 3600:.2f} h wall: " +
                        "; then ".join(f"stage {i + 1}: {stage_text(st)}" +
                                       (f", its checkpoint sha256 `{(st['checkpoint_sha256'] or '?')[:16]}…`"
                                        if i + 1 < len(stages) else "")
                                       for i, st in enumerate(stages)) +
                        "; each stage starts from the previous stage's checkpoint (train.init_checkpoint)")
    scored_section = ""
    for ds, title in (("heldout", "Held-out generated scenes"), (a.real_key, a.real_title)):
        if ds + "_scored" in reports:
            n = reports[ds + "_scored"]["model"].get("num_targets", "?")
            title = title.replace(" (focal track)", "")
            scored_section += (f"\n## {title}, every scored track (`--targets scored`, {n} tracks)\n\n" +
                               table([(label, reports[ds + "_scored"][s]) for s, label in SOURCES]) + "\n")
    md = f"""# Model card: `{os.path.basename(a.checkpoint)}`

Generated by `tools/model_card.py` from the run folder and `cogdrive eval --json` outputs;
the same numbers are in `{os.path.basename(a.out)}.json`{" (a `make test` check re-runs the Argoverse 2 part and compares)" if a.real_key == "av2" else ""}.

| | |
|---|---|
| file | `{os.path.basename(a.checkpoint)}`, {size_mb:.1f} MB, sha256 `{digest[:16]}…` |
| network | CogDrive, width {net['hidden']}, {net['heads']} heads, {net['encoder_layers']} encoder + {net['decoder_layers']} decoder layers, K = {net['modes']}, {config['features']['history_steps']} history / {net['future_steps']} future steps at 10 Hz |
| training | {training_row} |
| data | {n_train} generated scenes (seeds {seeds[0]}–{seeds[-1]}, {len(train_cfgs)} chunks, timing {train_cfgs[0]['timing']}, rare share {train_cfgs[0]['rare_share']}, layouts {', '.join(train_cfgs[0]['layouts'])}) |
| held-out | {held_cfg['num_scenes']} generated scenes, seed {held_cfg['seed']} (other seed: other simulations and other random geometry) |{val_row}

## Commands

```
{commands}
```

## Held-out generated scenes (focal track)

Summary (best of each column pair in bold; full metric sets per subset below):

{summary(reports['heldout'])}

{comparison(reports['heldout'])}

## {a.real_title}

{table([(label, reports[a.real_key][s]) for s, label in SOURCES])}
{scored_section}
## Resolved config

```json
{json.dumps(config, indent=1)}
```
"""
    for i, st in enumerate(stages[:-1]):
        md += f"""
Stage {i + 1}'s resolved config (`{st['config_path']}`):

```json
{json.dumps(st['config'], indent=1)}
```
"""
    if a.notes:
        md += "\n" + open(a.notes).read()
    tmp = a.out + ".md.tmp"
    with open(tmp, "w") as f:
        f.write(md)
    os.replace(tmp, a.out + ".md")
    print(f"model_card: wrote {a.out}.md and {a.out}.json")


if __name__ == "__main__":
    main()
