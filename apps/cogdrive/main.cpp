// cogdrive — command-line front end. A thin layer over the libraries: every subcommand is a
// function in commands.h, its flags are bound in cli.h.
#include <iostream>

#include <CLI/CLI.hpp>

#include "cli.h"
#include "commands.h"
#include "cogdrive/core/error.h"

int main(int argc, char** argv) {
  namespace app = cogdrive::app;
  CLI::App cli{"CogDrive: cognition-driven multimodal prediction-planning fusion"};
  cli.require_subcommand(1);
  app::InspectOptions inspect;
  app::RenderOptions render;
  app::DemoOptions demo;
  app::GenerateFlags generate;
  app::EvalFlags eval;
  app::PlanCommandOptions plan;
  app::SimCommandOptions sim;
  CLI::App* inspect_cmd = app::AddInspectCommand(cli, inspect);
  CLI::App* render_cmd = app::AddRenderCommand(cli, render);
  CLI::App* demo_cmd = app::AddDemoCommand(cli, demo);
  CLI::App* generate_cmd = app::AddGenerateCommand(cli, generate);
  CLI::App* eval_cmd = app::AddEvalCommand(cli, eval);
  CLI::App* plan_cmd = app::AddPlanCommand(cli, plan);
  CLI::App* sim_cmd = app::AddSimCommand(cli, sim);
#ifdef COGDRIVE_HAVE_TORCH
  app::TrainFlags train;
  app::PredictFlags predict;
  CLI::App* train_cmd = app::AddTrainCommand(cli, train);
  CLI::App* predict_cmd = app::AddPredictCommand(cli, predict);
  cogdrive::model::RegisterModelPredictor();
#endif

  CLI11_PARSE(cli, argc, argv);
  try {
    if (*inspect_cmd) return app::Inspect(inspect, std::cout, std::cerr);
    if (*render_cmd) return app::Render(render, std::cout, std::cerr);
    if (*eval_cmd) return app::Eval(app::ResolveEvalFlags(eval), std::cout, std::cerr);
    if (*generate_cmd) return app::Generate(app::ResolveGenerateFlags(generate), std::cout, std::cerr);
    if (*demo_cmd) return app::Demo(demo, std::cout, std::cerr);
    if (*plan_cmd) return app::Plan(plan, std::cout, std::cerr);
    if (*sim_cmd) return app::Sim(sim, std::cout, std::cerr);
#ifdef COGDRIVE_HAVE_TORCH
    if (*train_cmd) return app::RunTrain(train, argc, argv);
    if (*predict_cmd) return app::Predict(predict.command, std::cout, std::cerr);
#endif
  } catch (const cogdrive::Error& e) {
    std::cerr << "error: " << e.what() << "\n";
    return app::kExitError;
  } catch (const std::exception& e) {
    std::cerr << "error: unexpected: " << e.what() << "\n";
    return app::kExitError;
  }
  return app::kExitError;
}
