// `taxel sweep`: the options of runs::RunSweep, its progress lines and its summary table.
#include <cstdio>
#include <filesystem>

#include "cli/commands.h"
#include "training_runs/sweep.h"

namespace taxel::cli {

void AddSweepCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<runs::SweepRequest>();
  CLI::App* cmd = app.add_subcommand("sweep", "Train a model over compression configurations, with and without tdBN, and seeds");
  cmd->add_option("model", args->model, "Model file with a temporal_max_pool layer (e.g. models/sgcn_objects.pbtxt)")
      ->required();
  cmd->add_option("--data", args->data, "Folder with train/ and test/ sample folders")->required();
  cmd->add_option("-o,--out", args->out, "Output folder: one subfolder per run, and summary.md");
  cmd->add_option("--configs", args->configs, "Window-stride pairs (default: the paper's Table 1)")->delimiter(',');
  cmd->add_option("--tdbn", args->tdbn, "With tdBN (on), without (off), or both")
      ->delimiter(',')
      ->check(CLI::IsMember({"on", "off"}));
  cmd->add_option("--seeds", args->seeds, "Seeds per configuration (seed, seed + 1, ...)")->check(CLI::Range(1u, 1000u));
  cmd->add_option("-j,--jobs", args->jobs, "Runs trained at once (each on one thread)")->check(CLI::Range(1u, 256u));
  AddTrainOptions(*cmd, args->common);
  cmd->callback([args, &exit_code] {
    auto tables = runs::RunSweep(*args, [](const std::string& line) {
      std::printf("%s\n", line.c_str());
      std::fflush(stdout);
    });
    if (!tables.ok()) {
      exit_code = ReportError(tables.status());
      return;
    }
    std::printf("%s\nwrote %s\n", tables->c_str(), (std::filesystem::path(args->out) / "summary.md").string().c_str());
    exit_code = 0;
  });
}

}  // namespace taxel::cli
