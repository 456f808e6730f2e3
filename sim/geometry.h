// Small fixed-size 3-D geometry for the grasp simulator: vectors, rotation matrices and rigid
// poses, in double precision. Header-only; nothing here allocates.
#pragma once

#include <array>
#include <cmath>

namespace taxel::sim {

struct Vec3 {
  double x = 0, y = 0, z = 0;

  double operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
  Vec3 operator+(const Vec3& o) const { return {x + o.x, y + o.y, z + o.z}; }
  Vec3 operator-(const Vec3& o) const { return {x - o.x, y - o.y, z - o.z}; }
  Vec3 operator-() const { return {-x, -y, -z}; }
  Vec3 operator*(double s) const { return {x * s, y * s, z * s}; }
  Vec3& operator+=(const Vec3& o) { x += o.x, y += o.y, z += o.z; return *this; }
};

inline double Dot(const Vec3& a, const Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3 Cross(const Vec3& a, const Vec3& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double Norm(const Vec3& a) { return std::sqrt(Dot(a, a)); }
// `a` scaled to unit length; the zero vector stays zero.
inline Vec3 Normalized(const Vec3& a) {
  const double n = Norm(a);
  return n > 0 ? a * (1.0 / n) : Vec3{};
}

// Row-major 3x3 matrix.
struct Mat3 {
  std::array<double, 9> m{1, 0, 0, 0, 1, 0, 0, 0, 1};

  static Mat3 Identity() { return Mat3{}; }
  double operator()(int r, int c) const { return m[r * 3 + c]; }
  double& operator()(int r, int c) { return m[r * 3 + c]; }
  Vec3 operator*(const Vec3& v) const {
    return {m[0] * v.x + m[1] * v.y + m[2] * v.z, m[3] * v.x + m[4] * v.y + m[5] * v.z,
            m[6] * v.x + m[7] * v.y + m[8] * v.z};
  }
  Mat3 operator*(const Mat3& o) const {
    Mat3 r;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        r(i, j) = (*this)(i, 0) * o(0, j) + (*this)(i, 1) * o(1, j) + (*this)(i, 2) * o(2, j);
      }
    }
    return r;
  }
  Mat3 Transposed() const {
    Mat3 r;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) r(i, j) = (*this)(j, i);
    }
    return r;
  }
  Vec3 column(int c) const { return {m[c], m[3 + c], m[6 + c]}; }
};

// Rotation by `angle` (radians, right-handed) about `axis` (need not be unit length).
inline Mat3 AxisAngle(const Vec3& axis, double angle) {
  const Vec3 a = Normalized(axis);
  const double c = std::cos(angle), s = std::sin(angle), t = 1 - c;
  Mat3 r;
  r.m = {t * a.x * a.x + c,       t * a.x * a.y - s * a.z, t * a.x * a.z + s * a.y,
         t * a.x * a.y + s * a.z, t * a.y * a.y + c,       t * a.y * a.z - s * a.x,
         t * a.x * a.z - s * a.y, t * a.y * a.z + s * a.x, t * a.z * a.z + c};
  return r;
}
inline Mat3 RotX(double a) { return AxisAngle({1, 0, 0}, a); }
inline Mat3 RotY(double a) { return AxisAngle({0, 1, 0}, a); }
inline Mat3 RotZ(double a) { return AxisAngle({0, 0, 1}, a); }
// URDF's fixed rotation: Rz(yaw) Ry(pitch) Rx(roll).
inline Mat3 RollPitchYaw(double roll, double pitch, double yaw) {
  return RotZ(yaw) * RotY(pitch) * RotX(roll);
}

// A rigid transform: a point p of the child frame is R p + t in the parent frame.
struct Pose {
  Mat3 R;
  Vec3 t;

  Vec3 Apply(const Vec3& p) const { return R * p + t; }
  Vec3 Rotate(const Vec3& v) const { return R * v; }
  Pose operator*(const Pose& child) const { return {R * child.R, R * child.t + t}; }
  Pose Inverse() const {
    const Mat3 rt = R.Transposed();
    return {rt, -(rt * t)};
  }
};

}  // namespace taxel::sim
