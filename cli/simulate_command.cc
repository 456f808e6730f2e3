// `taxel simulate`: a SIMULATED data set of grasps by the Allegro hand with uSkin (the HGCN
// paper's 8 objects and 5 binary properties), written in the taxel-frames/1 layout
// (sim/dataset_writer.h) that cli/frame_dataset.h reads.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "cli/commands.h"
#include "sim/dataset_writer.h"
#include "sim/hand_kinematics.h"
#include "sim/skin_layout.h"

namespace taxel::cli {
namespace {

struct SimulateArgs {
  std::string out_dir;
  std::string sensor = "models/allegro_hand_uskin.sensor.pbtxt";
  std::string kinematics;
  std::string split = "trial";
  std::vector<std::string> objects;
  bool no_noise = false;
  sim::DatasetOptions options;
};

int RunSimulate(SimulateArgs& args) {
  sim::DatasetOptions& o = args.options;
  o.split = args.split == "frame" ? sim::SplitMode::kFrame : sim::SplitMode::kTrial;
  o.objects = args.objects;
  if (args.no_noise) o.sim.noise = sim::NoiseOptions{0, 0, 0, 0, 0};
  if (args.kinematics.empty()) {
    const char* shared = std::getenv("TAXEL_SHARED_DIR");
    if (shared == nullptr || *shared == '\0') {
      return ReportError(Status::Error(
          "--kinematics: expected the hand's kinematics JSON (allegro_hand_v4_right.json), found none: "
          "pass --kinematics PATH or set TAXEL_SHARED_DIR to the folder holding sensors/"));
    }
    args.kinematics = (std::filesystem::path(shared) / "sensors" / "allegro_hand_v4_right.json").string();
  }
  if (Status valid = sim::ValidateDatasetOptions(o); !valid.ok()) return ReportError(valid);
  // Refuse early, before simulating, if the folder is taken.
  std::error_code ec;
  if (!o.force && std::filesystem::is_directory(args.out_dir, ec) && !std::filesystem::is_empty(args.out_dir, ec)) {
    return ReportError(Status::Error(args.out_dir +
                                     ": expected a new or empty folder, found one with files (pass --force to replace it)"));
  }
  const auto start = std::chrono::steady_clock::now();
  auto hand = sim::HandKinematics::Load(args.kinematics);
  if (!hand.ok()) return ReportError(hand.status().WithContext("--kinematics"));
  if (!std::filesystem::exists(args.sensor, ec)) {
    return ReportError(Status::Error("--sensor: expected the hand's sensor file, found nothing at " + args.sensor +
                                     " (a relative path is taken from the working directory: run from the "
                                     "project folder or pass --sensor PATH)"));
  }
  auto sensor = sim::LoadSensorFile(args.sensor);
  if (!sensor.ok()) return ReportError(sensor.status().WithContext("--sensor"));
  auto skin = sim::SkinLayout::Build(*sensor, *hand);
  if (!skin.ok()) return ReportError(skin.status().WithContext(args.sensor));
  o.sensor_path = args.sensor;
  o.sensor_name = sensor->name;
  o.kinematics_path = args.kinematics;
  auto summary = sim::WriteSimulatedDataset(args.out_dir, o, *hand, *skin);
  if (!summary.ok()) return ReportError(summary.status());
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  // Noise-free statistics: mean normal force per taxel and frame, and per taxel in contact.
  std::printf("%-22s %7s %7s %12s %12s %10s %10s\n", "object", "train", "test", "normal N", "in contact N",
              "contact %", "untouched");
  for (const sim::ObjectSummary& s : summary->objects) {
    std::printf("%-22s %7lld %7lld %12.4f %12.4f %10.2f %10d\n", s.name.c_str(), static_cast<long long>(s.train_frames),
                static_cast<long long>(s.test_frames), s.mean_normal_n,
                s.contact_fraction > 0 ? s.mean_normal_n / s.contact_fraction : 0.0, 100 * s.contact_fraction,
                s.untouched_trials);
  }
  std::printf("%s: SIMULATED data, %lld train frames (%d files), %lld test frames (%d files), split by %s, "
              "seed %llu, %.1f s\n",
              args.out_dir.c_str(), static_cast<long long>(summary->train_frames), summary->train_files,
              static_cast<long long>(summary->test_frames), summary->test_files, args.split.c_str(),
              static_cast<unsigned long long>(o.sim.seed), seconds);
  return 0;
}

}  // namespace

void AddSimulateCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<SimulateArgs>();
  sim::DatasetOptions& o = args->options;
  CLI::App* cmd = app.add_subcommand(
      "simulate",
      "Write a SIMULATED grasp data set (Allegro hand with uSkin, 8 objects, 5 binary properties) "
      "as OUT_DIR/dataset.json, train/ and test/ safetensors files");
  cmd->add_option("out_dir", args->out_dir, "Folder to write (new or empty; --force replaces it)")->required();
  cmd->add_option("--seed", o.sim.seed, "Random seed: the same seed gives the same bytes")
      ->required()
      ->check([](const std::string& text) {
        return text.find_first_not_of("0123456789") == std::string::npos
                   ? std::string()
                   : "expected a non-negative integer, found '" + text + "'";
      });
  cmd->add_option("--trials-per-object", o.trials_per_object, "Grasps per object")->capture_default_str();
  cmd->add_option("--frames", o.sim.frames, "Frames per grasp (100 Hz, from the first contact)")->capture_default_str();
  cmd->add_option("--split", args->split, "trial: whole grasps go to train or test (the honest split); "
                                          "frame: every grasp's frames are shuffled between them")
      ->check(CLI::IsMember({"trial", "frame"}))
      ->capture_default_str();
  cmd->add_option("--test-fraction", o.test_fraction, "Share of trials (or frames) for test")->capture_default_str();
  cmd->add_option("--objects", args->objects, "Only these objects (comma-separated names)")->delimiter(',');
  cmd->add_option("--sensor", args->sensor, "The hand's sensor file")->capture_default_str();
  cmd->add_option("--kinematics", args->kinematics,
                  "The hand's kinematics JSON (default $TAXEL_SHARED_DIR/sensors/allegro_hand_v4_right.json)");
  cmd->add_flag("--force", o.force, "Replace an existing non-empty OUT_DIR");
  // Sensor noise.
  sim::NoiseOptions& n = o.sim.noise;
  cmd->add_option("--noise", n.noise_n, "Per-frame Gaussian noise per taxel and axis (sigma, N)")->capture_default_str();
  cmd->add_option("--patch-offset", n.patch_offset_n, "Per-trial offset per patch and axis (sigma, N)")->capture_default_str();
  cmd->add_option("--taxel-offset", n.taxel_offset_n, "Per-trial offset per taxel and axis (sigma, N)")->capture_default_str();
  cmd->add_option("--drift", n.drift_n, "Per-patch random-walk drift, step per frame per axis (sigma, N)")->capture_default_str();
  cmd->add_option("--joint-noise", n.joint_noise_rad, "Per-frame joint-angle noise (sigma, rad)")->capture_default_str();
  cmd->add_flag("--no-noise", args->no_noise, "No noise, offsets or drift (the five options above set to 0)");
  // Object pose.
  sim::PoseOptions& p = o.sim.pose;
  cmd->add_option("--pose-offset-mm", p.offset_mm, "Object centre jitter along y and z (uniform +-, mm)")->capture_default_str();
  cmd->add_option("--gap-min-mm", p.gap_min_mm, "Closest gap between object and palm, low end (mm; < 0 presses)")->capture_default_str();
  cmd->add_option("--gap-max-mm", p.gap_max_mm, "Closest gap between object and palm, high end (mm)")->capture_default_str();
  cmd->add_option("--rotation-deg", p.rotation_deg, "Rotation about the palm normal (uniform +-, deg; half of it about z)")->capture_default_str();
  cmd->add_option("--tilt-deg", p.tilt_deg, "Rotation about the object's long axis (uniform +-, deg)")->capture_default_str();
  cmd->add_option("--size-jitter", p.size_jitter, "Per-dimension size jitter (uniform +- fraction)")->capture_default_str();
  // Grasp and contact.
  sim::GraspOptions& g = o.sim.grasp;
  cmd->add_option("--close-time", g.close_time_s, "Seconds from the open to the closed pose")->capture_default_str();
  cmd->add_option("--stop-force", g.stop_force_n, "Normal force on a joint's taxels that stops it (N)")->capture_default_str();
  cmd->add_option("--grip-force", g.grip_force_n, "Normal force on a joint's taxels at which it holds (N)")->capture_default_str();
  cmd->add_option("--squeeze-rate", g.squeeze_rate, "Joint speed between --stop-force and --grip-force (rad/s)")->capture_default_str();
  cmd->add_option("--spread", g.spread, "Fraction of a reading added to each grid neighbour")->capture_default_str();
  cmd->add_option("--tangential-stiffness", g.tangential_stiffness, "Shear spring per taxel (N/m)")->capture_default_str();
  cmd->callback([args, &exit_code] { exit_code = RunSimulate(*args); });
}

}  // namespace taxel::cli
