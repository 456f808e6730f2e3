#include "sim/hand_kinematics.h"

#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "support/json_checks.h"
#include "support/tensor_io.h"

namespace taxel::sim {
namespace {

using nlohmann::json;

// Checked accessors: nlohmann's throw on a type mismatch, and a bad file must give a Status.
Expected<Vec3> ReadVec3(const json& object, const char* key, const std::string& where,
                        std::optional<Vec3> fallback = std::nullopt) {
  const auto it = object.find(key);
  if (it == object.end()) {
    if (fallback) return *fallback;
    return Status::Error(where + ": field '" + key + "': expected [x, y, z], found none");
  }
  if (!it->is_array() || it->size() != 3) {
    return Status::Error(where + ": field '" + key + "': expected [x, y, z], found " + DescribeJsonValue(*it));
  }
  double v[3];
  for (int i = 0; i < 3; ++i) {
    if (!(*it)[i].is_number()) {
      return Status::Error(where + ": field '" + key + "': expected numbers, found " + DescribeJsonValue(*it));
    }
    v[i] = (*it)[i].get<double>();
  }
  return Vec3{v[0], v[1], v[2]};
}

Expected<std::string> ReadString(const json& object, const char* key, const std::string& where) {
  const auto it = object.find(key);
  if (it == object.end() || !it->is_string()) {
    return Status::Error(where + ": field '" + key + "': expected a string, found " +
                         (it == object.end() ? std::string("none") : DescribeJsonValue(*it)));
  }
  return it->get<std::string>();
}

Expected<double> ReadNumber(const json& object, const char* key, const std::string& where) {
  const auto it = object.find(key);
  if (it == object.end() || !it->is_number()) {
    return Status::Error(where + ": field '" + key + "': expected a number, found " +
                         (it == object.end() ? std::string("none") : DescribeJsonValue(*it)));
  }
  return it->get<double>();
}

}  // namespace

Expected<HandKinematics> HandKinematics::Load(const std::string& path) {
  TAXEL_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path));
  return Parse(text, path);
}

Expected<HandKinematics> HandKinematics::Parse(const std::string& json_text,
                                               const std::string& name) {
  auto parsed = ParseUntrustedJson(json_text, 8);
  if (!parsed.ok()) return parsed.status().WithContext(name);
  const json doc = std::move(parsed).value();
  if (!doc.is_object()) {
    return Status::Error(name + ": expected a JSON object (the hand's kinematics), found " + DescribeJsonValue(doc));
  }
  HandKinematics hand;
  std::map<std::string, int> index;
  Link palm;
  palm.name = "palm_link";
  hand.links_.push_back(palm);
  index["palm_link"] = 0;

  // Movable joints first (driver order), then fixed ones; the file lists parents first.
  for (const char* section : {"joints", "fixed"}) {
    const bool movable = std::string(section) == "joints";
    const auto list = doc.find(section);
    if (list == doc.end() || !list->is_array()) {
      if (!movable) continue;
      return Status::Error(name + ": field 'joints': expected an array of joints, found " +
                           (list == doc.end() ? std::string("none") : DescribeJsonValue(*list)));
    }
    for (size_t i = 0; i < list->size(); ++i) {
      const json& j = (*list)[i];
      const std::string where = name + ": " + section + "[" + std::to_string(i) + "]";
      if (!j.is_object()) return Status::Error(where + ": expected a JSON object, found " + DescribeJsonValue(j));
      TAXEL_ASSIGN_OR_RETURN(std::string joint_name, ReadString(j, "name", where));
      TAXEL_ASSIGN_OR_RETURN(std::string parent, ReadString(j, "parent", where));
      TAXEL_ASSIGN_OR_RETURN(std::string child, ReadString(j, "child", where));
      const std::string named = where + " '" + joint_name + "'";
      const auto p = index.find(parent);
      if (p == index.end()) {
        return Status::Error(named + ": field 'parent': expected a link defined before it, found '" +
                             parent + "'");
      }
      if (index.count(child)) {
        return Status::Error(named + ": field 'child': link '" + child + "' already has a parent");
      }
      TAXEL_ASSIGN_OR_RETURN(Vec3 xyz, ReadVec3(j, "xyz", named));
      TAXEL_ASSIGN_OR_RETURN(Vec3 rpy, ReadVec3(j, "rpy", named, Vec3{}));
      Link link;
      link.name = child;
      link.parent = p->second;
      link.origin = Pose{RollPitchYaw(rpy.x, rpy.y, rpy.z), xyz};
      if (movable) {
        TAXEL_ASSIGN_OR_RETURN(link.axis, ReadVec3(j, "axis", named));
        if (Norm(link.axis) == 0) {
          return Status::Error(named + ": field 'axis': expected a non-zero vector, found [0, 0, 0]");
        }
        Joint joint;
        joint.name = joint_name;
        joint.link = static_cast<int>(hand.links_.size());
        TAXEL_ASSIGN_OR_RETURN(joint.lower, ReadNumber(j, "lower", named));
        TAXEL_ASSIGN_OR_RETURN(joint.upper, ReadNumber(j, "upper", named));
        if (!(joint.lower <= joint.upper)) {
          return Status::Error(named + ": expected lower <= upper, found " +
                               std::to_string(joint.lower) + " > " + std::to_string(joint.upper));
        }
        link.joint = static_cast<int>(hand.joints_.size());
        hand.joints_.push_back(joint);
      }
      index[child] = static_cast<int>(hand.links_.size());
      hand.links_.push_back(std::move(link));
    }
  }

  // Collision boxes; "links 4-7 and 8-11 have the boxes of links 0-3" (the file's same_as).
  if (const auto boxes = doc.find("collision_boxes"); boxes != doc.end() && boxes->is_object()) {
    for (auto it = boxes->begin(); it != boxes->end(); ++it) {
      if (!it.value().is_object()) continue;  // notes such as "fingertips", "same_as"
      const auto l = index.find(it.key());
      if (l == index.end()) continue;
      const std::string where = name + ": collision_boxes '" + it.key() + "'";
      TAXEL_ASSIGN_OR_RETURN(Vec3 size, ReadVec3(it.value(), "size", where));
      TAXEL_ASSIGN_OR_RETURN(Vec3 centre, ReadVec3(it.value(), "centre", where));
      hand.links_[l->second].box = Box{size, centre};
    }
    for (int k = 0; k < 4; ++k) {
      const auto source = index.find("link_" + std::to_string(k));
      if (source == index.end() || !hand.links_[source->second].box) continue;
      for (int copy : {k + 4, k + 8}) {
        const auto target = index.find("link_" + std::to_string(copy));
        if (target != index.end() && !hand.links_[target->second].box) {
          hand.links_[target->second].box = hand.links_[source->second].box;
        }
      }
    }
  }
  for (Link& link : hand.links_) {
    link.tip_sphere = link.name.size() > 4 && link.name.compare(link.name.size() - 4, 4, "_tip") == 0;
  }
  return hand;
}

int HandKinematics::FindLink(const std::string& name) const {
  for (size_t i = 0; i < links_.size(); ++i) {
    if (links_[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

bool HandKinematics::IsDescendant(int l, int ancestor) const {
  for (; l >= 0; l = links_[l].parent) {
    if (l == ancestor) return true;
  }
  return false;
}

void HandKinematics::Forward(const std::vector<double>& q, std::vector<Pose>& poses) const {
  poses.resize(links_.size());
  poses[0] = Pose{};
  for (size_t i = 1; i < links_.size(); ++i) {
    const Link& link = links_[i];
    Pose local = link.origin;
    if (link.joint >= 0) {
      const double angle = static_cast<size_t>(link.joint) < q.size() ? q[link.joint] : 0.0;
      local.R = local.R * AxisAngle(link.axis, angle);
    }
    poses[i] = poses[link.parent] * local;
  }
}

}  // namespace taxel::sim
