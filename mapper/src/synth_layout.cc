// The built-in room: where every surface is and what it looks like.
// World frame: metres, z up, floor z = 0, walls at x = +-2 and y = +-2,
// ceiling z = 3. docs/synth-scene.md has a plan of it.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "ugs/mapper/disc_cloud_builder.h"
#include "ugs/mapper/procedural_texture.h"
#include "ugs/mapper/synth_parts.h"

namespace ugs {
namespace {

using Eigen::Vector3d;

constexpr double kPi = 3.14159265358979323846;
constexpr double kHalfRoom = 2.0;
constexpr double kRoomHeight = 3.0;

// A box standing on something: bottom centre, full sizes, yaw about +z.
struct BoxPlacement {
  Vector3d bottom_centre;
  Vector3d size;
  double yaw = 0;

  Vector3d AxisX() const { return {std::cos(yaw), std::sin(yaw), 0}; }
  Vector3d AxisY() const { return {-std::sin(yaw), std::cos(yaw), 0}; }
  // Whether p's (x, y) lies inside the footprint grown by margin.
  bool FootprintContains(const Vector3d& p, double margin) const {
    const Vector3d d = p - bottom_centre;
    return std::abs(d.dot(AxisX())) <= 0.5 * size.x() + margin && std::abs(d.dot(AxisY())) <= 0.5 * size.y() + margin;
  }
};

// The cabinet stands 0.5 m in front of the north wall; its back face is the
// deliberately poorly seen region: the training loop stays south of the
// face's plane (y = 1.5), so only the two peek views see it.
const BoxPlacement kCabinet{{0.0, 1.3, 0.0}, {0.6, 0.4, 1.4}, 0.0};
const BoxPlacement kCrate{{-0.55, -0.7, 0.0}, {0.5, 0.4, 0.45}, 15.0 * kPi / 180.0};
const BoxPlacement kSmallBox{{-0.5, -0.68, 0.45}, {0.28, 0.24, 0.22}, -20.0 * kPi / 180.0};
const Vector3d kTableCentre(0.5, -0.55, 0.0);
constexpr double kTableRadius = 0.4, kTableHeight = 0.72, kTableThickness = 0.04;
constexpr double kLegRadius = 0.05, kFootRadius = 0.22;
constexpr double kBallRadius = 0.18;
const Vector3d kBallCentre(0.45, -0.5, kTableHeight + kBallRadius);

// ---- Textures (u, v: surface coordinates in metres) ----

Vector3d Grey(double v) { return {v, v, v}; }

Vector3d WoodFloor(const SurfacePoint& p, const CounterRandom& r) {
  constexpr double kPlankWidth = 0.18, kPlankLength = 1.3;
  const auto row = static_cast<std::int64_t>(std::floor(p.v / kPlankWidth));
  const double stagger = r.Key({row}).Uniform(0) * kPlankLength;
  const auto board = static_cast<std::int64_t>(std::floor((p.u + stagger) / kPlankLength));
  const CounterRandom board_random = r.Key({row, board});
  const Vector3d base = HsvToRgb(0.07 + 0.025 * board_random.Uniform(0), 0.45 + 0.2 * board_random.Uniform(1),
                                 0.42 + 0.25 * board_random.Uniform(2));
  // Grain: noise stretched along the plank.
  const double grain = FractalNoise(board_random.Key({1}), p.u / 6.0, p.v, 0.012, 3);
  const double in_row = p.v - row * kPlankWidth;
  const double in_board = p.u + stagger - board * kPlankLength;
  const bool seam = in_row < 0.008 || in_board < 0.008;
  return base * (0.75 + 0.45 * grain) * (seam ? 0.45 : 1.0);
}

Vector3d CeilingTiles(const SurfacePoint& p, const CounterRandom& r) {
  constexpr double kTile = 0.6, kLine = 0.025;
  const double tu = p.u - std::floor(p.u / kTile) * kTile, tv = p.v - std::floor(p.v / kTile) * kTile;
  if (tu < kLine || tv < kLine) return Grey(0.55);
  return Vector3d(0.88, 0.87, 0.84) * (0.95 + 0.08 * FractalNoise(r, p.u, p.v, 0.05, 3));
}

Vector3d BrickWall(const SurfacePoint& p, const CounterRandom& r) {
  std::int64_t brick = 0;
  if (Brick(p.u, p.v, 0.24, 0.08, 0.012, &brick)) return Vector3d(0.74, 0.72, 0.67);
  const CounterRandom b = r.Key({brick});
  const Vector3d base = HsvToRgb(0.015 + 0.03 * b.Uniform(0), 0.5 + 0.25 * b.Uniform(1), 0.42 + 0.22 * b.Uniform(2));
  return base * (0.8 + 0.35 * FractalNoise(r.Key({1}), p.u, p.v, 0.03, 3));
}

bool InRect(const SurfacePoint& p, double u0, double v0, double u1, double v1) {
  return p.u >= u0 && p.u <= u1 && p.v >= v0 && p.v <= v1;
}

// East wall: painted, with three posters of fine detail.
Vector3d PosterWall(const SurfacePoint& p, const CounterRandom& r) {
  if (InRect(p, 0.4, 1.0, 1.3, 2.2)) {  // multi-scale colour noise
    const double hue = FractalNoise(r.Key({1}), p.u, p.v, 0.15, 4);
    const double value = 0.25 + 0.75 * FractalNoise(r.Key({2}), p.u, p.v, 0.04, 4);
    return HsvToRgb(hue, 0.75, value);
  }
  if (InRect(p, 1.6, 0.9, 2.5, 2.1)) {  // a printed page: heading and text lines
    const bool heading = p.v > 1.85;
    const double ink = heading ? TextLines(r.Key({3}), p.u, p.v, 0.12, 0.05)
                               : TextLines(r.Key({4}), p.u, p.v, 0.045, 0.018);
    return Mix(Grey(0.93), heading ? Vector3d(0.6, 0.05, 0.05) : Grey(0.08), ink);
  }
  if (InRect(p, 2.8, 1.1, 3.6, 2.0)) {  // rings over a checker
    const double radius = std::hypot(p.u - 3.2, p.v - 1.55);
    const bool ring = std::sin(2 * kPi * radius / 0.07) > 0;
    const bool check = Checker(p.u, p.v, 0.09) != 0;
    return ring != check ? Vector3d(0.1, 0.15, 0.45) : Vector3d(0.95, 0.8, 0.2);
  }
  return Vector3d(0.62, 0.7, 0.78) * (0.93 + 0.1 * FractalNoise(r, p.u, p.v, 0.4, 3));
}

// North wall: the poorly textured plain part (x < -0.6), then colour checks.
constexpr double kPlainWallEndU = 1.4;  // u = x + 2
Vector3d NorthWall(const SurfacePoint& p, const CounterRandom& r) {
  if (p.u < kPlainWallEndU) return Vector3d(0.8, 0.78, 0.72) * (0.99 + 0.02 * FractalNoise(r, p.u, p.v, 0.5, 2));
  constexpr double kSquare = 0.1;
  const auto i = static_cast<std::int64_t>(std::floor(p.u / kSquare)), j = static_cast<std::int64_t>(std::floor(p.v / kSquare));
  const CounterRandom square = r.Key({i, j});
  const bool dark = Checker(p.u, p.v, kSquare) != 0;
  const Vector3d colour = HsvToRgb(square.Uniform(0), 0.6, dark ? 0.25 : 0.85);
  return colour * (0.85 + 0.3 * FractalNoise(r.Key({1}), p.u, p.v, 0.025, 2));
}

// South wall: a multi-scale mural and a whiteboard with handwriting.
Vector3d SouthWall(const SurfacePoint& p, const CounterRandom& r) {
  if (InRect(p, 1.0, 0.9, 3.0, 1.9)) {
    const double ink = TextLines(r.Key({5}), p.u, p.v, 0.06, 0.025);
    return Mix(Grey(0.95), Vector3d(0.1, 0.2, 0.7), ink);
  }
  const double hue = FractalNoise(r.Key({1}), p.u, p.v, 0.5, 3);
  const double saturation = 0.4 + 0.5 * FractalNoise(r.Key({2}), p.u, p.v, 0.1, 3);
  const double value = 0.3 + 0.65 * FractalNoise(r.Key({3}), p.u, p.v, 0.025, 4);
  return HsvToRgb(hue, saturation, value);
}

Vector3d DarkWood(const SurfacePoint& p, const CounterRandom& r) {
  const double grain = FractalNoise(r, p.u * 8.0, p.v, 0.08, 3);
  return Vector3d(0.38, 0.24, 0.14) * (0.7 + 0.6 * grain);
}

Vector3d CabinetFront(const SurfacePoint& p, const CounterRandom& r) {
  if (InRect(p, 0.1, 0.85, 0.5, 1.3)) {  // a label
    return Mix(Grey(0.9), Grey(0.1), TextLines(r.Key({7}), p.u, p.v, 0.04, 0.016));
  }
  return DarkWood(p, r);
}

// The cabinet's back (poorly seen): strongly textured so that its imperfect
// geometry shows in renders.
Vector3d CabinetBack(const SurfacePoint& p, const CounterRandom& r) {
  const bool check = Checker(p.u, p.v, 0.08) != 0;
  const double noise = FractalNoise(r, p.u, p.v, 0.03, 3);
  return check ? Vector3d(0.85, 0.5, 0.15) * (0.8 + 0.3 * noise) : Vector3d(0.15, 0.35, 0.6) * (0.7 + 0.5 * noise);
}

Vector3d Crate(const SurfacePoint& p, const CounterRandom& r) {
  const bool check = Checker(p.u, p.v, 0.05) != 0;
  const Vector3d base = check ? Vector3d(0.8, 0.15, 0.1) : Vector3d(0.95, 0.85, 0.2);
  return base * (0.8 + 0.3 * FractalNoise(r, p.u, p.v, 0.02, 2));
}

Vector3d GreenNoise(const SurfacePoint& p, const CounterRandom& r) {
  return HsvToRgb(0.3 + 0.1 * FractalNoise(r.Key({1}), p.u, p.v, 0.1, 2), 0.7,
                  0.25 + 0.7 * FractalNoise(r.Key({2}), p.u, p.v, 0.02, 3));
}

Vector3d TableTop(const SurfacePoint& p, const CounterRandom& r) {
  const double rings = std::sin(std::hypot(p.u, p.v) * 2 * kPi / 0.05 + 3 * FractalNoise(r, p.u, p.v, 0.1, 2));
  return Vector3d(0.75, 0.55, 0.35) * (0.85 + 0.15 * rings);
}

Vector3d Metal(const SurfacePoint& p, const CounterRandom& r) {
  return Grey(0.45 + 0.15 * FractalNoise(r, p.u, p.v, 0.02, 2));
}

Vector3d BallStripes(const SurfacePoint& p, const CounterRandom& r) {
  const auto band = static_cast<std::int64_t>(std::floor(p.v / 0.04));
  const bool segment = Checker(p.u, p.v, 0.06) != 0;
  return HsvToRgb(0.13 * band + (segment ? 0.5 : 0.0), 0.7, 0.85);
}

// ---- Assembly ----

struct BoxTextures {
  SurfaceTexture plus_x, minus_x, plus_y, minus_y, top;
};

// Five faces (no bottom: it rests on something and would never be seen).
void AddBox(DiscCloudBuilder* builder, const std::string& name, const BoxPlacement& box, const BoxTextures& textures) {
  const Vector3d ex = box.AxisX(), ey = box.AxisY(), ez = Vector3d::UnitZ();
  const double hx = 0.5 * box.size.x(), hy = 0.5 * box.size.y(), h = box.size.z();
  const Vector3d& c = box.bottom_centre;
  builder->AddRectangle(builder->AddSurface(name + "_plus_x"), c + hx * ex - hy * ey, ey, ez, 2 * hy, h,
                        textures.plus_x);
  builder->AddRectangle(builder->AddSurface(name + "_minus_x"), c - hx * ex + hy * ey, -ey, ez, 2 * hy, h,
                        textures.minus_x);
  builder->AddRectangle(builder->AddSurface(name + "_plus_y"), c + hy * ey + hx * ex, -ex, ez, 2 * hx, h,
                        textures.plus_y);
  builder->AddRectangle(builder->AddSurface(name + "_minus_y"), c - hy * ey - hx * ex, ex, ez, 2 * hx, h,
                        textures.minus_y);
  builder->AddRectangle(builder->AddSurface(name + "_top"), c + h * ez - hx * ex - hy * ey, ex, ey, 2 * hx, 2 * hy,
                        textures.top);
}

void AddRoomShell(DiscCloudBuilder* builder) {
  const double s = kHalfRoom, h = kRoomHeight;
  const Vector3d x = Vector3d::UnitX(), y = Vector3d::UnitY(), z = Vector3d::UnitZ();
  // The floor under the cabinet, the crate and the table's foot is never
  // visible: leave it out rather than count it as unobserved.
  const SurfaceMask floor_mask = [](const Vector3d& p) {
    return !kCabinet.FootprintContains(p, 0.0) && !kCrate.FootprintContains(p, 0.0) &&
           (p - kTableCentre).head<2>().norm() > kFootRadius;
  };
  builder->AddRectangle(builder->AddSurface("floor"), {-s, -s, 0}, x, y, 2 * s, 2 * s, WoodFloor, floor_mask);
  builder->AddRectangle(builder->AddSurface("ceiling"), {-s, -s, h}, y, x, 2 * s, 2 * s, CeilingTiles);
  builder->AddRectangle(builder->AddSurface("wall_west"), {-s, -s, 0}, y, z, 2 * s, h, BrickWall);
  builder->AddRectangle(builder->AddSurface("wall_east"), {s, s, 0}, -y, z, 2 * s, h, PosterWall);
  builder->AddRectangle(builder->AddSurface("wall_north"), {-s, s, 0}, x, z, 2 * s, h, NorthWall);
  builder->AddRectangle(builder->AddSurface("wall_south"), {s, -s, 0}, -x, z, 2 * s, h, SouthWall);
}

void AddObjects(DiscCloudBuilder* builder) {
  AddBox(builder, "cabinet", kCabinet, {DarkWood, DarkWood, CabinetBack, CabinetFront, DarkWood});
  AddBox(builder, "crate", kCrate, {Crate, Crate, Crate, Crate, Crate});
  AddBox(builder, "small_box", kSmallBox, {GreenNoise, GreenNoise, GreenNoise, GreenNoise, GreenNoise});

  const Vector3d top_centre = kTableCentre + Vector3d(0, 0, kTableHeight);
  builder->AddHorizontalCircle(builder->AddSurface("table_top"), top_centre, kTableRadius, true, TableTop);
  builder->AddCylinderSide(builder->AddSurface("table_edge"), top_centre - Vector3d(0, 0, kTableThickness),
                           kTableRadius, kTableThickness, DarkWood);
  builder->AddCylinderSide(builder->AddSurface("table_leg"), kTableCentre, kLegRadius,
                           kTableHeight - kTableThickness, Metal);
  builder->AddHorizontalCircle(builder->AddSurface("table_foot"), kTableCentre + Vector3d(0, 0, 0.015), kFootRadius,
                               true, Metal);
  // The ball rests on the table: its bottom cap is hidden by contact.
  builder->AddSphere(builder->AddSurface("ball"), kBallCentre, kBallRadius, -60.0 * kPi / 180.0, BallStripes);
}

}  // namespace

SynthLayout BuildSynthLayout(std::uint64_t seed, double spacing, int sh_degree) {
  DiscCloudBuilder builder(seed, spacing, sh_degree);
  builder.SetLamp(Vector3d(0.2, -0.2, 2.85));
  AddRoomShell(&builder);
  AddObjects(&builder);

  SynthLayout layout;
  layout.surface_names = builder.surface_names();
  layout.surface_of = builder.TakeSurfaceOf();
  layout.cloud = builder.TakeCloud();
  layout.room = {Vector3d(-kHalfRoom, -kHalfRoom, 0), Vector3d(kHalfRoom, kHalfRoom, kRoomHeight)};

  // A 2 cm slab around the cabinet's back face (y = 1.5); 1 mm insets leave
  // out the side faces, the top and the floor, which meet the face at its
  // edges and are well seen.
  const double back = kCabinet.bottom_centre.y() + 0.5 * kCabinet.size.y();
  const double half_width = 0.5 * kCabinet.size.x() - 0.001;
  layout.poorly_seen.name = "cabinet_back";
  layout.poorly_seen.description =
      "the cabinet's back face (y = 1.5, facing the north wall 0.5 m behind it); only the two grazing peek "
      "training views see it";
  layout.poorly_seen.box = {Vector3d(kCabinet.bottom_centre.x() - half_width, back - 0.01, 0.001),
                            Vector3d(kCabinet.bottom_centre.x() + half_width, back + 0.01, kCabinet.size.z() - 0.001)};

  layout.poorly_textured.name = "plain_wall";
  layout.poorly_textured.description = "the plain, nearly uniform west part of the north wall (x < -0.6)";
  layout.poorly_textured.box = {Vector3d(-kHalfRoom, kHalfRoom - 0.01, 0.0),
                                Vector3d(-kHalfRoom + kPlainWallEndU, kHalfRoom + 0.01, kRoomHeight)};
  return layout;
}

}  // namespace ugs
