// OrganModel precompute, cache and input checks (plugin/core/organ_model.cpp).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>

#include <unistd.h>

#include "organbem/error.hpp"
#include "organbem/detail/verification.hpp"

namespace organbem {
namespace {

namespace fs = std::filesystem;

fs::path temp_file(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("organbem_model_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir / name;
}

std::string error_of(const OrganModelSpec& spec) {
  try {
    build_organ_model(spec);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(OrganModel, AssemblyIsIdenticalForAnyThreadCount) {
  OrganModelSpec spec = box_patch_spec(4, 1.0e4, 0.45, ModelOptions{});
  spec.options.threads = 1;
  const auto one = build_organ_model(spec);
  spec.options.threads = 2;
  const auto two = build_organ_model(spec);
  spec.options.threads = 3;
  const auto three = build_organ_model(spec);
  EXPECT_EQ(one->key, two->key);  // threads are not part of the key
  EXPECT_TRUE((one->lu.lu.array() == two->lu.lu.array()).all());
  EXPECT_TRUE((one->basis.columns.array() == three->basis.columns.array()).all());
}

TEST(OrganModel, CacheRoundTripGivesTheSameSolution) {
  const OrganModelSpec spec = box_patch_spec(4, 1.0e4, 0.45, ModelOptions{});
  const fs::path file = temp_file("roundtrip.obemcache");
  fs::remove(file);
  std::string note;
  const auto built = load_or_build_organ_model(spec, file, &note);
  EXPECT_EQ(note, "built (no cache file), cache written to " + file.string());
  EXPECT_FALSE(built->timings.from_cache);
  const auto loaded = load_or_build_organ_model(spec, file, &note);
  EXPECT_EQ(note, "loaded from cache " + file.string());
  EXPECT_TRUE(loaded->timings.from_cache);
  const StaticSolution a = solve_static_by_basis(*built, spec.loads[0]);
  const StaticSolution b = solve_static_by_basis(*loaded, spec.loads[0]);
  EXPECT_TRUE((a.displacement.array() == b.displacement.array()).all());
  const StaticSolution c = solve_static_direct(*loaded, spec.loads[0]);
  EXPECT_LT((c.displacement - a.displacement).norm(), 1e-9 * a.displacement.norm());
}

TEST(OrganModel, StaleCacheIsDetectedAndRebuilt) {
  OrganModelSpec spec = box_patch_spec(4, 1.0e4, 0.45, ModelOptions{});
  const fs::path file = temp_file("stale.obemcache");
  fs::remove(file);
  save_organ_model(*build_organ_model(spec), file);
  std::string why;
  for (int change = 0; change < 4; ++change) {
    OrganModelSpec other = spec;
    if (change == 0) other.material.shear_modulus *= 2.0;
    if (change == 1) other.mesh.vertices(3, 0) += 1e-6;
    if (change == 2) other.options.quadrature.near_order += 1;
    if (change == 3) other.loads[0].traction(0, 0) = 1.0;
    EXPECT_EQ(load_organ_model(other, file, &why), nullptr) << change;
    EXPECT_EQ(why, "stale cache (the scene or mesh changed)");
  }
  std::string note;
  OrganModelSpec softer = spec;
  softer.material.shear_modulus = 5.0e3;
  const auto rebuilt = load_or_build_organ_model(softer, file, &note);
  EXPECT_EQ(note, "built (stale cache (the scene or mesh changed)), cache written to " + file.string());
  EXPECT_NE(load_organ_model(softer, file, &why), nullptr);
}

TEST(OrganModel, CorruptOrTruncatedCacheIsNeverUsed) {
  const OrganModelSpec spec = box_patch_spec(4, 1.0e4, 0.45, ModelOptions{});
  const fs::path file = temp_file("corrupt.obemcache");
  save_organ_model(*build_organ_model(spec), file);
  const auto size = fs::file_size(file);
  {
    std::fstream f(file, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(size / 2));
    const char junk = 0x5a;
    f.write(&junk, 1);
  }
  std::string why;
  EXPECT_EQ(load_organ_model(spec, file, &why), nullptr);
  EXPECT_EQ(why, "corrupt cache (checksum mismatch or truncated)");
  fs::resize_file(file, size / 3);
  EXPECT_EQ(load_organ_model(spec, file, &why), nullptr);
  EXPECT_EQ(why, "corrupt cache (checksum mismatch or truncated)");
  {
    std::ofstream f(file, std::ios::binary | std::ios::trunc);
    f << "hello";
  }
  EXPECT_EQ(load_organ_model(spec, file, &why), nullptr);
  EXPECT_EQ(why, "not an OrganBEM cache file");
}

TEST(OrganModel, PureTractionProblemIsRefusedWithAFix) {
  OrganModelSpec spec = box_patch_spec(2, 1.0e4, 0.3, ModelOptions{});
  std::fill(spec.bc.fixed.begin(), spec.bc.fixed.end(), 0);
  EXPECT_EQ(error_of(spec),
            "organ.fixed: no vertex has a prescribed displacement, so the body has 6 rigid-body modes and the problem "
            "has no unique solution: add a `fixed` region holding at least three non-collinear vertices");
}

TEST(OrganModel, BadMaterialAndSizesNameTheField) {
  OrganModelSpec spec = box_patch_spec(2, 1.0e4, 0.3, ModelOptions{});
  spec.loads[0].traction.conservativeResize(3, 3);
  EXPECT_EQ(error_of(spec), "loads.patch.traction: has 3 rows for " + std::to_string(spec.mesh.triangles.rows()) +
                                " triangles");
  spec = box_patch_spec(2, 1.0e4, 0.3, ModelOptions{});
  spec.loads[0].traction(0, 1) = std::nan("");
  EXPECT_EQ(error_of(spec), "loads.patch: contains NaN or infinity");
  spec = box_patch_spec(2, 1.0e4, 0.3, ModelOptions{});
  spec.options.quadrature.far_order = 25;
  EXPECT_EQ(error_of(spec), "quadrature.far_order: must be in 1..20, got 25");
}

// Issue 11, class 5: inputs whose scaled values overflow a double are refused at validation, and a non-finite
// solution is an error naming the load, never data.
TEST(OrganModel, OverflowingInputsAreRefusedAtValidation) {
  OrganModelSpec spec = box_patch_spec(2, 1.0e4, 0.3, ModelOptions{});
  spec.material.shear_modulus = 4.9e-324;  // the smallest subnormal: 1 / G is infinite
  EXPECT_EQ(error_of(spec), "organ.material.shear_modulus: must be between 1e-300 and 1e300 Pa, so that tractions "
                            "divided by it stay finite (got 4.9406564584124654e-324)");
  spec.material.shear_modulus = 1e301;
  EXPECT_EQ(error_of(spec), "organ.material.shear_modulus: must be between 1e-300 and 1e300 Pa, so that tractions "
                            "divided by it stay finite (got 1.0000000000000001e+301)");

  spec = box_patch_spec(2, 1.0e4, 0.3, ModelOptions{});
  spec.mesh.vertices *= 1e32;
  EXPECT_EQ(error_of(spec), "organ.mesh: the mesh spans 1e+31 m; it must span between 1e-30 and 1e30 m, so that its "
                            "areas and forces stay finite");
  spec.mesh.vertices *= 1e-64;
  EXPECT_EQ(error_of(spec), "organ.mesh: the mesh spans 1e-33 m; it must span between 1e-30 and 1e30 m, so that its "
                            "areas and forces stay finite");
  spec = box_patch_spec(2, 1.0e4, 0.3, ModelOptions{});
  spec.mesh.vertices(0, 0) = -1.7e308;
  spec.mesh.vertices(1, 0) = 1.7e308;  // finite coordinates, infinite extent
  EXPECT_EQ(error_of(spec), "organ.mesh: the mesh spans inf m; it must span between 1e-30 and 1e30 m, so that its "
                            "areas and forces stay finite");

  spec = box_patch_spec(2, 1.0e4, 0.3, ModelOptions{});
  spec.bc.displacement = Vertices::Constant(spec.mesh.vertices.rows(), 3, 1e300);
  EXPECT_EQ(error_of(spec), "organ.displaced: a prescribed displacement of 1.0000000000000001e+300 m is out of range "
                            "for an organ spanning 0.1 m (more than 1e300 times it)");

  // The box is 0.1 x 0.1 x 0.05 m: area 0.04 m^2.
  spec = box_patch_spec(4, 1.0e4, 0.3, ModelOptions{});
  for (Eigen::Index t = 0; t < spec.loads[0].traction.rows(); ++t)
    if (spec.loads[0].traction(t, 2) != 0.0) spec.loads[0].traction(t, 2) = -1.7e308;
  EXPECT_EQ(error_of(spec), "loads.patch: a traction of 1.7e+308 Pa on an organ of area 0.04 m^2 gives forces above "
                            "1e300 N (out of the range of doubles)");
  spec = box_patch_spec(4, 1.0e4, 0.3, ModelOptions{});
  spec.loads[0].pressure = Eigen::VectorXd::Zero(spec.mesh.triangles.rows());
  for (Eigen::Index t = 0; t < spec.loads[0].traction.rows(); ++t)
    if (spec.loads[0].traction(t, 2) != 0.0) spec.loads[0].pressure[t] = 1.7e308;
  spec.loads[0].traction.resize(0, 3);
  EXPECT_EQ(error_of(spec), "loads.patch: a traction of 1.7e+308 Pa on an organ of area 0.04 m^2 gives forces above "
                            "1e300 N (out of the range of doubles)");
  spec = box_patch_spec(4, 1.0e-299, 0.3, ModelOptions{});  // the 1 kPa patch is 1e302 G
  EXPECT_EQ(error_of(spec),
            "loads.patch: a traction of 1000 Pa is more than 1e300 times the shear modulus (1e-299 Pa)");
}

TEST(OrganModel, PressureOfTheLargestDoubleGivesAFiniteTraction) {
  // p / |n| overflows on a 1 mm^2 triangle; p * (n / |n|) does not (load_traction, boundary_conditions.cpp).
  OrganModelSpec spec = box_patch_spec(2, 1.0e4, 0.3, ModelOptions{});
  spec.mesh.vertices *= 0.01;
  SurfaceLoad load;
  load.pressure = Eigen::VectorXd::Constant(spec.mesh.triangles.rows(), 1.7e308);
  const Eigen::Matrix<double, Eigen::Dynamic, 3> t = load_traction(spec.mesh, load);
  ASSERT_TRUE(t.allFinite());
  for (Eigen::Index f = 0; f < t.rows(); ++f) EXPECT_NEAR(t.row(f).stableNorm() / 1.7e308, 1.0, 1e-15);
}

TEST(OrganModel, NonFiniteSolutionsAreErrorsNamingTheLoad) {
  const OrganModelSpec spec = box_patch_spec(2, 1.0e4, 0.3, ModelOptions{});
  const auto model = build_organ_model(spec);
  int first_fixed = -1, first_free = -1;
  for (int v = 0; v < static_cast<int>(spec.bc.fixed.size()); ++v) {
    if (spec.bc.fixed[v] && first_fixed < 0) first_fixed = v;
    if (!spec.bc.fixed[v] && first_free < 0) first_free = v;
  }
  const auto message = [](const std::function<void()>& f) {
    try {
      f();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  // Scaled unknowns of 1e308: displacement L x = 1e307 m is finite, traction G x = 1e312 Pa is not.
  const Eigen::VectorXd huge = Eigen::VectorXd::Constant(model->layout.size(), 1e308);
  EXPECT_EQ(message([&] { expand_solution(*model, huge, spec.loads[0]); }),
            "load 'patch': the traction at vertex " + std::to_string(first_fixed) +
                " is not finite (a double overflowed): the load is out of range for this organ and material");
  EXPECT_EQ(message([&] { expand_solution(*model, huge, SurfaceLoad{}); }),
            "the solution: the traction at vertex " + std::to_string(first_fixed) +
                " is not finite (a double overflowed): the load is out of range for this organ and material");
  // A model whose response overflowed: both solve paths refuse it.
  OrganModel broken = *model;
  broken.basis.prescribed_response.setConstant(std::numeric_limits<double>::infinity());
  const std::string expected = "load 'patch': the displacement at vertex " + std::to_string(first_free) +
                               " is not finite (a double overflowed): the load is out of range for this organ and "
                               "material";
  EXPECT_EQ(message([&] { solve_static_by_basis(broken, spec.loads[0]); }), expected);
  EXPECT_EQ(message([&] { solve_static_direct(broken, spec.loads[0]); }), expected);
}

TEST(OrganModel, BasisCostScalesWithTheLoadableSet) {
  OrganModelSpec spec = box_patch_spec(6, 1.0e4, 0.45, ModelOptions{});
  const auto full = build_organ_model(spec);
  // Only the top-centre region is loadable: columns shrink accordingly, the patch solve is unchanged.
  spec.loadable.assign(spec.mesh.vertices.rows(), 0);
  int loadable = 0;
  for (Eigen::Index v = 0; v < spec.mesh.vertices.rows(); ++v)
    if (spec.mesh.vertices(v, 2) > 0.049 && spec.mesh.vertices.row(v).head<2>().norm() < 0.03) {
      spec.loadable[v] = 1;
      ++loadable;
    }
  const auto part = build_organ_model(spec);
  EXPECT_LT(part->basis.column_count(), full->basis.column_count() / 4);
  EXPECT_GE(part->basis.column_count(), 3 * loadable);
  const StaticSolution a = solve_static_by_basis(*part, spec.loads[0]);
  const StaticSolution b = solve_static_by_basis(*full, spec.loads[0]);
  EXPECT_LT((a.displacement - b.displacement).norm(), 1e-9 * b.displacement.norm());
}

}  // namespace
}  // namespace organbem
