#include "sim/skin_layout.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include "ir/model_import.h"

namespace taxel::sim {
namespace {

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string Mm(double metres) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f mm", metres * 1e3);
  return buf;
}

// A protobuf text-format string literal.
std::string Quoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

constexpr double kMaxPlacementError = 0.5e-3;

}  // namespace

Expected<std::string> PatchLinkName(const std::string& patch) {
  static const char* const kDigits[] = {"index", "middle", "ring", "thumb"};
  if (patch.rfind("palm_", 0) == 0) return std::string("palm_link");
  for (int d = 0; d < 4; ++d) {
    const std::string digit = kDigits[d];
    if (patch.rfind(digit + "_", 0) != 0) continue;
    const std::string part = patch.substr(digit.size() + 1);
    if (part == "tip") return "link_" + std::to_string(4 * d + 3) + "_tip";
    if (d < 3) {
      if (part == "proximal") return "link_" + std::to_string(4 * d + 1);
      if (part == "middle") return "link_" + std::to_string(4 * d + 2);
      if (part == "distal") return "link_" + std::to_string(4 * d + 3);
    } else {
      if (part == "proximal") return std::string("link_14");
      if (part == "distal") return std::string("link_15");
    }
  }
  return Status::Error("patch '" + patch +
                       "': expected a name <index|middle|ring>_<tip|proximal|middle|distal>, "
                       "thumb_<tip|proximal|distal> or palm_<k>, which says its link");
}

Expected<ir::Sensor> LoadSensorFile(const std::string& path) {
  // A model that only names the sensor file: the import reads it exactly as for a model.
  // The file is named by its absolute path: a relative sensor_file is taken from the model's
  // folder, and `path` is relative to the working directory.
  std::error_code ec;
  const std::filesystem::path absolute = std::filesystem::absolute(path, ec);
  const std::string text = "ir_version: 2\nsensor_file: " + Quoted(ec ? path : absolute.string()) + "\n";
  TAXEL_ASSIGN_OR_RETURN(ir::Model model, ir::ImportModelText(text, path));
  return std::move(model.sensor);
}

Expected<SkinLayout> SkinLayout::Build(const ir::Sensor& sensor, const HandKinematics& hand) {
  const std::string where = "sensor '" + sensor.name + "'";
  if (sensor.position_dims != 3 || sensor.positions.size() != sensor.num_taxels) {
    return Status::Error(where + ": expected 3-D positions for all " +
                         std::to_string(sensor.num_taxels) + " taxels, found " +
                         std::to_string(sensor.positions.size()) + " of dimension " +
                         std::to_string(sensor.position_dims));
  }
  SkinLayout layout;
  layout.taxels_.assign(sensor.num_taxels, SkinTaxel{});
  const std::vector<Pose> zero = hand.Forward(std::vector<double>(hand.num_joints(), 0.0));

  for (const ir::Patch& p : sensor.patches) {
    const std::string at = where + ": patch '" + p.name + "'";
    TAXEL_ASSIGN_OR_RETURN(std::string link_name, PatchLinkName(p.name));
    SkinPatch patch;
    patch.name = p.name;
    patch.link = hand.FindLink(link_name);
    patch.rows = static_cast<int>(p.rows);
    patch.cols = static_cast<int>(p.cols);
    patch.tip = EndsWith(p.name, "_tip");
    patch.taxels = p.taxels;
    if (patch.link < 0) {
      return Status::Error(at + ": expected link '" + link_name + "' in the kinematics, found none");
    }
    const Link& link = hand.links()[patch.link];
    if (patch.tip != link.tip_sphere || (!patch.tip && !link.box)) {
      return Status::Error(at + ": link '" + link_name + "' has no " +
                           (patch.tip ? "tip sphere" : "collision box") + " to carry it");
    }
    if (patch.rows < 2 || patch.cols < 1 ||
        static_cast<size_t>(patch.rows) * patch.cols != patch.taxels.size()) {
      return Status::Error(at + ": expected a grid of rows x cols (rows >= 2) listing every taxel, found " +
                           std::to_string(patch.rows) + " x " + std::to_string(patch.cols) + " and " +
                           std::to_string(patch.taxels.size()) + " taxels");
    }
    const Pose to_link = zero[patch.link].Inverse();
    const int index = static_cast<int>(layout.patches_.size());
    for (size_t k = 0; k < patch.taxels.size(); ++k) {
      const uint32_t t = patch.taxels[k];
      if (t >= sensor.num_taxels) {
        return Status::Error(at + ": taxel " + std::to_string(t) + " is out of range (" +
                             std::to_string(sensor.num_taxels) + " taxels)");
      }
      SkinTaxel& taxel = layout.taxels_[t];
      if (taxel.patch >= 0) {
        return Status::Error(at + ": taxel " + std::to_string(t) + " is also in patch '" +
                             layout.patches_[taxel.patch].name + "'");
      }
      const auto& s = sensor.positions[t];
      const Vec3 local = to_link.Apply(Vec3{s[0], s[1], s[2]});
      Vec3 on_face;
      if (patch.tip) {
        taxel.normal = Normalized(local);
        on_face = taxel.normal * kTipRadius;
      } else {
        taxel.normal = Vec3{1, 0, 0};
        on_face = Vec3{link.box->centre.x + link.box->size.x / 2, local.y, local.z};
      }
      const double error = Norm(on_face - local);
      if (!(error <= kMaxPlacementError)) {
        return Status::Error(at + ": taxel " + std::to_string(t) + " lies " + Mm(error) + " off " +
                             (patch.tip ? "the tip sphere" : "the +x face") + " of '" + link_name +
                             "' at the zero pose; expected within " + Mm(kMaxPlacementError) +
                             " (do the sensor file and the kinematics describe the same hand?)");
      }
      layout.max_placement_error_ = std::max(layout.max_placement_error_, error);
      taxel.link = patch.link;
      taxel.patch = index;
      taxel.row = static_cast<int>(k) / patch.cols;
      taxel.col = static_cast<int>(k) % patch.cols;
      taxel.position = on_face;
    }
    layout.patches_.push_back(std::move(patch));
  }
  for (uint32_t t = 0; t < sensor.num_taxels; ++t) {
    if (layout.taxels_[t].patch < 0) {
      return Status::Error(where + ": taxel " + std::to_string(t) +
                           " is in no patch; expected every taxel on a named patch");
    }
  }
  // Frames and neighbours from the grids.
  layout.neighbours_.resize(sensor.num_taxels);
  for (const SkinPatch& patch : layout.patches_) {
    auto at = [&](int r, int c) { return patch.taxels[r * patch.cols + c]; };
    for (int r = 0; r < patch.rows; ++r) {
      for (int c = 0; c < patch.cols; ++c) {
        SkinTaxel& taxel = layout.taxels_[at(r, c)];
        const int r0 = r + 1 < patch.rows ? r : r - 1;  // along the rows: (r0) -> (r0 + 1)
        const Vec3 along = layout.taxels_[at(r0 + 1, c)].position - layout.taxels_[at(r0, c)].position;
        taxel.u = Normalized(along - taxel.normal * Dot(along, taxel.normal));
        taxel.v = Cross(taxel.normal, taxel.u);
        std::vector<uint32_t>& n = layout.neighbours_[at(r, c)];
        if (r > 0) n.push_back(at(r - 1, c));
        if (r + 1 < patch.rows) n.push_back(at(r + 1, c));
        if (c > 0) n.push_back(at(r, c - 1));
        if (c + 1 < patch.cols) n.push_back(at(r, c + 1));
      }
    }
  }
  return layout;
}

void SkinLayout::Place(const std::vector<Pose>& link_poses, std::vector<PlacedTaxel>& out) const {
  out.resize(taxels_.size());
  for (size_t i = 0; i < taxels_.size(); ++i) {
    const SkinTaxel& t = taxels_[i];
    const Pose& pose = link_poses[t.link];
    out[i] = PlacedTaxel{pose.Apply(t.position), pose.Rotate(t.normal), pose.Rotate(t.u),
                         pose.Rotate(t.v)};
  }
}

}  // namespace taxel::sim
