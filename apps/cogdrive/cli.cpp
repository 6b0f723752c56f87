#include "cli.h"

#include "cogdrive/core/error.h"
#include "cogdrive/eval/evaluate.h"

namespace cogdrive::app {

void AddLoadOptions(CLI::App* cmd, io::LoadOptions* load) {
  cmd->add_flag("--strict", load->strict, "stop at the first bad scenario instead of skipping it");
  cmd->add_option("--map", load->interaction.map_path,
                  "INTERACTION: explicit Lanelet2 map (default: found from the dataset layout)");
}

// --route-modes / --route-threshold (predict::RouteCompletionOptions).
void AddRouteOptions(CLI::App* cmd, predict::RouteCompletionOptions* routes) {
  cmd->add_option("--route-modes", routes->modes,
                  "the predictor's M least probable modes per agent may be replaced by lane-following routes it has no mode for (default 0 = off; docs/MODEL.md section 11)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--route-threshold", routes->threshold_m,
                  "--route-modes: a route counts as missing when its endpoint is farther than this from every mode's, m (default 1)")
      ->check(CLI::NonNegativeNumber);
}

// --keep-parked: the forecast of cars that stood through their observed history beside the
// lanes made standing (predict/parked.h). eval: off unless given; plan and sim: on unless
// --no-keep-parked.
void AddParkedOption(CLI::App* cmd, bool* keep, bool closed_loop) {
  if (closed_loop)
    cmd->add_flag("--keep-parked,!--no-keep-parked", *keep,
                  "the planner's forecast keeps parked cars (standing through their history beside the lanes) standing (default on; predict/parked.h, docs/PLANNER.md *Parked cars stay parked*)");
  else
    cmd->add_flag("--keep-parked", *keep,
                  "the forecasts of parked cars (standing through their history beside the lanes) made standing, as the closed loop plans with them (default off: the predictor's own; predict/parked.h)");
}

CLI::App* AddInspectCommand(CLI::App& app, InspectOptions& inspect) {
  auto* inspect_cmd = app.add_subcommand("inspect", "summarise scenario files or folders");
  inspect_cmd->add_option("path", inspect.path, "scenario file or folder")->required();
  inspect_cmd->add_flag("--json", inspect.json, "one JSON object per scene, one per line");
  AddLoadOptions(inspect_cmd, &inspect.load);
  return inspect_cmd;
}

CLI::App* AddRenderCommand(CLI::App& app, RenderOptions& render) {
  auto* render_cmd = app.add_subcommand("render", "draw a scene to PNG");
  render_cmd->add_option("path", render.path, "scenario file or folder")->required();
  render_cmd->add_option("--out", render.out_png, "output PNG")->required();
  render_cmd->add_option("--t", render.step, "time step to draw (default: last observed)");
  render_cmd->add_option("--index", render.scene_index, "scene number within the source")
      ->check(CLI::NonNegativeNumber);
  render_cmd->add_option("--scenario", render.scenario_id, "scene id to draw");
  render_cmd->add_flag("--future", render.future, "draw the ground-truth future dashed");
  render_cmd->add_option("--half-width", render.half_width_m, "view half-width in metres")
      ->check(CLI::NonNegativeNumber);
  AddLoadOptions(render_cmd, &render.load);
  return render_cmd;
}

CLI::App* AddDemoCommand(CLI::App& app, DemoOptions& demo) {
  auto* demo_cmd = app.add_subcommand("demo", "closed-loop runs on built-in generated scenes and the real AV2 scenes");
  demo_cmd->add_option("--out", demo.out_dir, "output folder");
  demo_cmd->add_option("--data", demo.data_dir, "real data folder (default: the shared real data)");
  demo_cmd->add_option("--scenes", demo.num_scenes, "generated scenes (default 8, one per layout)")
      ->check(CLI::PositiveNumber);
  return demo_cmd;
}

CLI::App* AddGenerateCommand(CLI::App& app, GenerateFlags& flags) {
  generate::GenerateOptions& generate = flags.command.run;
  auto* generate_cmd = app.add_subcommand("generate", "interactive scenes from SUMO simulations, as shards");
  generate_cmd->add_option("--out", generate.out_dir, "output folder")->required();
  generate_cmd->add_option("--scenes", generate.num_scenes, "number of scenes")->check(CLI::PositiveNumber);
  generate_cmd->add_option("--seed", generate.seed, "random seed (same seed: byte-identical shards)");
  generate_cmd->add_option("--layouts", flags.layouts, "layouts to use (default all): four_way_priority four_way_rbl "
                                                 "t_priority t_rbl signalised roundabout highway_merge multi_lane")
      ->delimiter(',');
  generate_cmd->add_option("--timing", flags.timing, "av2 (5 s + 6 s) or interaction (1 s + 3 s)")
      ->check(CLI::IsMember({"av2", "interaction"}));
  generate_cmd->add_option("--rare-share", generate.rare_share, "share of scenes with a rare behaviour (0..1)")
      ->check(CLI::Range(0.0, 1.0));
  generate_cmd->add_option("--mode-threshold", generate.interaction.threshold_rad,
                           "interaction-mode threshold on the cumulative bearing change, rad");
  generate_cmd->add_option("--neighbors", generate.interaction.num_neighbors, "neighbours labelled per scene");
  generate_cmd->add_option("--threads", generate.num_threads, "worker threads (default: all cores)");
  generate_cmd->add_flag("--keep-work", generate.keep_work, "keep the SUMO work files under OUT/.work");
  generate_cmd->add_flag("!--no-progress", generate.progress, "no progress line on stderr");
  generate_cmd->add_option("--collision-share", generate.collision_share,
                           "share of scenes with a rare-behaviour collision, tagged collision=1 (0..rare share)")
      ->check(CLI::Range(0.0, 1.0));
  generate_cmd->add_option("--export", flags.export_format,
                           "also write OUT/interaction/ in this format: interaction (maps/*.osm + train/*_train.csv)")
      ->check(CLI::IsMember({"interaction"}));
  generate_cmd->add_option("--realism", flags.realism,
                           "track realism: none (the simulation as is) | av2 (tracker noise, late starts, occlusion "
                           "gaps, parked cars; docs/GENERATE.md)")
      ->check(CLI::IsMember({"none", "av2"}));
  generate_cmd->add_option("--lateral-offset", flags.lateral_offset_m,
                           "drivers keep off the lane centre: every vehicle and bicycle track moved across its "
                           "heading by a slowly varying offset of this sd, m (with or without --realism; docs/GENERATE.md)")
      ->check(CLI::NonNegativeNumber);
  generate_cmd->add_option("--part", generate.part, "across machines: run part I of --parts (tasks I, I + M, ...) into --out")
      ->check(CLI::NonNegativeNumber);
  generate_cmd->add_option("--parts", generate.parts, "number of parts (default 1: the whole run)")->check(CLI::PositiveNumber);
  generate_cmd->add_option("--tasks", generate.part_tasks, "split tasks 0..T-1 among the parts (default: from "
                                                           "--scenes, the layouts and the per-task cap; docs/DISTRIBUTED.md)")
      ->check(CLI::PositiveNumber);
  generate_cmd->add_option("--merge", flags.command.merge,
                           "combine these part folders (written with --part) into --out, as the unsplit run writes it");
  flags.cmd = generate_cmd;
  return generate_cmd;
}

const GenerateCommandOptions& ResolveGenerateFlags(GenerateFlags& flags) {
  generate::GenerateOptions& generate = flags.command.run;
  // The merge takes the run's options from the part folders.
  static const std::vector<std::string> generate_run_flags = {"--scenes", "--seed", "--layouts", "--timing", "--rare-share",
                                                       "--mode-threshold", "--neighbors", "--collision-share",
                                                       "--export", "--realism", "--lateral-offset", "--part", "--parts",
                                                       "--tasks"};
  if (!flags.command.merge.empty())
    for (const std::string& flag : generate_run_flags)
      if (flags.cmd->count(flag) > 0)
        throw ConfigError("--merge", "takes the run's options from the part folders: not with " + flag);
  if (generate.parts == 1 && (flags.cmd->count("--part") > 0 || flags.cmd->count("--tasks") > 0))
    throw ConfigError("--parts", "a split run needs --parts >= 2 (with --part and --tasks)");
  if (!flags.layouts.empty()) generate.layouts.clear();
  for (const auto& name : flags.layouts) {
    const auto kind = generate::ParseLayoutKind(name);
    if (!kind) throw ConfigError("--layouts", "unknown layout '" + name + "'");
    generate.layouts.push_back(*kind);
  }
  generate.timing = flags.timing == "av2" ? generate::Timing::kAv2 : generate::Timing::kInteraction;
  generate.export_interaction = flags.export_format == "interaction";
  if (flags.realism == "av2") generate.realism = generate::RealismOptions::Av2();
  if (flags.cmd->count("--lateral-offset") > 0) generate.realism.lateral_offset_m = flags.lateral_offset_m;
  return flags.command;
}

CLI::App* AddEvalCommand(CLI::App& app, EvalFlags& flags) {
  EvalCommandOptions& eval = flags.command;
  auto* eval_cmd = app.add_subcommand("eval", "score forecasts: minADE/minFDE/MR/brier-minFDE, joint metrics, breakdowns");
  eval_cmd->add_option("--data", eval.data, "scenario file or folder (not with --merge)");
  auto* eval_from = eval_cmd->add_option_group("forecasts", "where the forecasts come from");
  eval_from->add_option("--predictor", eval.predictor, "built-in predictor: constant-velocity | lane-following");
  eval_from->add_option("--predictions", eval.predictions, "predictions file: FILE.parquet an Argoverse 2 challenge submission, else JSON {scenario: {track: {probabilities, trajectories}}}");
  eval_from->add_option("--model", eval.model, "learned model checkpoint");
  eval_from->add_option("--merge", eval.merge, "the part files of a split run (--part-file): their report, as one run over every scene gives it");
  eval_from->require_option(1);
  AddRouteOptions(eval_cmd, &eval.routes);
  AddParkedOption(eval_cmd, &eval.parked.enabled, false);
  eval_cmd->add_option("--k", eval.eval.k, "modes of the multimodal metrics (default 6)")->check(CLI::PositiveNumber);
  eval_cmd->add_option("--save-predictions", eval.save_predictions, "also write the predictions: FILE.parquet as an Argoverse 2 challenge submission (probabilities normalised), else JSON");
  eval_cmd->add_option("--per-scene", eval.per_scene, "also write every scored scene's metrics, one JSON object per line");
  eval_cmd->add_option("--plot", eval.plot_dir, "also write DIR/calibration.png (reliability diagram, covariance coverage)");
  eval_cmd->add_option("--targets", flags.targets, "tracks scored on their own: focal (the benchmark) | scored | all")
      ->check(CLI::IsMember({"focal", "scored", "all"}));
  eval_cmd->add_flag("--json", eval.json, "one JSON object instead of a table");
  eval_cmd->add_option("--part", eval.eval.part, "across machines: score part I of --parts (scenes I, I + M, ... in load order)")
      ->check(CLI::NonNegativeNumber);
  eval_cmd->add_option("--parts", eval.eval.parts, "number of parts (default 1)")->check(CLI::PositiveNumber);
  eval_cmd->add_option("--part-file", eval.part_file, "with --parts: write this part's results for `eval --merge`");
  eval_cmd->add_flag("!--no-progress", eval.progress, "no progress lines on stderr");
  AddLoadOptions(eval_cmd, &eval.load);
#ifdef COGDRIVE_HAVE_TORCH
  eval_cmd->add_option("--device", flags.command.device, "--model: cpu | cuda");
  eval_cmd->add_option("--threads", flags.command.threads, "--model: CPU threads of a forward pass (default 2; 0 = torch's default)")
      ->check(CLI::NonNegativeNumber);
#endif
  return eval_cmd;
}

const EvalCommandOptions& ResolveEvalFlags(EvalFlags& flags) {
  flags.command.eval.targets = *eval::ParseEvalTargets(flags.targets);  // checked by IsMember
  return flags.command;
}

CLI::App* AddPlanCommand(CLI::App& app, PlanCommandOptions& plan) {
  auto* plan_cmd = app.add_subcommand("plan", "plan a trajectory tree for the ego at one step and draw it");
  plan_cmd->footer(
      "Exit status: 0 the planner ran: a plan, or a fallback (its status, verified or not, and\n"
      "what blocked the plan are printed); 3 no planning problem for this scene (the ego is not\n"
      "on a lane of the map, or its route has no corridor; named on stderr); 1 bad input or\n"
      "options (named on stderr); 2 command-line usage.");
  plan_cmd->add_option("scene", plan.path, "scenario file or folder (AV2: the scenario folder)")->required();
  plan_cmd->add_option("--t", plan.step, "observed step to plan from (default 49)")->check(CLI::NonNegativeNumber);
  plan_cmd->add_option("--ego", plan.ego_id, "ego track id (default: the scene's ego, AV2 \"AV\")");
  plan_cmd->add_option("--predictor", plan.predictor, "built-in predictor: constant-velocity | lane-following");
  plan_cmd->add_option("--model", plan.model, "learned model checkpoint (default: the shipped one when present, else --predictor lane-following)");
  AddRouteOptions(plan_cmd, &plan.routes);
  AddParkedOption(plan_cmd, &plan.keep_parked, true);
  plan_cmd->add_option("--target-speed", plan.target_speed_mps,
                       "desired speed, m/s (default: the ego's speed clamped to [3, the lane's limit], or to [8, 15] where the map has none)")
      ->check(CLI::NonNegativeNumber);
  plan_cmd->add_option("--out", plan.out_png, "draw the tree over the forecasts to this PNG");
  plan_cmd->add_option("--half-width", plan.half_width_m, "view half-width in metres")->check(CLI::NonNegativeNumber);
  plan_cmd->add_flag("--json", plan.json, "one JSON object instead of the summary line");
  plan_cmd->add_option("--config", plan.config, "JSON file whose \"planner\" section sets planner options (docs/SIM.md)");
  AddLoadOptions(plan_cmd, &plan.load);
  return plan_cmd;
}

CLI::App* AddSimCommand(CLI::App& app, SimCommandOptions& sim) {
  auto* sim_cmd = app.add_subcommand("sim", "closed-loop log-replay simulation: predict + plan every 0.1 s, metrics, pictures");
  // First: CLI11 runs the callbacks in the order the options are added, so the flags given
  // beside --config set their options after the file did. A bad file ends the parse (exit 1).
  sim_cmd->add_option_function<std::string>(
      "--config",
      [&sim](const std::string& path) {
        try {
          sim::ApplyConfigFile(path, &sim.batch.sim);
        } catch (const Error& e) {
          throw CLI::ValidationError(std::string("error: ") + e.what(), kExitError);
        }
      },
      "JSON file of planner / idm / sim options (docs/SIM.md; flags given beside it win)");
  sim_cmd->add_option("scenes", sim.batch.paths, "scenario files or folders (none with --merge)");
  sim_cmd->add_option("--ego", sim.batch.sim.ego_id, "ego track id (default: the scene's ego, else its focal agent)");
  sim_cmd->add_option("--start", sim.batch.sim.start_s, "ego control starts at this time, s (default 4.0)")
      ->check(CLI::NonNegativeNumber);
  sim_cmd->add_option("--duration", sim.batch.sim.duration_s, "closed-loop length, s (default 6.0)")->check(CLI::PositiveNumber);
  sim_cmd->add_option("--target-speed", sim.target_speed,
                      "desired speed, m/s: V, or PREFIX=V,...,*=V by scenario id (default: logged speed clamped to [3, the lane's limit], or to [8, 15] where the map has none)");
  sim_cmd->add_option("--route-source", sim.route_source,
                      "route when --route is not given: log (the logged ego's lanes at forks, its mission; default) | map (straightest successors)");
  sim_cmd->add_option("--agents", sim.agents,
                      "the other agents: log (replay; default) | idm (react to the ego: IDM+ along their lanes, pedestrians wait)"
                      " | sumo (generated scenes: SUMO drives them, co-simulated through libsumo; docs/SIM.md)")
      ->check(CLI::IsMember({"log", "idm", "sumo"}));
  sim_cmd->add_option("--sumo-config", sim.batch.sim.sumo.generate_config,
                      "--agents sumo: the scenes' generate_config.json (default: beside each scene's shard)");
  sim_cmd->add_option("--route", sim.batch.sim.route, "reference route as lane ids (default: nearest lane + successors)")
      ->delimiter(',');
  sim_cmd->add_option("--predictor", sim.predictors, "built-in predictor(s): lane-following | constant-velocity")
      ->delimiter(',');
  sim_cmd->add_option("--model", sim.model, "learned model checkpoint (default: the shipped one when present)");
  AddRouteOptions(sim_cmd, &sim.routes);
  AddParkedOption(sim_cmd, &sim.batch.sim.keep_parked, true);
  sim_cmd->add_option("--horizon", sim.batch.sim.planner.horizon_steps, "planning horizon in 0.1 s steps (default 50)")
      ->check(CLI::Range(11, 200));
  sim_cmd->add_option("--planner", sim.planners, "tree | single-mode (comma list runs each)")->delimiter(',');
  sim_cmd->add_option("--work-budget", sim.batch.sim.planner.work_budget_qp_iterations,
                      "planner budget per cycle in QP iterations: deterministic (default 200; 0 = none)")
      ->check(CLI::NonNegativeNumber);
  sim_cmd->add_option("--max-branches", sim.batch.sim.planner.max_branches,
                      "tree: at most this many branches, the most probable modes (default 3; the other modes constrain the root, which stays safe against every mode)")
      ->check(CLI::PositiveNumber);
  sim_cmd->add_option("--wall-budget", sim.batch.sim.planner.time_budget_s,
                      "wall-clock planner budget per cycle, s, as deployed (default 0 = none; results then depend on load)")
      ->check(CLI::NonNegativeNumber);
  sim_cmd->add_flag("--compare", sim.compare, "run the three standard variants (tree + learned, tree + baseline, single-mode)");
  sim_cmd->add_option("--out", sim.batch.out_dir, "output folder (default out/sim)");
  sim_cmd->add_option("--pictures", sim.batch.pictures, "snapshots + GIF for the first N scenes (default 8; 0 = none)")
      ->check(CLI::NonNegativeNumber);
  sim_cmd->add_option("--panels", sim.batch.picture.panels, "snapshots in the figure (default 4)")->check(CLI::Range(1, 12));
  sim_cmd->add_option("--frame-px", sim.batch.picture.frame_px, "animation frame side, px (default 640)")->check(CLI::Range(100, 4000));
  sim_cmd->add_option("--frame-every", sim.batch.picture.frame_every, "animate every n-th cycle (default 1)")->check(CLI::PositiveNumber);
  sim_cmd->add_flag("--resume", sim.batch.resume, "reuse the runs already in --out (metrics.json), run the rest");
  sim_cmd->add_option("--scenario", sim.batch.scenario_ids, "only these scene ids (comma list)")->delimiter(',');
  sim_cmd->add_option("--max-scenes", sim.batch.max_scenes, "at most this many scenes (0 = all)")->check(CLI::NonNegativeNumber);
  sim_cmd->add_flag("!--no-progress", sim.progress, "no progress lines on stderr");
  sim_cmd->add_option("--part", sim.batch.part, "across machines: run part I of --parts (scenes I, I + M, ... in load order)")
      ->check(CLI::NonNegativeNumber);
  sim_cmd->add_option("--parts", sim.batch.parts, "number of parts (default 1)")->check(CLI::PositiveNumber);
  sim_cmd->add_option("--merge", sim.merge, "combine these part folders (written with --part) into --out's summary");
  AddLoadOptions(sim_cmd, &sim.batch.load);
  return sim_cmd;
}

}  // namespace cogdrive::app
