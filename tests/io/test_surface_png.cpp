// Surface pictures (include/organbem/surface_png.hpp): the camera looks along the dent's normal, and the PNG is
// written through gnuplot without leaving its data behind; bad input gives an error text, never a crash.
#include <gtest/gtest.h>

#include "../test_support.hpp"

#include <cmath>
#include <fstream>

#include "organbem/mesh_generate.hpp"
#include "organbem/surface_png.hpp"

namespace organbem {
namespace {
namespace fs = std::filesystem;

Eigen::Vector3d camera(const Eigen::Vector2d& view) {  // gnuplot's camera direction for `set view a, b`
  const double a = view.x() * M_PI / 180.0, b = view.y() * M_PI / 180.0;
  return {std::sin(a) * std::sin(b), -std::sin(a) * std::cos(b), std::cos(a)};
}

TEST(SurfacePicture, ViewPutsTheCameraOnTheNormalTiltedTowardsTheHorizon) {
  for (const Eigen::Vector3d n : {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0.3, -0.5, 0.8),
                                  Eigen::Vector3d(-0.2, 0.9, -0.4), Eigen::Vector3d(0, -1, 0)}) {
    const Eigen::Vector3d d = n.normalized();
    EXPECT_LE((camera(picture_view(n, 0.0)) - d).norm(), 1e-12) << n.transpose();
    const double angle = std::acos(std::clamp(camera(picture_view(n, 30.0)).dot(d), -1.0, 1.0)) * 180.0 / M_PI;
    EXPECT_NEAR(angle, 30.0, 1e-9) << n.transpose();
  }
  EXPECT_EQ(picture_view(Eigen::Vector3d::Zero()), Eigen::Vector2d(60.0, 30.0));
  EXPECT_EQ(picture_view(Eigen::Vector3d(NAN, 0, 1)), Eigen::Vector2d(60.0, 30.0));
}

class SurfacePictureFiles : public testing_support::FolderTest {};

TEST_F(SurfacePictureFiles, WritesAPngAndCleansUp) {
  const SurfaceMesh mesh = generate_mesh({"icosphere", {{"radius", {0.05}}, {"subdivisions", {2}}}});
  Vertices u = Vertices::Zero(mesh.vertices.rows(), 3);
  for (Eigen::Index v = 0; v < u.rows(); ++v)  // a dent on top
    u(v, 2) = -0.004 * std::max(0.0, mesh.vertices(v, 2) / 0.05 - 0.7);
  const std::string why = write_surface_png(dir_ / "dent.png", mesh, u, "a dent", {{"probe", {0, 0, 0.06}}});
  ASSERT_EQ(why, "");
  std::ifstream in(dir_ / "dent.png", std::ios::binary);
  char sig[8] = {};
  in.read(sig, 8);
  EXPECT_EQ(std::string(sig + 1, 3), "PNG");
  EXPECT_GT(fs::file_size(dir_ / "dent.png"), 10000u);
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir_)) files += e.path().filename() != "dent.png";
  EXPECT_EQ(files, 0) << "the data and script are removed";
}

TEST_F(SurfacePictureFiles, BadInputGivesAnErrorText) {
  const SurfaceMesh mesh = generate_mesh({"icosphere", {{"radius", {0.05}}, {"subdivisions", {1}}}});
  EXPECT_EQ(write_surface_png(dir_ / "it's.png", mesh, Vertices::Zero(mesh.vertices.rows(), 3), "t"),
            "picture name 'it's.png' is not plain");
  EXPECT_EQ(write_surface_png(dir_ / "a.png", mesh, Vertices::Zero(3, 3), "t"),
            "displacement has 3 rows for 42 vertices");
  EXPECT_FALSE(fs::exists(dir_ / "a.png"));
}

}  // namespace
}  // namespace organbem
