// depaint: train, evaluate and plot decentralized safe multi-agent policies.
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <iostream>

#include <CLI/CLI.hpp>

#include "algo/learner.hpp"
#include "cli/validators.hpp"

#include "cli/commands.hpp"
#include "cli/rollout.hpp"
#include "cli/sweep.hpp"
#include "env/registry.hpp"
#include "io/config.hpp"
#include "io/plot.hpp"
#include "util/build_info.hpp"

namespace {

// Every registered task's controllers for --help: "cooperative_navigation: landmark; ...".
std::string controllers_text() {
  std::string text;
  for (const auto& name : depaint::env::task_names()) {
    std::string names;
    for (const auto& c : depaint::env::find_task(name).controllers) names += (names.empty() ? "" : ", ") + c.name;
    if (!names.empty()) text += (text.empty() ? "" : "; ") + name + ": " + names;
  }
  return text;
}

int run_command(int argc, char** argv);

}  // namespace

// Output that could not be written (a full disk behind stdout, a closed pipe)
// is a failure too: the exit code says so, stderr says why.
int main(int argc, char** argv) {
  const int rc = run_command(argc, argv);
  std::cout.flush();
  if (!std::cout || std::fflush(stdout) != 0 || std::ferror(stdout)) {
    std::cerr << "error: cannot write to standard output: " << std::strerror(errno) << "\n";
    return rc != 0 ? rc : depaint::cli::kExitRuntime;
  }
  return rc;
}

namespace {

int run_command(int argc, char** argv) {
  using namespace depaint;
  CLI::App app{"DePAint: decentralized safe multi-agent RL with peak and average constraints"};
  app.require_subcommand(1);
  app.set_version_flag("--version", util::build_line(), "print the version, git commit and build type, and exit");

  cli::TrainArgs train;
  std::string train_help = "train a team (algorithm =";  // the learners registered in this build
  for (const std::string& name : algo::learner_names()) {
    if (train_help.back() != '=') train_help += " |";
    train_help += " ";
    train_help += name;
  }
  train_help += ")";
  auto* train_cmd = app.add_subcommand("train", train_help);
  train_cmd->add_option("--config", train.config_path, "TOML config (default: built-in paper defaults)")
      ->check(CLI::ExistingFile);
  train_cmd->add_option("--out", train.out_dir, "output folder")->capture_default_str();
  train_cmd->add_option("--set", train.overrides, "override a config key: key=value (repeatable)");
  train_cmd->add_flag("--quiet", train.quiet, "no progress bar");
  train_cmd->add_flag("!--no-plot", train.plot, "do not write curves.png");
  std::string backend;
  train_cmd->add_option("--backend", backend,
                        "communication backend, overrides the config: in_process | mpi "
                        "(mpi: under `mpirun -n <agents>`, docs/mpi.md)");
  train_cmd->add_option("--resume", train.resume_dir,
                        "continue the run in DIR from the latest iteration every agent has a checkpoint of, "
                        "with DIR's own settings (outputs stay in DIR; raise iterations to extend a finished run)");
  train_cmd->add_flag("--force", train.force, "replace the run already in --out (without it, that is an error)");
  train_cmd->add_flag("--private-metrics", train.private_metrics,
                      "mpi: gather nothing for logging; each rank writes only its own metrics.rank<i>.csv");
  train_cmd->add_option("--audit", train.audit_dir, "mpi, for tests: each rank lists every message it sends in DIR");

  cli::EvalArgs eval;
  auto* eval_cmd = app.add_subcommand("eval", "evaluate a saved policy");
  auto* eval_policy = eval_cmd->add_option("--policy", eval.policy_path, "policy.bin from a training run");
  auto* eval_controller = eval_cmd->add_option(
      "--controller", eval.controller,
      "instead of --policy: a reference team, random or the task's controller (" + controllers_text() + ")");
  eval_policy->excludes(eval_controller);
  eval_cmd->add_option("--config", eval.config_path, "--controller: TOML config naming the task")
      ->check(CLI::ExistingFile)
      ->needs(eval_controller);
  eval_cmd->add_option("--set", eval.overrides, "--controller: override a config key (KEY=VALUE), repeatable")
      ->needs(eval_controller);
  eval_cmd->add_option("--episodes", eval.episodes, "episodes")->capture_default_str()->check(cli::positive_count());
  eval_cmd->add_option("--seed", eval.seed, "seed of the evaluation episodes")->capture_default_str();
  eval_cmd
      ->add_option("--actions", eval.actions,
                   "--policy, DePAint: sample actions from the policies or take their mode (default: the run's "
                   "depaint.eval_actions)")
      ->check(CLI::IsMember({"sample", "mode"}))
      ->excludes(eval_controller);
  eval_cmd
      ->add_option("--reward-mode", eval.reward_mode,
                   "--policy: score the team under this env.reward_mode instead of its run's (the layout of what "
                   "the agents see is the same in every mode; --controller: --set env.reward_mode=...)")
      ->check(CLI::IsMember({"dense", "sparse", "delayed"}))
      ->excludes(eval_controller);
  eval_cmd
      ->add_option("--peak-penalty", eval.peak_penalty,
                   "--policy: score the constraint violation with this peak penalty M instead of its run's (the "
                   "policy, its actions and every other figure stay the same; --controller: --set peak_penalty=...)")
      ->check(CLI::NonNegativeNumber)
      ->excludes(eval_controller);
  eval_cmd->add_flag("--json", eval.json, "print JSON");

  std::vector<std::string> plot_dirs;
  std::string plot_out = "curves.png";
  io::PlotOptions plot_options;
  auto* plot_cmd = app.add_subcommand("plot", "learning curves of one or more runs (DIR or LABEL=DIR) into a PNG");
  plot_cmd->add_option("dirs", plot_dirs, "run folders")->required();
  plot_cmd->add_option("--out", plot_out, "picture to write: .png, .pdf or .svg")->capture_default_str();
  plot_cmd->add_option("--title", plot_options.title, "figure title");
  plot_cmd->add_option("--smooth", plot_options.smooth, "moving-average window (iterations)")
      ->capture_default_str()
      ->check(cli::positive_count());

  auto* keys_cmd = app.add_subcommand("config-keys", "list every config key with its default");
  bool keys_markdown = false;
  keys_cmd->add_flag("--markdown", keys_markdown, "as the table of docs/config.md (which is this output)");

  cli::VizArgs viz;  // rollout, render
  cli::add_viz_commands(app, viz);
  cli::SweepArgs sweep;  // sweep, report
  cli::add_sweep_commands(app, sweep);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : cli::kExitBadInput;
  }
  try {
    if (!backend.empty()) train.overrides.push_back("backend=" + backend);  // last --set wins, so this does
    if (!train.resume_dir.empty()) {
      if (train_cmd->count("--out") > 0 && train.out_dir != train.resume_dir)
        throw io::ConfigError("--resume DIR continues the run in DIR; drop --out or make it the same folder");
      train.out_dir = train.resume_dir;
    }
    if (*train_cmd) return cli::run_train(train);
    if (*eval_cmd) return cli::run_eval(eval);
    if (cli::viz_command_selected(viz)) return cli::run_viz_command(viz);
    if (cli::sweep_command_selected(sweep)) return cli::run_sweep_command(sweep);
    if (*plot_cmd) {
      io::plot_runs(plot_dirs, plot_out, plot_options);
      std::cout << plot_out << "\n";
      return 0;
    }
    if (*keys_cmd && keys_markdown) {
      const auto cell = [](std::string text) {  // a table cell: '|' escaped
        for (std::size_t at = text.find('|'); at != std::string::npos; at = text.find('|', at + 2))
          text.insert(at, "\\");
        return text;
      };
      std::cout << "| key | alias | type | default | meaning |\n| --- | --- | --- | --- | --- |\n";
      for (const auto& k : io::config_reference())
        std::cout << "| `" << k.key << "` | " << (k.alias.empty() ? "" : "`" + k.alias + "`") << " | " << cell(k.type)
                  << " | `" << k.default_value << "` | " << cell(k.meaning) << " |\n";
      return 0;
    }
    if (*keys_cmd) {
      for (const auto& k : io::config_reference())
        std::cout << k.key << (k.alias.empty() ? "" : " (" + k.alias + ")") << " : " << k.type << " = "
                  << k.default_value << "  # " << k.meaning << "\n";
      return 0;
    }
  } catch (const io::ConfigError& e) {
    std::cerr << "error: " << e.what() << "\n";
    return cli::kExitBadInput;
  } catch (const std::invalid_argument& e) {
    std::cerr << "error: " << e.what() << "\n";
    return cli::kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return cli::kExitRuntime;
  }
  return 0;
}

}  // namespace
