// cogdrive/sim/sumo_agents.h — the other agents of a generated scene driven by SUMO itself
// (`cogdrive sim --agents sumo`, issue 15), co-simulated with a `sumo` process through
// libtraci (SUMO's TraCI client, libsumo's API over a socket): a crash inside SUMO ends the
// run with an Error naming the scene and step, not the caller's process.
//
// Frames and units: SUMO's network frame is the generated scene's map frame; metres, seconds,
// m/s. One SUMO step = one scene step (0.1 s).
//
// How a run works:
//   1. The scene's SUMO setup is rebuilt from its origin (generate/scene_origin.h: the tags
//      seed, task, layout and the run's generate_config.json beside its shard):
//      generate::PrepareTask builds the network and writes the demand (drivers and rare
//      behaviours) exactly as the generator did, into a work folder removed afterwards.
//   2. A sumo process is started (generate::StartProcess) with the generator's command line
//      (generate::SumoArguments, without FCD output, plus a free TraCI port), connected to
//      (libtraci::Simulation::init) once it listens, and stepped to the scene's start step.
//      There every vehicle and person SUMO has must be within max_start_error_m of its
//      logged state (the log is SUMO's own FCD, smoothed over +-0.3 s), otherwise the run
//      fails naming the scene, the agent and the error: the rebuilt simulation is not the
//      one that made the scene (another generator version).
//   3. Every step t -> t + 1: the simulated ego (the scene's ego/focal SUMO vehicle; a track
//      "<id>#<n>" is SUMO vehicle <id>) is put at its pose at t + 1 with
//      Vehicle::moveToXY, keepRoute = 1 (mapped onto the nearest lane of its own
//      SUMO route, so it stays a vehicle on the network: followers brake for it through the
//      car-following model, lane changers and junction foes see it through the lane-change
//      and junction models; SUMO derives its speed from the distance moved), its length and
//      width set to the planner's box at the first step; then SUMO advances one step and
//      every other vehicle's and person's getPosition / getAngle / getSpeed, converted as
//      the FCD reader converts them (generate/sumo_run.h: front bumper -> box centre, SUMO
//      angle -> heading; no smoothing, it would need the future), is its state at t + 1.
//      So SUMO's agents react to the ego at t, as the idm agents do.
//   4. An agent of the scene that SUMO does not have at a step (not yet inserted, arrived,
//      teleported) replays its logged state there; the steps are counted (replayed_steps)
//      and agents never in SUMO during the run are replayed throughout (replay, with the
//      reason: "not in the log during the run" — gone before the start or arriving after
//      the last simulated step —, else "not in SUMO during the run"). SUMO vehicles that
//      are not tracks of the scene are not added to it.
//   The ego in SUMO: if SUMO removes it (its route ends), the others no longer see it.
//
// The sumo process is started here (stdout and stderr to its work folder) and connected
// to once it listens. SIGPIPE is set to ignored at the first run when it has its default
// action, so writing to a SUMO that died fails (an Error) instead of ending the process.
// libtraci sends every call to one current connection per process: a SumoAgents holds a
// process-wide mutex from construction to destruction, so co-simulated runs on several
// threads (e.g. a multi-threaded batch) run one after the other; the rest of a run (the
// predictor, the planner) is inside that lock too. A second SumoAgents on a thread that
// already holds one is refused (Error) instead of waiting for itself. Deterministic: the same
// scene, options and ego inputs give the same states (SUMO's --seed is the task's).
//
// Errors (cogdrive::Error, naming the scene): not a generated scene (InputError naming what
// is missing), no generate_config.json, netconvert failing, SUMO refusing the setup or a
// command, the ego not in SUMO at the start, the start check failing; "built without
// libsumo" when the build did not find it (SumoAvailable()).
#pragma once

#include <memory>
#include <string>

#include "cogdrive/core/scenario.h"

namespace cogdrive::sim {

struct AgentsSummary;
struct EgoView;

// The one field list of SumoOptions: X(type, name, default) per field.
#define COGDRIVE_SUMO_OPTION_FIELDS(X)                                                            \
  X(std::string, generate_config, "") /* the run's generate_config.json ("": beside the shard) */ \
  X(std::string, work_dir, "")        /* network + demand per run ("": the system temp folder) */ \
  X(double, max_start_error_m, 1.0)   /* SUMO vs the log at the start (smoothed log: <= 0.2 m) */

struct SumoOptions {
#define COGDRIVE_SUMO_FIELD(type, name, value) type name = value;
  COGDRIVE_SUMO_OPTION_FIELDS(COGDRIVE_SUMO_FIELD)
#undef COGDRIVE_SUMO_FIELD
  // f(name, value) for every field, in order (the resolved config).
  template <class F>
  void ForEachField(F&& f) const {
#define COGDRIVE_SUMO_FIELD(type, name, value) f(#name, name);
    COGDRIVE_SUMO_OPTION_FIELDS(COGDRIVE_SUMO_FIELD)
#undef COGDRIVE_SUMO_FIELD
  }
  // False with *why naming the field when a value is out of range.
  bool IsValid(std::string* why) const;
};

// True when the build linked libsumo.
bool SumoAvailable();

class SumoAgents {
 public:
  // Rebuilds and runs the scene's SUMO simulation to start_step (scene steps). Throws as above.
  SumoAgents(const Scenario& scenario, const std::string& ego_id, int start_step,
             const SumoOptions& options);
  ~SumoAgents();  // closes the simulation, removes the work folder, releases the lock
  SumoAgents(const SumoAgents&) = delete;
  SumoAgents& operator=(const SumoAgents&) = delete;

  // Every agent's state at t + 1 into `scene` (the run's live copy), the ego put at
  // `ego_next` (its pose at t + 1; nullptr: the ego is left to SUMO). Throws Error naming the
  // scene and step when SUMO fails.
  void Step(int t, const EgoView* ego_next, Scenario* scene);

  // policy "sumo"; reactive = agents SUMO drove at some step of the run so far (reactive_ids),
  // replay = the others, replayed_steps and start_error_m.
  void Summarise(AgentsSummary* summary) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cogdrive::sim
