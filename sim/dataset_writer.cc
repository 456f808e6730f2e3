#include "sim/dataset_writer.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <numeric>
#include <set>
#include <string>

#include "data/frame_format.h"
#include "sim/random.h"
#include "support/tensor_io.h"

namespace taxel::sim {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;

constexpr int kMaxTrials = 1000;
constexpr int64_t kMaxTotalFrames = 500000;  // 2325 floats each: below the readers' 2^31
constexpr uint64_t kSplitKey = 0x73706c6974ull;  // "split"

const char* kDescription =
    "SIMULATED grasps, written by `taxel simulate` (not recorded data): an Allegro hand v4 "
    "(right) covered in 384 uSkin taxels (models/allegro_hand_uskin.sensor.pbtxt) closes its "
    "fingers on one of the 8 objects of the HGCN paper's Table I, modelled as simple "
    "signed-distance shapes placed at a random pose in front of the palm. Per frame (100 Hz, "
    "from the first contact): the 16 joint angles, every taxel's position by forward kinematics "
    "and its 3-axis reading [shear_u, shear_v, normal] from a Hertz-like normal force and "
    "Coulomb-limited shear, with per-patch offsets, drift and noise. Labels are the 5 binary "
    "geometric properties of the object. See leaves_out for what the simulation does not model.";

const std::vector<std::string>& LeavesOut() {
  static const std::vector<std::string> list = {
      "object dynamics: the object is fixed in space; it does not move, turn, slip or fall",
      "gravity and the forces needed to hold the object: fingers stop on a force threshold",
      "deformation of soft objects beyond a per-object contact stiffness (the sponge is only softer)",
      "the hand's compliance, control and motor torques: joints follow a planned closing trajectory",
      "contacts on links without skin other than stopping the joint, and the hand touching itself",
      "magnetic cross-talk between taxels beyond a fixed spread to grid neighbours",
      "hysteresis, creep and saturation of the skin",
      "temperature effects other than a random-walk drift per patch",
      "the real uSkin's units and calibration: readings are simulated newtons",
      "the real objects' exact shapes, sizes and materials: simple shapes of approximate size",
  };
  return list;
}

std::string TrialFileName(const std::string& object, int trial, int trials) {
  int width = 2;
  for (int n = trials - 1; n >= 100; n /= 10) ++width;
  std::string number = std::to_string(trial);
  if (static_cast<int>(number.size()) < width) number.insert(0, width - number.size(), '0');
  return object + "_t" + number + ".safetensors";
}

int CountFor(double fraction, int n) {
  return std::clamp(static_cast<int>(std::lround(fraction * n)), 1, n - 1);
}

// First `count` of a seeded shuffle of 0..n-1, sorted.
std::vector<int> Draw(uint64_t stream, int n, int count) {
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  Rng rng(stream);
  for (int i = n - 1; i > 0; --i) std::swap(order[i], order[rng.Below(static_cast<uint64_t>(i) + 1)]);
  order.resize(count);
  std::sort(order.begin(), order.end());
  return order;
}

std::string LabelText(const std::array<int, kNumProperties>& labels) {
  std::string s;
  for (int k = 0; k < kNumProperties; ++k) s += (k ? "," : "") + std::to_string(labels[k]);
  return s;
}

// The frames `which` of a trial as the file's tensors.
std::map<std::string, FloatTensor> TrialTensors(const TrialResult& r, const std::vector<int>& which) {
  const int64_t f = static_cast<int64_t>(which.size());
  const int64_t n = r.num_taxels;
  std::map<std::string, FloatTensor> t;
  FloatTensor& tactile = t["tactile"];
  FloatTensor& positions = t["positions"];
  FloatTensor& joints = t["joints"];
  FloatTensor& labels = t[data::frames::kLabelsField];
  tactile.shape = positions.shape = {f, n, 3};
  joints.shape = {f, 16};
  labels.shape = {f, kNumProperties};
  for (int frame : which) {
    const size_t per = static_cast<size_t>(n) * 3;
    for (size_t i = frame * per; i < (frame + 1) * per; ++i) {
      tactile.data.push_back(static_cast<float>(r.tactile[i] / kReadingUnitNewtons));
      positions.data.push_back(static_cast<float>(r.positions[i] / kPositionUnitMetres));
    }
    joints.data.insert(joints.data.end(), r.joints.begin() + frame * 16, r.joints.begin() + (frame + 1) * 16);
    for (int label : r.labels) labels.data.push_back(static_cast<float>(label));
  }
  return t;
}

std::string FrameList(const std::vector<int>& which) {
  std::string s;
  for (size_t i = 0; i < which.size(); ++i) s += (i ? "," : "") + std::to_string(which[i]);
  return s;
}

json Vec(const Vec3& v) { return json::array({v.x, v.y, v.z}); }

json GeneratorJson(const DatasetOptions& o, const std::vector<std::string>& objects) {
  const SimOptions& s = o.sim;
  json g = json::object();
  g["program"] = "taxel simulate";
  g["version"] = "taxel 0.1.0";
  g["seed"] = s.seed;
  g["trials_per_object"] = o.trials_per_object;
  g["frames_per_trial"] = s.frames;
  g["rate_hz"] = s.rate_hz;
  g["split"] = o.split == SplitMode::kTrial ? "trial" : "frame";
  g["test_fraction"] = o.test_fraction;
  g["objects"] = objects;
  g["sensor"] = o.sensor_path;
  g["sensor_name"] = o.sensor_name;
  g["kinematics"] = o.kinematics_path;
  g["recording"] = "starts at the first frame in which any taxel's noise-free normal force exceeds "
                   "grasp.contact_force_n (or one second after the fingers would have closed, if "
                   "nothing is touched); frames then follow at rate_hz";
  g["noise"] = {{"noise_n", s.noise.noise_n},
                {"patch_offset_n", s.noise.patch_offset_n},
                {"taxel_offset_n", s.noise.taxel_offset_n},
                {"drift_n", s.noise.drift_n},
                {"joint_noise_rad", s.noise.joint_noise_rad}};
  g["pose"] = {{"offset_mm", s.pose.offset_mm},       {"gap_min_mm", s.pose.gap_min_mm},
               {"gap_max_mm", s.pose.gap_max_mm},     {"rotation_deg", s.pose.rotation_deg},
               {"tilt_deg", s.pose.tilt_deg},         {"size_jitter", s.pose.size_jitter}};
  g["grasp"] = {{"close_time_s", s.grasp.close_time_s},
                {"stop_force_n", s.grasp.stop_force_n},
                {"grip_force_n", s.grasp.grip_force_n},
                {"squeeze_rate", s.grasp.squeeze_rate},
                {"max_penetration_mm", s.grasp.max_penetration_mm},
                {"tangential_stiffness", s.grasp.tangential_stiffness},
                {"spread", s.grasp.spread},
                {"contact_force_n", s.grasp.contact_force_n},
                {"substeps", s.grasp.substeps}};
  return g;
}

json FieldsJson(int taxels) {
  return {
      {"tactile", {{"shape", {taxels, 3}}, {"units", "0.1 N (simulated sensor units: a reading of 1 is 0.1 N)"},
                   {"what", "per taxel [shear_u, shear_v, normal]: the force the object applies, in "
                            "the taxel's frame (n outward normal, u along the patch rows, v = n x u), "
                            "normal positive when pressed; plus offsets, drift and noise"}}},
      {"positions", {{"shape", {taxels, 3}}, {"units", "0.1 m (a position of 1 is 10 cm)"},
                     {"what", "every taxel's position in the palm frame, by forward kinematics of the "
                              "recorded joint angles"}}},
      {"joints", {{"shape", {16}}, {"units", "rad"},
                  {"what", "joint angles in the Allegro driver order (index 0-3, middle 4-7, ring "
                           "8-11, thumb 12-15), with encoder noise"}}},
      {"labels", {{"shape", {kNumProperties}}, {"units", "0/1"},
                  {"what", "the object's properties, in the order of `properties`"}}},
  };
}

// Removes a folder on scope exit unless released.
class RemoveOnExit {
 public:
  explicit RemoveOnExit(fs::path path) : path_(std::move(path)) {}
  ~RemoveOnExit() {
    if (!path_.empty()) {
      std::error_code ignored;
      fs::remove_all(path_, ignored);
    }
  }
  void Release() { path_.clear(); }

 private:
  fs::path path_;
};

Status FsError(const std::string& what, const fs::path& path, const std::error_code& ec) {
  return Status::Error(path.string() + ": cannot " + what + " (" + ec.message() + ")");
}

}  // namespace

std::vector<int> TestTrials(uint64_t seed, const std::string& object, int trials, double test_fraction) {
  if (trials < 2) return {};
  return Draw(MixKeys(seed, HashName(object), kSplitKey), trials, CountFor(test_fraction, trials));
}

Status ValidateDatasetOptions(const DatasetOptions& o) {
  TAXEL_RETURN_IF_ERROR(ValidateSimOptions(o.sim));
  if (o.trials_per_object < 1 || o.trials_per_object > kMaxTrials) {
    return Status::Error("option --trials-per-object: expected 1.." + std::to_string(kMaxTrials) + ", found " +
                         std::to_string(o.trials_per_object));
  }
  if (o.split == SplitMode::kTrial && o.trials_per_object < 2) {
    return Status::Error("option --trials-per-object: split by trial needs at least 2 trials per object "
                         "(one for test), found " + std::to_string(o.trials_per_object));
  }
  if (o.split == SplitMode::kFrame && o.sim.frames < 2) {
    return Status::Error("option --frames: split by frame needs at least 2 frames per trial, found " +
                         std::to_string(o.sim.frames));
  }
  if (!(o.test_fraction > 0 && o.test_fraction < 1)) {
    return Status::Error("option --test-fraction: expected a value in (0, 1), found " + std::to_string(o.test_fraction));
  }
  std::set<std::string> seen;
  for (const std::string& name : o.objects) {
    if (FindObject(name) < 0) {
      std::string known;
      for (const GraspObject& obj : StandardObjects()) known += (known.empty() ? "" : ", ") + obj.name;
      return Status::Error("option --objects: unknown object '" + name + "' (expected one of " + known + ")");
    }
    if (!seen.insert(name).second) return Status::Error("option --objects: '" + name + "' is listed twice");
  }
  const int64_t objects = o.objects.empty() ? static_cast<int64_t>(StandardObjects().size()) : o.objects.size();
  const int64_t total = objects * o.trials_per_object * o.sim.frames;
  if (total > kMaxTotalFrames) {
    return Status::Error("options --trials-per-object and --frames: expected at most " + std::to_string(kMaxTotalFrames) +
                         " frames in all, found " + std::to_string(objects) + " objects x " +
                         std::to_string(o.trials_per_object) + " trials x " + std::to_string(o.sim.frames) +
                         " frames = " + std::to_string(total));
  }
  return Status::Ok();
}

Expected<DatasetSummary> WriteSimulatedDataset(const std::string& out_dir, const DatasetOptions& o,
                                               const HandKinematics& hand, const SkinLayout& skin) {
  TAXEL_RETURN_IF_ERROR(ValidateDatasetOptions(o));
  TAXEL_ASSIGN_OR_RETURN(GraspSimulator simulator, GraspSimulator::Create(hand, skin, o.sim));

  fs::path out = fs::path(out_dir).lexically_normal();
  if (out.has_filename() == false) out = out.parent_path();  // "dir/" -> "dir"
  if (out.empty() || out.filename() == "." || out.filename() == "..") {
    return Status::Error(out_dir + ": expected a folder name to write the data set to");
  }
  std::error_code ec;
  const bool exists = fs::exists(out, ec);
  if (exists) {
    if (!fs::is_directory(out, ec)) return Status::Error(out.string() + ": exists and is not a folder");
    if (!fs::is_empty(out, ec) && !o.force) {
      return Status::Error(out.string() + ": expected a new or empty folder, found one with files (pass --force to replace it)");
    }
  }
  fs::path parent = out.parent_path();
  if (parent.empty()) parent = ".";
  fs::create_directories(parent, ec);
  if (ec) return FsError("create the folder", parent, ec);
  const std::string pid = std::to_string(::getpid());
  const fs::path tmp = parent / ("." + out.filename().string() + ".tmp-" + pid);
  fs::remove_all(tmp, ec);
  RemoveOnExit cleanup(tmp);
  for (const char* sub : {data::frames::kTrainDir, data::frames::kTestDir}) {
    fs::create_directories(tmp / sub, ec);
    if (ec) return FsError("create the folder", tmp / sub, ec);
  }

  std::vector<std::string> names = o.objects;
  if (names.empty()) {
    for (const GraspObject& obj : StandardObjects()) names.push_back(obj.name);
  }
  const int trials = o.trials_per_object;
  const int frames = o.sim.frames;
  DatasetSummary summary;
  json objects_json = json::array(), trials_json = json::array();
  for (const std::string& name : names) {
    const GraspObject& object = StandardObjects()[FindObject(name)];
    ObjectSummary os;
    os.name = name;
    os.trials = trials;
    const std::vector<int> test_trials = TestTrials(o.sim.seed, name, trials, o.test_fraction);
    for (int trial = 0; trial < trials; ++trial) {
      TAXEL_ASSIGN_OR_RETURN(TrialResult r, simulator.Run(object, trial));
      os.mean_normal_n += r.mean_normal_n / trials;
      os.contact_fraction += r.contact_fraction / trials;
      os.untouched_trials += r.touched ? 0 : 1;
      // Which frames go where.
      std::vector<std::pair<std::string, std::vector<int>>> shares;  // split folder, frames
      std::vector<int> all(frames);
      std::iota(all.begin(), all.end(), 0);
      if (o.split == SplitMode::kTrial) {
        const bool test = std::binary_search(test_trials.begin(), test_trials.end(), trial);
        shares.emplace_back(test ? data::frames::kTestDir : data::frames::kTrainDir, all);
      } else {
        const std::vector<int> test = Draw(MixKeys(o.sim.seed, HashName(name), static_cast<uint64_t>(trial), 4),
                                           frames, CountFor(o.test_fraction, frames));
        std::vector<int> train;
        std::set_difference(all.begin(), all.end(), test.begin(), test.end(), std::back_inserter(train));
        shares.emplace_back(data::frames::kTrainDir, train);
        shares.emplace_back(data::frames::kTestDir, test);
      }
      const std::string file = TrialFileName(name, trial, trials);
      json trial_json = {{"object", name},
                         {"trial", trial},
                         {"start_frame", r.start_frame},
                         {"touched", r.touched},
                         {"centre_mm", Vec(r.centre_mm)},
                         {"rotation_deg", Vec(r.rotation_deg)},
                         {"flipped", r.flipped},
                         {"scale", Vec(r.scale)},
                         {"mean_normal_n", r.mean_normal_n},
                         {"contact_fraction", r.contact_fraction}};
      for (const auto& [split, which] : shares) {
        std::map<std::string, std::string> metadata = {
            {"format", data::frames::kFormat},
            {"simulated", "true"},
            {"generator", "taxel simulate"},
            {"object", name},
            {"trial", std::to_string(trial)},
            {"seed", std::to_string(o.sim.seed)},
            {"labels", LabelText(object.labels)},
            {"properties", "cuboidal,curved,flat,non_flat,irregular"},
            {"split", o.split == SplitMode::kTrial ? "trial" : "frame"},
            {"rate_hz", json(o.sim.rate_hz).dump()},
            {"start_frame", std::to_string(r.start_frame)},
            {"frames", o.split == SplitMode::kTrial ? std::string("all") : FrameList(which)},
        };
        const fs::path path = tmp / split / file;
        TAXEL_RETURN_IF_ERROR(WriteSafetensors(path.string(), TrialTensors(r, which), metadata));
        const int64_t count = static_cast<int64_t>(which.size());
        if (split == data::frames::kTrainDir) {
          os.train_frames += count, summary.train_frames += count, ++summary.train_files;
        } else {
          os.test_frames += count, summary.test_frames += count, ++summary.test_files;
        }
        trial_json[split + "_file"] = split + "/" + file;
      }
      trials_json.push_back(std::move(trial_json));
    }
    objects_json.push_back({{"name", name},
                            {"labels", object.labels},
                            {"shape", object.shape_text},
                            {"size_mm", object.size_mm},
                            {"stiffness_n_per_m1.5", object.stiffness},
                            {"friction", object.friction},
                            {"bumps_rms_mm", object.bump_mm},
                            {"test_trials", o.split == SplitMode::kTrial ? json(test_trials) : json::array()}});
    summary.objects.push_back(os);
  }

  json manifest = json::object();
  manifest["format"] = data::frames::kFormat;
  manifest["simulated"] = true;
  manifest["description"] = kDescription;
  manifest["generator"] = GeneratorJson(o, names);
  manifest["split"] = o.split == SplitMode::kTrial ? "trial" : "frame";
  manifest["properties"] = json::array();
  for (const char* p : kPropertyNames) manifest["properties"].push_back(p);
  manifest["objects"] = std::move(objects_json);
  manifest["leaves_out"] = LeavesOut();
  manifest["fields"] = FieldsJson(static_cast<int>(skin.num_taxels()));
  manifest["train_frames"] = summary.train_frames;
  manifest["test_frames"] = summary.test_frames;
  manifest["trials"] = std::move(trials_json);
  const std::string text = manifest.dump(2, ' ', false, json::error_handler_t::replace) + "\n";
  TAXEL_RETURN_IF_ERROR(WriteFileAtomically((tmp / data::frames::kManifestFile).string(), text));

  // Into place: an existing folder (empty, or replaced with --force) is moved aside first.
  if (fs::exists(out, ec)) {
    const fs::path old = parent / ("." + out.filename().string() + ".old-" + pid);
    fs::remove_all(old, ec);
    fs::rename(out, old, ec);
    if (ec) return FsError("move the existing folder aside", out, ec);
    fs::rename(tmp, out, ec);
    if (ec) {
      std::error_code ignored;
      fs::rename(old, out, ignored);
      return FsError("rename the new data set to", out, ec);
    }
    fs::remove_all(old, ec);
  } else {
    fs::rename(tmp, out, ec);
    if (ec) return FsError("rename the new data set to", out, ec);
  }
  cleanup.Release();
  return summary;
}

}  // namespace taxel::sim
